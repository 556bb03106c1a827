"""The Cramer-Rao bound against an independent finite-difference computation."""

import numpy as np
import pytest

from pipeline.bounds import measurement_jacobian, tip_crb
from pipeline.camera import Calibration, project, rotate_about_axis

CAL = Calibration(16.0, 4.8e-3, (640.0, 480.0), 121.0, (0.004, -0.003))
TIPS = np.array([[6.0, -5.0, 8.0], [-4.5, -5.2, 8.0], [9.0, -4.8, 4.0]])
ANGLES = np.deg2rad([0.0, 90.3, 179.8, 270.1])
SIGMA_PX = 0.1
RUNOUT_MM = 2e-3


def _predict(tips, angles, runout):
    """(u, v) of every tip in every view, flattened in (k, i, u/v) order."""
    turned = rotate_about_axis(tips[None], angles[:, None])
    turned = turned + np.stack((runout[:, 0], np.zeros(len(angles)), runout[:, 1]), axis=1)[:, None, :]
    return project(CAL, turned).reshape(-1)


def _fd_jacobians(step=1e-6):
    """Central differences of the prediction in tips, angles (k >= 1) and runout."""
    n, k = len(TIPS), len(ANGLES)
    base = np.concatenate((TIPS.reshape(-1), ANGLES[1:], np.zeros(2 * k)))

    def f(p):
        return _predict(
            p[: 3 * n].reshape(n, 3),
            np.concatenate(([0.0], p[3 * n : 3 * n + k - 1])),
            p[3 * n + k - 1 :].reshape(k, 2),
        )

    jac = np.empty((2 * n * k, base.size))
    for j in range(base.size):
        d = np.zeros_like(base)
        d[j] = step
        jac[:, j] = (f(base + d) - f(base - d)) / (2 * step)
    return jac[:, : 3 * n], jac[:, 3 * n : 3 * n + k - 1], jac[:, 3 * n + k - 1 :]


def _tip_blocks(cov):
    n = len(TIPS)
    return np.array([cov[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] for i in range(n)])


def test_analytic_jacobian_matches_finite_differences():
    d_tips, d_angles, d_runout = measurement_jacobian(CAL, TIPS, ANGLES)
    fd_tips, fd_angles, fd_runout = _fd_jacobians()
    assert d_tips == pytest.approx(fd_tips, rel=1e-6, abs=1e-5)
    assert d_angles[:, 1:] == pytest.approx(fd_angles, rel=1e-6, abs=1e-5)
    assert d_runout == pytest.approx(fd_runout, rel=1e-6, abs=1e-5)


def test_bound_with_free_angles_and_runout_equals_correlated_noise_gls():
    # runout as a Gaussian nuisance must equal the runout folded into a correlated noise covariance
    fd_tips, fd_angles, fd_runout = _fd_jacobians()
    params = np.concatenate((fd_tips, fd_angles), axis=1)
    noise = SIGMA_PX**2 * np.eye(len(params)) + RUNOUT_MM**2 * fd_runout @ fd_runout.T
    expected = _tip_blocks(np.linalg.inv(params.T @ np.linalg.solve(noise, params)))
    bound = tip_crb(CAL, TIPS, ANGLES, SIGMA_PX, runout_sigma_mm=RUNOUT_MM)
    assert bound.shape == (3, 3, 3)
    assert bound == pytest.approx(expected, rel=1e-5)


def test_bayesian_bound_adds_the_angle_prior_and_zero_width_means_known():
    fd_tips, fd_angles, _ = _fd_jacobians()
    prior = np.deg2rad(0.3)
    params = np.concatenate((fd_tips, fd_angles), axis=1)
    fisher = params.T @ params / SIGMA_PX**2
    fisher[3 * len(TIPS) :, 3 * len(TIPS) :] += np.eye(len(ANGLES) - 1) / prior**2
    expected = _tip_blocks(np.linalg.inv(fisher))
    assert tip_crb(CAL, TIPS, ANGLES, SIGMA_PX, angle_prior_sigma_rad=prior) == pytest.approx(expected, rel=1e-5)
    known = _tip_blocks(np.linalg.inv(fd_tips.T @ fd_tips / SIGMA_PX**2))
    assert tip_crb(CAL, TIPS, ANGLES, SIGMA_PX, angle_prior_sigma_rad=0.0) == pytest.approx(known, rel=1e-5)


def test_more_knowledge_never_loosens_the_bound():
    free = np.trace(tip_crb(CAL, TIPS, ANGLES, SIGMA_PX), axis1=1, axis2=2)
    prior = np.trace(tip_crb(CAL, TIPS, ANGLES, SIGMA_PX, np.deg2rad(0.3)), axis1=1, axis2=2)
    known = np.trace(tip_crb(CAL, TIPS, ANGLES, SIGMA_PX, 0.0), axis1=1, axis2=2)
    assert np.all(known < prior) and np.all(prior < free)


def test_unobservable_pin_is_refused():
    valid = np.ones((len(ANGLES), len(TIPS)), bool)
    valid[1:, 2] = False  # pin 3 seen in one view only: its depth is undetermined
    with pytest.raises(ValueError, match="singular|determine"):
        tip_crb(CAL, TIPS, ANGLES, SIGMA_PX, valid=valid)


def _seven_pin_errors(rig, trials):
    """Errors of the joint fit without and with the runout modelled, on the same trials, and the bound."""
    from pipeline.pose import JointOptions, fit_joint
    from rig.core import load_component
    from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

    scenario = Scenario.from_specs(load_component("table1-7pin"), rig)
    calibration = rig_calibration(rig)
    # the runout as a per-view nuisance with the rig's spread, the rows weighted by the image errors
    runout = JointOptions(runout_sigma_mm=scenario.runout_sigma_mm(), obs_sigma_px=scenario.image_sigma_px())
    plain, modelled, bound = [], [], 0.0
    for t in range(trials):
        trial = simulate_trial(scenario, trial_rng(5, t))
        obs, cmd = trial.observations_uv, trial.commanded_rad
        plain.append(fit_joint(calibration, obs, cmd).tips_mm - trial.tips_mm)
        modelled.append(fit_joint(calibration, obs, cmd, options=runout).tips_mm - trial.tips_mm)
        bound = bound + tip_crb(
            calibration,
            trial.tips_mm,
            trial.true_view_angles_rad,
            scenario.image_sigma_px(),
            None,
            scenario.runout_sigma_mm(),
        )
    sigma = np.sqrt(np.diagonal(bound / trials, axis1=1, axis2=2))[:, [0, 2]]
    return (np.std(plain, axis=0, ddof=1)[:, [0, 2]], np.std(modelled, axis=0, ddof=1)[:, [0, 2]], sigma)


def test_modelling_the_runout_brings_the_joint_fit_to_the_bound(default_rig):
    # the unweighted fit treats the runout (common to a view's pins) as independent noise: about 7 %
    # above the bound on the 7-pin part; the fit with the runout as a nuisance is the weighted one
    plain, modelled, sigma = _seven_pin_errors(default_rig, 300)
    assert modelled.max() < 0.97 * plain.max()  # paired: same trials
    assert modelled.max() / sigma.max() == pytest.approx(1.0, abs=0.08)  # 300 trials: a std scatters ~4 %


def test_modelled_runout_is_exact_on_noise_free_data(quiet_rig):
    from pipeline.pose import JointOptions, fit_joint
    from rig.core import load_component
    from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

    scenario = Scenario.from_specs(load_component("table1-4pin"), quiet_rig)
    trial = simulate_trial(scenario, trial_rng(2, 0))
    fit = fit_joint(
        rig_calibration(quiet_rig),
        trial.exact_uv,
        trial.commanded_rad,
        options=JointOptions(runout_sigma_mm=2e-3, obs_sigma_px=0.1),
    )
    assert fit.converged
    assert np.abs(fit.tips_mm - trial.tips_mm).max() < 1e-9
