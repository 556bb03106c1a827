"""Lens distortion end to end: renders through a barrel lens, estimated with and without its calibration.

The same part, seed and poses are rendered twice, through a pinhole and through OpenCV's lens
(k1, k2) = (-0.1, 0.05) (the render is remapped through the true lens before the sensor noise, so
both sets draw the same noise); the second set is estimated once with the manifest's calibration
(which includes the lens) and once with that calibration's lens set to zero, which is what the
manifest of a rig with ``calibration_includes_distortion = false`` tells the pipeline.  The tip
errors are measured against truth.json.
"""

import json
from dataclasses import replace

import numpy as np
import pytest

from rig.core import load_component, load_rig
from rig.data import read_png
from rig.evaluate import estimate_trial, manifest_calibration, open_dataset
from rig.render import render_dataset
from rig.sim import Scenario

LENS = (-0.1, 0.05, 0.0, 0.0, 0.0)  # k1, k2, p1, p2, k3
ANGLES_DEG = [45.0 * k for k in range(8)]
# the two sets' RMS errors differ by the lens's effect and by sampling noise: over 2 or 4 trials the
# noise alone moves them by about 10 %, over 6 by a few per cent
TRIALS = 6


def _rig(distortion):
    rig = load_rig("default")
    return rig.model_copy(update={"sensor": rig.sensor.model_copy(update={"distortion": distortion})})


def _tip_errors_mm(folder, calibration=None):
    """(T, N, 3) joint-fit tip errors of every trial, mm; ``calibration`` replaces the manifest's."""
    manifest, manifest_cal, component, rig, model = open_dataset(folder)
    calibration = manifest_cal if calibration is None else calibration
    scenario = Scenario.from_specs(component, rig)
    truth = json.loads((folder / "truth.json").read_text())
    errors = []
    for entry, true_trial in zip(manifest["views"], truth["trials"]):
        images = [read_png(folder / name) for name in entry["files"]]
        record = estimate_trial(images, "joint", manifest, calibration, model, scenario)
        assert record["tips_mm"] is not None, record["error"]
        errors.append(np.asarray(record["tips_mm"]) - np.asarray(true_trial["tips_mm"]))
    return np.array(errors)


def _rms_mm(errors):
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=-1))))


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    root = tmp_path_factory.mktemp("distortion")
    component = load_component("table1-2pin")
    for name, lens in (("pinhole", (0.0,) * 5), ("lens", LENS)):
        render_dataset(
            component, _rig(lens), root / name, trials=TRIALS, commanded_deg=ANGLES_DEG, seed=3, spp=4, progress=False
        )
    return root


@pytest.mark.render
def test_the_manifest_tells_the_pipeline_the_calibrated_lens(rendered):
    manifest, calibration, *_ = open_dataset(rendered / "lens")
    assert manifest["calibration"]["distortion"] == list(LENS)
    assert calibration.distortion == LENS
    pinhole = json.loads((rendered / "pinhole" / "manifest.json").read_text())
    assert manifest_calibration(pinhole).distortion == (0.0,) * 5


@pytest.mark.render
def test_undistorted_features_give_the_pinholes_errors_and_omitting_the_lens_does_not(rendered):
    pinhole = _rms_mm(_tip_errors_mm(rendered / "pinhole"))
    calibrated_errors = _tip_errors_mm(rendered / "lens")
    _, calibration, *_ = open_dataset(rendered / "lens")
    omitted_errors = _tip_errors_mm(rendered / "lens", replace(calibration, distortion=(0.0,) * 5))
    assert abs(_rms_mm(calibrated_errors) - pinhole) <= 0.10 * pinhole, (pinhole, _rms_mm(calibrated_errors))
    # the lens displaces the tips (about 300 px off centre) by about f k1 r^3 ~ 0.3 px: ignoring it
    # shifts every trial's tips the same way, a bias far outside the trials' spread
    shift = omitted_errors - calibrated_errors  # (T, N, 3) the same images, the same noise
    standard_error = shift.std(axis=0, ddof=1) / np.sqrt(len(shift))
    largest = np.argmax(np.abs(shift.mean(axis=0)))
    assert np.abs(shift.mean(axis=0)).flat[largest] > 5 * standard_error.flat[largest], (shift.mean(0), standard_error)
    assert _rms_mm(omitted_errors) > _rms_mm(calibrated_errors), (_rms_mm(omitted_errors), _rms_mm(calibrated_errors))
