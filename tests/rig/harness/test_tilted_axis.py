"""A tilted axis through the whole chain: Mitsuba render -> tip features -> joint fit.

The axis is tilted (0.4, -0.3) deg and calibrated as it is, so the pipeline must reach the error
its image noise allows: every tip coordinate within 4 standard deviations of the Cramer-Rao bound
(:func:`pipeline.bounds.tip_crb`) at the noise the fit's own residuals show.  The same features
fitted as if the axis were not tilted miss by far more, so the check sees a tilt that any stage
mishandles (the render's camera, line L, the lean of the tip features, the fit's projection).
"""

import json

import numpy as np
import pytest

from pipeline.bounds import tip_crb
from pipeline.camera import Calibration
from pipeline.pose import fit_joint
from rig.core import AxisSpec, RunoutSpec, load_component, load_rig
from rig.data import read_png
from rig.evaluate import open_dataset, view_features
from rig.render import render_dataset

pytestmark = pytest.mark.render

TILT_DEG = (0.4, -0.3)
ANGLES_DEG = [0.0, 45.0, 135.0, 225.0, 315.0]  # the 2-pin part's silhouettes stay apart


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    rig = load_rig("default").model_copy(
        update={"axis": AxisSpec(tilt_deg=TILT_DEG), "runout": RunoutSpec(amplitude_um=0.0)}
    )
    out = tmp_path_factory.mktemp("tilted") / "set"
    render_dataset(
        load_component("table1-2pin"), rig, out, trials=1, commanded_deg=ANGLES_DEG, seed=7, spp=16, progress=False
    )
    manifest, calibration, _, _, model = open_dataset(out)
    images = [read_png(out / name) for name in manifest["views"][0]["files"]]
    features = view_features(images, manifest, calibration, model)
    obs = np.stack([f.tips_uv for f in features])
    valid = np.stack([f.valid for f in features])
    truth = json.loads((out / "truth.json").read_text())["trials"][0]
    return calibration, obs, valid, np.deg2rad(ANGLES_DEG), np.asarray(truth["tips_mm"])


def test_calibration_carries_the_tilt(fitted):
    calibration = fitted[0]
    assert np.rad2deg(calibration.axis_tilt_rad) == pytest.approx(TILT_DEG)


def _bound_mm(calibration, fit, valid):
    """4 sigma of the Cramer-Rao bound per tip coordinate, at the image noise of the fit's residuals."""
    n_obs, n_unknowns = 2 * int(valid.sum()), fit.tips_mm.size + valid.shape[0] - 1
    sigma_px = np.sqrt(np.nansum(fit.residuals_px**2) / (n_obs - n_unknowns))
    cov = tip_crb(calibration, fit.tips_mm, fit.view_angles_rad, sigma_px, valid=valid)
    return 4 * np.sqrt(np.diagonal(cov, axis1=1, axis2=2))


def test_a_tilted_axis_is_located_to_the_bound_of_its_image_noise(fitted):
    calibration, obs, valid, commanded, tips_true = fitted
    assert valid.all()
    fit = fit_joint(calibration, obs, commanded, valid)
    assert fit.converged
    bound = _bound_mm(calibration, fit, valid)
    assert np.all(np.abs(fit.tips_mm - tips_true) < bound), (fit.tips_mm - tips_true, bound)
    assert bound.max() < 0.01  # and that bound is well inside the rig's +-0.05 mm requirement
    # the tilt matters: fitted as if the axis were straight, the same features miss by many bounds
    straight = Calibration(
        calibration.focal_length_mm,
        calibration.pixel_pitch_mm,
        calibration.principal_point_px,
        calibration.axis_distance_mm,
    )
    wrong = fit_joint(straight, obs, commanded, valid)
    assert np.abs(wrong.tips_mm - tips_true).max() > 5 * bound.max()
