"""A tiny dataset written by hand as ``rig render`` writes one (rig/render/_dataset.py), without the renderer.

The manifest holds what a rendered one holds (docs/dataset-format.md); truth.json is
:func:`rig.data.truth_payload` of the same settings; the images are synthetic 12-bit digital
numbers in a small window.  Each test gets its own copy to break.
"""

from dataclasses import asdict

import numpy as np
import pytest

from rig.core import load_component, load_rig, round_trip, write_bytes_atomic, write_json_atomic
from rig.data import SCHEMA_VERSION, image_path, png_bytes, sha256_file, truth_payload
from rig.sim import background_dn, rig_calibration

COMMANDED_DEG = [0.0, 120.0, 240.0]
SEED = 5
TRIALS = 2
WINDOW = [300, 460, 40, 24]  # x0, y0, width, height


def synthetic_image(trial: int, view: int) -> np.ndarray:
    """A (height, width) uint16 image of a 12-bit camera: backlight with a dark pin band, and noise."""
    rng = np.random.default_rng((trial, view))
    dn = np.full((WINDOW[3], WINDOW[2]), 3276.0) + rng.normal(0.0, 20.0, (WINDOW[3], WINDOW[2]))
    dn[:, 10 + 3 * view : 16 + 3 * view] = 40.0
    return np.clip(np.rint(dn), 0, 4095).astype(np.uint16)


@pytest.fixture(scope="session")
def specs():
    return load_component("table1-2pin"), load_rig("default")


@pytest.fixture(scope="session")
def truth(specs):
    part, rig = specs
    return round_trip(truth_payload(part, rig, np.deg2rad(COMMANDED_DEG), SEED, TRIALS))


@pytest.fixture
def dataset(tmp_path, specs, truth):
    """A finished dataset folder: manifest.json, truth.json and TRIALS x 3 images, all checksummed."""
    part, rig = specs
    folder = tmp_path / "set"
    views = [{"trial": t, "files": [image_path(t, k) for k in range(len(COMMANDED_DEG))]} for t in range(TRIALS)]
    checksums = {}
    for entry in views:
        for k, name in enumerate(entry["files"]):
            checksums[name] = sha256_file(
                write_bytes_atomic(folder / name, png_bytes(synthetic_image(entry["trial"], k)))
            )
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "settings": {
            "component": part.model_dump(mode="json"),
            "rig": rig.model_dump(mode="json"),
            "commanded_deg": COMMANDED_DEG,
            "seed": SEED,
            "trials": TRIALS,
            "render": {"spp": 4, "sampler": "multijitter", "method": "ray", "rfilter": "box", "variant": "none"},
            "window_px": WINDOW,
            "exr": False,
        },
        "calibration": round_trip({**asdict(rig_calibration(rig)), "distortion": list(rig.sensor.distortion)}),
        "commanded_deg": COMMANDED_DEG,
        "image": {
            "window_px": WINDOW,
            "resolution_px": list(rig.camera.resolution_px),
            "pixel_convention": "pixel i covers [i, i+1); image pixel (i, j) is sensor pixel (x0 + i, y0 + j)",
            "bit_depth": rig.sensor.bit_depth,
            "black_level_dn": rig.sensor.black_level_dn,
            "background_dn": background_dn(rig.sensor),
        },
        "pins": [p.name for p in part.pins],
        "views": views,
        "software": {},
        "checksums": checksums,
        "complete": True,
    }
    write_json_atomic(folder / "manifest.json", manifest)
    write_json_atomic(folder / "truth.json", truth)
    return folder
