"""The four estimators: exact on noise-free data, clear errors on degenerate input."""

import numpy as np
import pytest

from pipeline.pose import (
    AnglePrior,
    IterativeOptions,
    fit_iterative,
    fit_joint,
    fit_map,
    fit_noniterative,
    fit_shared_centre_circles,
)
from rig.core import load_component
from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

EXACT_MM = 1e-9


def _trial(rig, n_pins, angle_error_deg, seed=3):
    scenario = Scenario.from_specs(load_component(f"table1-{n_pins}pin"), rig, angle_error_deg=angle_error_deg)
    return scenario, simulate_trial(scenario, trial_rng(seed, 0))


@pytest.mark.parametrize("n_pins", [2, 4, 8])
def test_noniterative_exact_without_angle_error(quiet_rig, n_pins):
    _, trial = _trial(quiet_rig, n_pins, 0.0)
    fit = fit_noniterative(rig_calibration(quiet_rig), trial.exact_uv, trial.commanded_rad)
    assert np.abs(fit.tips_mm - trial.tips_mm).max() < EXACT_MM
    assert fit.converged


@pytest.mark.parametrize("angle_error_deg", [0.0, 0.5])
@pytest.mark.parametrize("n_pins", [2, 8])
def test_iterative_exact(quiet_rig, n_pins, angle_error_deg):
    _, trial = _trial(quiet_rig, n_pins, angle_error_deg)
    options = IterativeOptions(outer_iterations=80, angle_tol_rad=1e-14)
    fit = fit_iterative(rig_calibration(quiet_rig), trial.exact_uv, trial.commanded_rad, options=options)
    assert np.abs(fit.tips_mm - trial.tips_mm).max() < EXACT_MM
    assert np.abs(fit.view_angles_rad - trial.true_view_angles_rad).max() < 1e-10


@pytest.mark.parametrize("angle_error_deg", [0.0, 0.5])
@pytest.mark.parametrize("n_pins", [2, 8])
def test_joint_exact(quiet_rig, n_pins, angle_error_deg):
    _, trial = _trial(quiet_rig, n_pins, angle_error_deg)
    fit = fit_joint(rig_calibration(quiet_rig), trial.exact_uv, trial.commanded_rad)
    assert np.abs(fit.tips_mm - trial.tips_mm).max() < EXACT_MM
    assert np.abs(fit.view_angles_rad - trial.true_view_angles_rad).max() < 1e-12
    assert fit.converged and fit.rms_px < 1e-9


@pytest.mark.parametrize("n_pins", [2, 8])
def test_map_exact_without_angle_error(quiet_rig, n_pins):
    scenario, trial = _trial(quiet_rig, n_pins, 0.0)
    prior = Scenario.from_specs(scenario.component, quiet_rig, angle_error_deg=0.5).angle_prior()
    fit = fit_map(rig_calibration(quiet_rig), trial.exact_uv, trial.commanded_rad, prior)
    assert np.abs(fit.tips_mm - trial.tips_mm).max() < EXACT_MM


def test_map_tends_to_joint_as_prior_widens(quiet_rig):
    scenario, trial = _trial(quiet_rig, 4, 0.5)
    k = len(trial.commanded_rad)
    cal = rig_calibration(quiet_rig)
    joint = fit_joint(cal, trial.exact_uv, trial.commanded_rad)
    tight = fit_map(cal, trial.exact_uv, trial.commanded_rad, AnglePrior(np.zeros(k), np.full(k, 1e-3), 0.1))
    wide = fit_map(cal, trial.exact_uv, trial.commanded_rad, AnglePrior(np.zeros(k), np.full(k, 10.0), 0.1))
    assert np.abs(wide.tips_mm - joint.tips_mm).max() < 1e-6
    assert np.abs(tight.tips_mm - joint.tips_mm).max() > 1e-4  # a tight prior holds the angles back


def test_withheld_observations_are_ignored(quiet_rig):
    _, trial = _trial(quiet_rig, 4, 0.5)
    obs = trial.exact_uv.copy()
    valid = np.ones(obs.shape[:2], bool)
    obs[3, 1] = np.nan  # occluded
    obs[5, 2] = [1e4, -1e4]  # a gross outlier, withheld
    valid[3, 1] = valid[5, 2] = False
    fit = fit_joint(rig_calibration(quiet_rig), obs, trial.commanded_rad, valid=valid)
    assert np.abs(fit.tips_mm - trial.tips_mm).max() < EXACT_MM
    assert np.isnan(fit.residuals_px[3, 1]).all()


def test_shared_centre_circle_fit():
    rng = np.random.default_rng(0)
    centre, radii = np.array([0.3, -0.2]), np.array([4.0, 9.0, 12.5])
    angles = rng.uniform(0, 2 * np.pi, (6, 3))
    pts = np.stack((centre[0] + radii * np.sin(angles), centre[1] + radii * np.cos(angles)), axis=-1)
    got_centre, got_radii = fit_shared_centre_circles(pts, np.ones((6, 3)))
    assert got_centre == pytest.approx(centre) and got_radii == pytest.approx(radii)


@pytest.mark.parametrize(
    "motion",
    [
        pytest.param(np.zeros((5, 1, 2)), id="pins-still"),
        pytest.param(np.linspace(0, 2, 5)[:, None, None] * [0.6, 0.8], id="pins-moved-along-one-line"),
    ],
)
def test_shared_centre_circles_need_positions_that_fix_a_centre(motion):
    # any centre on the normal of a common line of motion (or any at all, for still pins) fits the
    # same: a degenerate fit, never an arbitrary centre
    points = np.array([[1.0, 2.0], [3.0, -1.0]]) + motion
    with pytest.raises(ValueError, match="degenerate"):
        fit_shared_centre_circles(points, np.ones((5, 2)))
    # a small turn about the centre fixes it
    angles = np.deg2rad(np.linspace(0.0, 4.0, 5))[:, None]
    r, a0 = np.hypot(*points[0].T), np.arctan2(points[0, :, 1], points[0, :, 0])
    turned = np.stack((r * np.cos(a0 + angles), r * np.sin(a0 + angles)), axis=-1)
    centre, _ = fit_shared_centre_circles(turned, np.ones((5, 2)))
    assert centre == pytest.approx([0.0, 0.0], abs=1e-6)


ESTIMATORS = {
    "noniterative": lambda cal, obs, cmd: fit_noniterative(cal, obs, cmd),
    "iterative": lambda cal, obs, cmd: fit_iterative(cal, obs, cmd),
    "joint": lambda cal, obs, cmd: fit_joint(cal, obs, cmd),
    "map": lambda cal, obs, cmd: fit_map(cal, obs, cmd, AnglePrior(np.zeros(len(cmd)), np.full(len(cmd), 0.01), 0.1)),
}


@pytest.mark.parametrize("name", ESTIMATORS)
def test_degenerate_input_is_refused(default_rig, name):
    _, trial = _trial(default_rig, 2, 0.5)
    cal = rig_calibration(default_rig)
    fit = ESTIMATORS[name]
    with pytest.raises(ValueError, match="at least 2 views"):
        fit(cal, trial.observations_uv[:1], trial.commanded_rad[:1])
    obs = trial.observations_uv.copy()
    obs[2, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fit(cal, obs, trial.commanded_rad)
    with pytest.raises(ValueError, match=r"\(K, N, 2\)"):
        fit(cal, trial.observations_uv[..., 0], trial.commanded_rad)
    with pytest.raises(ValueError, match="commanded angles"):
        fit(cal, trial.observations_uv, trial.commanded_rad[:-1])


def test_too_few_observations_for_free_angles(default_rig):
    # 3 pins in 6 views, each pin seen twice: 12 equations for 9 + 5 joint unknowns, 6 x-equations
    # for 3 + 5 iterative unknowns
    scenario = Scenario.from_specs(load_component("table1-3pin"), default_rig, views=6)
    trial = simulate_trial(scenario, trial_rng(0, 0))
    valid = np.zeros((6, 3), bool)
    valid[[0, 1], 0] = valid[[2, 3], 1] = valid[[4, 5], 2] = True
    cal = rig_calibration(default_rig)
    for fit in (fit_joint, fit_iterative):
        with pytest.raises(ValueError, match="too few observations"):
            fit(cal, trial.observations_uv, trial.commanded_rad, valid=valid)
    valid[1:, 0] = False
    with pytest.raises(ValueError, match="pin 0 is observed in 1 view"):
        fit_noniterative(cal, trial.observations_uv, trial.commanded_rad, valid=valid)


def test_first_view_at_a_nonzero_angle(quiet_rig):
    # planned angles need not start at 0: the first view's pose is the truth's frame
    from pipeline.camera import rotate_about_axis
    from rig.core import ShootingSpec
    from rig.sim import Camera, tips_in_axis_frame

    rig = quiet_rig.model_copy(update={"shooting": ShootingSpec(angles_deg=[30.0 + 45.0 * k for k in range(8)])})
    scenario = Scenario.from_specs(load_component("table1-4pin"), rig, angle_error_deg=0.0)
    trial = simulate_trial(scenario, trial_rng(1, 0))
    gripped = tips_in_axis_frame(scenario.component, trial.grip, rig.grip.tip_y_mm)
    first_view = Camera.from_spec(rig).project(rotate_about_axis(gripped, np.deg2rad(30.0)))
    assert trial.exact_uv[0] == pytest.approx(first_view, abs=1e-9)
    fit = fit_noniterative(rig_calibration(rig), trial.exact_uv, trial.commanded_rad)
    assert np.abs(fit.tips_mm - trial.tips_mm).max() < EXACT_MM


# issue 17's slipped shaft, constructed: the 2-pin part in 5 views, view 3 slipped with its second
# pin hidden.  Pin 0's ray in view 3 grazes its circle 3.39 deg past the commanded angle (where its
# u is least), so near there u hardly moves with the angle and each u is met by two angles.
MIRROR_CAL = {
    "focal_length_mm": 16.0,
    "pixel_pitch_mm": 0.0048,
    "principal_point_px": (640.0, 480.0),
    "axis_distance_mm": 121.0,
}
MIRROR_TIPS = np.array([[6.0, -5.0, 8.0], [-4.5, -5.0, 8.0]])
MIRROR_COMMANDED = np.deg2rad([0.0, 45.0, 135.0, 225.0, 315.0])
MIRROR_SLIPS_DEG = [0.5, 1.0, 2.0, 3.0, 3.5, 5.0, 6.0]


def _slipped_view(slip_deg, noise_px=0.0, seeds=(0,)):
    """Calibration, observations (T, 5, 2, 2) (one per noise seed), valid (5, 2) and true view angles."""
    from pipeline.camera import Calibration, project, rotate_about_axis

    cal = Calibration(**MIRROR_CAL)
    true = MIRROR_COMMANDED + np.deg2rad([0.0, 3.0, -2.5, slip_deg, 2.0])
    exact = project(cal, rotate_about_axis(MIRROR_TIPS[None], true[:, None]))
    obs = np.stack([exact + noise_px * np.random.default_rng(seed).standard_normal(exact.shape) for seed in seeds])
    valid = np.ones((5, 2), bool)
    valid[3, 1] = False
    obs[:, 3, 1] = np.nan
    return cal, obs, valid, true


@pytest.mark.parametrize("slip_deg", [5.0, 6.0])
def test_a_view_of_one_pin_has_a_mirror_angle_the_iterative_fit_leaves(slip_deg):
    """View 3's one u-coordinate is met by two view angles (the pin on the near or the far side of
    its circle, either side of where its ray is tangent to the circle), so the x-only iterative fit
    cannot choose from u.  Started at the commanded angle it lands on the root on that side of the
    tangent, the mirror; v, through the depth, shows the other root reprojects the pin better, and
    the fit runs again from there.  Given the outer iterations it finds the slip; at the default 10
    it has not settled and refuses.  The joint fit, which also sees v, finds the slip."""
    from pipeline.camera import project, rotate_about_axis

    cal, obs, valid, true = _slipped_view(slip_deg)
    obs = obs[0]
    # the mirror exists: scan view 3's angle for where pin 0's predicted u meets the observed u
    scan = MIRROR_COMMANDED[3] + np.deg2rad(np.linspace(-10.0, 10.0, 20001) + 5e-4)  # no sample on a root
    u = project(cal, rotate_about_axis(MIRROR_TIPS[0], scan))[:, 0]
    roots_deg = np.rad2deg(scan[np.flatnonzero(np.diff(np.sign(u - obs[3, 0, 0])))] - MIRROR_COMMANDED[3])
    assert len(roots_deg) == 2 and np.min(np.abs(roots_deg - slip_deg)) < 2e-3
    mirror_deg = roots_deg[np.argmax(np.abs(roots_deg - slip_deg))]
    assert abs(mirror_deg - slip_deg) > 0.1 and abs(mirror_deg) < abs(slip_deg)  # nearer the commanded angle
    with pytest.raises(ValueError, match="view 3 has one valid pin.*not settled"):
        fit_iterative(cal, obs, MIRROR_COMMANDED, valid)
    fit = fit_iterative(cal, obs, MIRROR_COMMANDED, valid, IterativeOptions(outer_iterations=80))
    assert fit.converged and np.abs(fit.view_angles_rad - true).max() < 1e-6
    joint = fit_joint(cal, obs, MIRROR_COMMANDED, valid)
    assert np.rad2deg(joint.view_angles_rad[3] - MIRROR_COMMANDED[3]) == pytest.approx(slip_deg, abs=1e-9)
    assert np.abs(joint.tips_mm - MIRROR_TIPS).max() < EXACT_MM


@pytest.mark.parametrize("outer_iterations", [10, 80])
@pytest.mark.parametrize("noise_px", [0.0, 0.01])
@pytest.mark.parametrize("slip_deg", [s * sign for s in MIRROR_SLIPS_DEG for sign in (1, -1)])
def test_a_slipped_one_pin_view_gets_the_right_sign_or_a_reason(slip_deg, noise_px, outer_iterations):
    """Slips of 0.5 to 6 deg either way, either side of the tangent: the iterative fit either finds
    view 3's angle, with the slip's sign and within half the slip (1e-4 deg noise-free), or refuses
    naming the view -- never a confident wrong answer.  A batch of five noise draws gives what the
    single fits give.  Noise-free with 80 outer iterations it answers every slip but +3.5 deg (0.11
    deg past the tangent, where the loop does not keep to either side); at the default 10 the loop,
    slowed where u hardly moves with the angle, has not settled and refuses every one."""
    seeds = range(5) if noise_px else (0,)
    cal, obs, valid, true = _slipped_view(slip_deg, noise_px, seeds)
    options = IterativeOptions(outer_iterations=outer_iterations)
    fits = fit_iterative(cal, obs, MIRROR_COMMANDED, valid, options)
    tolerance_deg = abs(slip_deg) / 2 if noise_px else 1e-4
    for t in seeds:
        try:
            single = fit_iterative(cal, obs[t], MIRROR_COMMANDED, valid, options)
        except ValueError as exc:
            assert str(exc).startswith("view 3 has one valid pin") and fits.failures[t] == str(exc)
            continue
        assert fits.failures[t] == "" and np.abs(fits[t].view_angles_rad - single.view_angles_rad).max() < 1e-12
        fitted_deg = np.rad2deg(single.view_angles_rad[3] - MIRROR_COMMANDED[3])
        assert np.sign(fitted_deg) == np.sign(slip_deg) and abs(fitted_deg - slip_deg) < tolerance_deg
    if noise_px == 0.0:
        assert fits.ok[0] == (outer_iterations == 80 and slip_deg != 3.5)


def _least_squares_view_3(cal, obs, valid, start_deg):
    """Independent of the fits: scipy's least squares of every (u, v) over the tips and the view
    angles k >= 1, started 0.3 mm off the tips, at the commanded angles and view 3 at ``start_deg``
    from its commanded angle.  Returns the tips (2, 3), view 3's angle, rad, and the sum of squares."""
    from scipy.optimize import least_squares

    from pipeline.camera import project, rotate_about_axis

    def residuals(x):
        angles = np.concatenate(([0.0], x[6:]))
        return (project(cal, rotate_about_axis(x[:6].reshape(2, 3)[None], angles[:, None])) - obs)[valid].ravel()

    x0 = np.concatenate((MIRROR_TIPS.ravel() + 0.3, MIRROR_COMMANDED[1:] + np.deg2rad([0.0, 0.0, start_deg, 0.0])))
    got = least_squares(residuals, x0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return got.x[:6].reshape(2, 3), got.x[8], 2 * got.cost


@pytest.mark.parametrize("slip_deg, seed", [(5.0, 21), (3.0, 43), (3.0, 24), (2.0, 7), (-0.5, 0)])
def test_a_noisy_near_tangent_view_is_refused_or_on_the_side_least_squares_finds(slip_deg, seed):
    """Issue 17's slipped one-pin view with 0.05 px noise, where the loop's angle fit on u alone
    meets the tangent.  Least squares on (u, v), started at the commanded angle and at the mirror,
    ends at one minimum: v decides the side of the tangent, and the mirror exists only for u.
    The iterative fit must refuse naming the view or answer on that minimum's side of the tangent
    (near it).  Before the crossing and no-root checks it answered the first three on the far side:
    +2.93 deg for the 5 deg slip, 3.94 and 4.30 deg for the 3 deg slips (least squares: 5.29, 3.07,
    3.32).  The -0.5 deg slip answers +0.05 deg: on the right side, off by 0.55 deg, twice the fit's
    own spread there (0.26 deg over 300 draws; least squares says -0.23 deg): noise, not the mirror,
    which reprojects the pin worse by over 2000 times the fit's mean squared residual."""
    from pipeline.camera import project, rotate_about_axis

    cal, obs, valid, true = _slipped_view(slip_deg, 0.05, (seed,))
    obs = obs[0]
    scan = MIRROR_COMMANDED[3] + np.deg2rad(np.linspace(-10.0, 10.0, 200001))
    tangent_deg = np.rad2deg(scan[np.argmin(project(cal, rotate_about_axis(MIRROR_TIPS[0], scan))[:, 0])]) - 225.0
    assert tangent_deg == pytest.approx(3.39, abs=0.01)
    (tips, angle, ssr), (_, from_mirror, ssr_mirror) = (
        _least_squares_view_3(cal, obs, valid, start) for start in (0.0, 2 * tangent_deg - slip_deg)
    )
    assert abs(from_mirror - angle) < 1e-7 and ssr_mirror == pytest.approx(ssr, rel=1e-6)  # one minimum

    def side(view_angle_rad):  # the sign of du/dtheta of pin 0 in view 3: which side of its tangent
        u = project(cal, rotate_about_axis(tips[0], view_angle_rad + np.array([-1e-6, 1e-6])))[:, 0]
        return np.sign(u[1] - u[0])

    try:
        fit = fit_iterative(cal, obs, MIRROR_COMMANDED, valid, IterativeOptions(outer_iterations=80))
    except ValueError as exc:
        assert str(exc).startswith("view 3 has one valid pin") and "ambiguous" in str(exc)
        assert slip_deg >= 3.0  # the slips within a fit's noise of the tangent, or beyond it
        return
    assert side(fit.view_angles_rad[3]) == side(angle)
    assert abs(np.rad2deg(fit.view_angles_rad[3] - angle)) < 0.5
