import os
import tempfile

import pytest

# drjit caches compiled kernels under $HOME/.drjit: keep the tests' cache out of the user's home
os.environ["HOME"] = tempfile.mkdtemp(prefix="rig-test-home-")


@pytest.fixture
def default_rig():
    from rig.core import load_rig

    return load_rig("default")


@pytest.fixture
def quiet_rig(default_rig):
    """The default rig without runout and with a non-zero axis tilt: noise-free data are exact."""
    from rig.core import AxisSpec, RunoutSpec

    return default_rig.model_copy(
        update={"runout": RunoutSpec(amplitude_um=0.0), "axis": AxisSpec(tilt_deg=(0.3, -0.2))}
    )
