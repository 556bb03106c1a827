"""Every estimator on noisy data against an independent solver of the same model.

The camera model is written out here from the conventions of :mod:`pipeline.camera` (p_C = T (p_R +
(0, 0, Lz)) with T = Rx(alpha) Rz(beta), u = cx + f x_C / z_C, v = cy - f y_C / z_C, the shaft turn
about +Y), and each estimator's objective is minimised by :func:`scipy.optimize.least_squares`
from its own start: the estimators' Jacobians, normal equations and stopping rules are what is
checked.  On noise-free data a fit with a wrong Jacobian still converges to the truth (the
residuals vanish there whatever the step direction); with noise the optimum has non-zero
residuals and only the right gradient stops at it.
"""

import numpy as np
import pytest
from scipy.optimize import least_squares

from pipeline.camera import Calibration
from pipeline.pose import (
    AnglePrior,
    IterativeOptions,
    JointOptions,
    fit_iterative,
    fit_joint,
    fit_map,
    fit_noniterative,
    fit_shared_centre_circles,
    triangulate,
)

TILT_RAD = (0.004, -0.003)
CAL = Calibration(16.0, 0.0048, (652.0, 471.0), 121.0, TILT_RAD)
TIPS_MM = np.array([[6.0, -5.0, 8.0], [-4.5, -5.2, 8.0], [9.0, -4.8, 4.0], [-2.0, -5.1, -7.5]])
N_VIEWS = 8
NOISE_PX = 0.1


def _tilt(alpha, beta):
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    return np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]]) @ np.array([[cb, -sb, 0], [sb, cb, 0], [0, 0, 1]])


T = _tilt(*TILT_RAD)
F_PX = 16.0 / 0.0048
CX, CY = 652.0, 471.0
LZ = 121.0


def _turn(points, angles):
    """(N, 3) points turned to each of the (K,) angles about +Y: (K, N, 3)."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    x, y, z = points[None, :, 0], points[None, :, 1], points[None, :, 2]
    return np.stack((x * c + z * s, np.broadcast_to(y, (len(angles), len(points))), -x * s + z * c), axis=-1)


def _image(points_r):
    p_c = (points_r + [0.0, 0.0, LZ]) @ T.T
    return np.stack((CX + F_PX * p_c[..., 0] / p_c[..., 2], CY - F_PX * p_c[..., 1] / p_c[..., 2]), axis=-1)


def _data(seed):
    rng = np.random.default_rng(seed)
    commanded = np.deg2rad(np.arange(0.0, 360.0, 360.0 / N_VIEWS)) + np.deg2rad(10.0)
    true = commanded - commanded[0] + np.r_[0.0, rng.uniform(-0.4, 0.4, N_VIEWS - 1) * np.pi / 180]
    obs = _image(_turn(TIPS_MM, true)) + rng.normal(0.0, NOISE_PX, (N_VIEWS, len(TIPS_MM), 2))
    return commanded, obs


def _solve(residuals, x0):
    return least_squares(residuals, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=100000).x


def _algebraic_triangulation(obs, angles, valid):
    """Each tip minimising the rows x_C - a z_C, y_C - b z_C of its valid views (paper 000, eq. 4)."""
    a, b = (obs[..., 0] - CX) / F_PX, -(obs[..., 1] - CY) / F_PX
    tips = []
    for i in range(obs.shape[1]):
        k = valid[:, i]

        def rows(p, i=i, k=k):
            p_c = (_turn(p[None], angles[k])[:, 0] + [0.0, 0.0, LZ]) @ T.T
            return np.r_[p_c[:, 0] - a[k, i] * p_c[:, 2], p_c[:, 1] - b[k, i] * p_c[:, 2]]

        tips.append(_solve(rows, np.zeros(3)))
    return np.array(tips)


def _withheld(seed):
    valid = np.ones((N_VIEWS, len(TIPS_MM)), bool)
    valid[3, 1] = valid[6, 0] = valid[1, 3] = False
    commanded, obs = _data(seed)
    obs[~valid] = np.nan
    return commanded, obs, valid


@pytest.mark.parametrize("seed", [1, 2])
def test_triangulation_and_noniterative_fit_solve_the_algebraic_rows(seed):
    commanded, obs, valid = _withheld(seed)
    angles = commanded - commanded[0]
    expected = _algebraic_triangulation(obs, angles, valid)
    assert triangulate(CAL, obs, angles, valid) == pytest.approx(expected, abs=1e-9)
    fit = fit_noniterative(CAL, obs, commanded, valid)
    assert (fit.method, fit.iterations) == ("noniterative", 1)
    assert fit.tips_mm == pytest.approx(expected, abs=1e-9)
    assert fit.view_angles_rad == pytest.approx(angles, abs=1e-15)
    predicted = _image(_turn(expected, angles))
    assert fit.residuals_px[valid] == pytest.approx((obs - predicted)[valid], abs=1e-6)
    assert np.isnan(fit.residuals_px[~valid]).all()


def _joint_residuals(obs, valid, runout_weight=0.0):
    n_views, n_pins = valid.shape

    def residuals(x):
        tips = x[: 3 * n_pins].reshape(n_pins, 3)
        angles = np.r_[0.0, x[3 * n_pins : 3 * n_pins + n_views - 1]]
        turned = _turn(tips, angles)
        rows = []
        if runout_weight:
            runout = x[3 * n_pins + n_views - 1 :].reshape(n_views, 2)
            turned = turned + np.stack((runout[:, 0], np.zeros(n_views), runout[:, 1]), axis=1)[:, None, :]
            rows.append(runout_weight * runout.ravel())
        return np.concatenate([(obs - _image(turned))[valid].ravel(), *rows])

    return residuals


@pytest.mark.parametrize("seed", [1, 2])
def test_joint_fit_is_the_least_squares_optimum(seed):
    commanded, obs, valid = _withheld(seed)
    angles = commanded - commanded[0]
    start = np.r_[_algebraic_triangulation(obs, angles, valid).ravel(), angles[1:]]
    x = _solve(_joint_residuals(obs, valid), start)
    fit = fit_joint(CAL, obs, commanded, valid)
    assert fit.converged and fit.method == "joint"
    assert fit.tips_mm == pytest.approx(x[:12].reshape(4, 3), abs=1e-8)
    assert fit.view_angles_rad == pytest.approx(np.r_[0.0, x[12:]], abs=1e-10)
    assert np.abs(fit.tips_mm - TIPS_MM).max() > 1e-4  # the noise moved the optimum off the truth


def test_joint_fit_with_runout_is_the_penalised_least_squares_optimum():
    commanded, obs, valid = _withheld(3)
    runout_sigma_mm, obs_sigma_px = 0.003, 0.1
    angles = commanded - commanded[0]
    start = np.r_[_algebraic_triangulation(obs, angles, valid).ravel(), angles[1:], np.zeros(2 * N_VIEWS)]
    x = _solve(_joint_residuals(obs, valid, obs_sigma_px / runout_sigma_mm), start)
    options = JointOptions(runout_sigma_mm=runout_sigma_mm, obs_sigma_px=obs_sigma_px)
    fit = fit_joint(CAL, obs, commanded, valid, options)
    assert fit.converged
    # the runout of all views and the tips trade off along a weakly determined direction: the cost is
    # flat to 1e-14 (relative) across 2e-9 of it, so both solvers agree to that
    assert fit.tips_mm == pytest.approx(x[:12].reshape(4, 3), abs=1e-8)
    assert fit.view_angles_rad == pytest.approx(np.r_[0.0, x[12:19]], abs=1e-9)
    plain = fit_joint(CAL, obs, commanded, valid)
    assert np.abs(plain.tips_mm - fit.tips_mm).max() > 1e-5  # the runout model changes the answer


def test_map_fit_is_the_posterior_mode():
    commanded, obs, valid = _withheld(4)
    angles = commanded - commanded[0]
    rng = np.random.default_rng(9)
    mean = rng.uniform(-0.002, 0.002, N_VIEWS)
    sigma = rng.uniform(0.002, 0.01, N_VIEWS)
    prior = AnglePrior(mean, sigma, 0.1)
    image_rows = _joint_residuals(obs, valid)

    def residuals(x):
        target = angles[1:] + mean[1:] - mean[0]
        return np.r_[image_rows(x), 0.1 / sigma[1:] * (target - x[12:])]

    x = _solve(residuals, np.r_[_algebraic_triangulation(obs, angles, valid).ravel(), angles[1:]])
    fit = fit_map(CAL, obs, commanded, prior, valid)
    assert fit.converged and fit.method == "map"
    assert fit.tips_mm == pytest.approx(x[:12].reshape(4, 3), abs=1e-8)
    assert fit.view_angles_rad == pytest.approx(np.r_[0.0, x[12:]], abs=1e-10)
    joint = fit_joint(CAL, obs, commanded, valid)
    assert np.abs(joint.view_angles_rad - fit.view_angles_rad).max() > 1e-5  # the prior pulls the angles


def test_shared_centre_circle_fit_on_noisy_weighted_points():
    rng = np.random.default_rng(5)
    centre, radii = np.array([0.4, -0.3]), np.array([5.0, 9.0, 12.0])
    angles = rng.uniform(0, 2 * np.pi, (7, 3))
    points = np.stack((centre[0] + radii * np.sin(angles), centre[1] + radii * np.cos(angles)), -1)
    points += rng.normal(0, 0.01, points.shape)
    weights = np.ones((7, 3))
    weights[2, 0] = weights[5, 2] = 0.0
    points[2, 0] = [50.0, -40.0]  # weighted out: must not matter

    def residuals(p):  # |q|^2 = 2 c . q + (r_i^2 - |c|^2), the algebraic circle of eq. 8-11
        c, r_sq = p[:2], p[2:] ** 2
        model = 2 * points @ c + (r_sq - c @ c)[None, :]
        return (np.sqrt(weights) * (np.sum(points**2, -1) - model)).ravel()

    expected = _solve(residuals, np.r_[0.0, 0.0, np.full(3, 8.0)])
    got_centre, got_radii = fit_shared_centre_circles(points, weights)
    assert got_centre == pytest.approx(expected[:2], abs=1e-9)
    assert got_radii == pytest.approx(np.abs(expected[2:]), abs=1e-9)


def _iterative_fixed_point(obs, valid, fit, options):
    """The angles one outer iteration of the paper's fit (Fig. 3) reaches from the fit's own tips and
    angles: the tips turned to each view and moved onto its ray, one shared-centre circle, then
    the weighted x-model (eq. 7, 15) solved for the start and view angles."""
    angles, tips = fit.view_angles_rad, fit.tips_mm
    seen = np.where(valid[..., None], obs, 0.0)
    a, b = (seen[..., 0] - CX) / F_PX, -(seen[..., 1] - CY) / F_PX
    rays = np.stack((a, b, np.ones_like(a)), -1) @ T  # T^T (a, b, 1) in frame R
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    origin = np.array([0.0, 0.0, -LZ])
    turned = _turn(tips, angles)
    on_ray = origin + rays * np.sum((turned - origin) * rays, -1, keepdims=True)
    xz = on_ray[..., [0, 2]]

    # the algebraic circle fit (eq. 11): |q|^2 = 2 c . q + g_i with g_i = r_i^2 - |c|^2
    def algebraic(p):
        c, g = p[:2], p[2:]
        return (valid * (np.sum(xz**2, -1) - 2 * xz @ c - g[None, :])).ravel()

    p = _solve(algebraic, np.r_[0.0, 0.0, np.full(len(tips), 50.0)])
    centre, radii = p[:2], np.sqrt(p[2:] + p[:2] @ p[:2])
    n_pins = len(tips)
    row_weight = np.where(valid, options.weight_other_views, 0.0)
    row_weight[0] = np.where(valid[0], options.weight_first_view, 0.0)

    def x_rows(q):
        theta0, theta_k = q[:n_pins], np.r_[0.0, q[n_pins:]]
        s = theta0[None, :] + theta_k[:, None]
        points = np.stack(
            (centre[0] + radii * np.sin(s), np.broadcast_to(tips[:, 1], s.shape), centre[1] + radii * np.cos(s)), -1
        )
        u = _image(points)[..., 0]
        return (np.sqrt(row_weight) * np.where(valid, seen[..., 0] - u, 0.0)).ravel()

    theta0 = np.arctan2(tips[:, 0] - centre[0], tips[:, 2] - centre[1])
    q = _solve(x_rows, np.r_[theta0, angles[1:]])
    return np.r_[0.0, q[n_pins:]]


@pytest.mark.parametrize(
    "weights",
    [(1.0, 1.0), (4.0, 1.0), (1.0, 0.25)],
    ids=["unweighted", "first-view-heavy", "other-views-light"],
)
def test_iterative_fit_stops_at_its_fixed_point(weights):
    commanded, obs, valid = _withheld(6)
    options = IterativeOptions(
        outer_iterations=400,
        inner_iterations=30,
        weight_first_view=weights[0],
        weight_other_views=weights[1],
        angle_tol_rad=1e-13,
    )
    fit = fit_iterative(CAL, obs, commanded, valid, options)
    assert fit.converged and fit.method == "iterative"
    assert fit.tips_mm == pytest.approx(_algebraic_triangulation(obs, fit.view_angles_rad, valid), abs=1e-9)
    assert fit.view_angles_rad == pytest.approx(_iterative_fixed_point(obs, valid, fit, options), abs=1e-10)


def test_view_weights_change_the_iterative_fit():
    commanded, obs, valid = _withheld(6)
    fits = [
        fit_iterative(CAL, obs, commanded, valid, IterativeOptions(outer_iterations=60, weight_first_view=w))
        for w in (1.0, 4.0)
    ]
    assert np.abs(fits[0].view_angles_rad - fits[1].view_angles_rad).max() > 1e-6


def test_map_fit_takes_an_unseen_views_angle_from_its_prior():
    # view 5 shows no pin: the joint and iterative fits cannot place it, the MAP fit puts it at its
    # prior's mean, commanded + mean offset (relative to the first view)
    commanded, obs, valid = _withheld(7)
    valid[5] = False
    obs[5] = np.nan
    mean = np.linspace(0.0, 0.004, N_VIEWS)
    fit = fit_map(CAL, obs, commanded, AnglePrior(mean, np.full(N_VIEWS, 0.003), 0.1), valid)
    assert fit.view_angles_rad[5] == pytest.approx(commanded[5] - commanded[0] + mean[5] - mean[0], abs=1e-12)
    for estimator in (fit_joint, fit_iterative):
        with pytest.raises(ValueError, match="view 5 has no valid observation"):
            estimator(CAL, obs, commanded, valid)


def test_joint_fit_stops_at_its_iteration_limit():
    commanded, obs, valid = _withheld(8)
    fit = fit_joint(CAL, obs, commanded, valid, JointOptions(max_iterations=2))
    assert (fit.iterations, fit.converged) == (2, False)
    assert fit_joint(CAL, obs, commanded, valid).iterations > 2  # it would need more


@pytest.mark.parametrize("which", ["mean", "sigma"])
def test_a_prior_of_the_wrong_shape_is_refused(which):
    commanded, obs, valid = _withheld(8)
    shapes = {"mean": np.zeros(N_VIEWS), "sigma": np.full(N_VIEWS, 0.01)}
    shapes[which] = shapes[which][:-1]
    with pytest.raises(ValueError, match=rf"angle prior must have shape \({N_VIEWS},\)"):
        fit_map(CAL, obs, commanded, AnglePrior(shapes["mean"], shapes["sigma"], 0.1), valid)


@pytest.mark.parametrize("half", [{"runout_sigma_mm": 0.003}, {"obs_sigma_px": 0.1}], ids=["runout", "obs"])
def test_the_runout_model_needs_both_of_its_widths(half):
    commanded, obs, valid = _withheld(9)
    plain = fit_joint(CAL, obs, commanded, valid)
    one = fit_joint(CAL, obs, commanded, valid, JointOptions(**half))
    np.testing.assert_array_equal(one.tips_mm, plain.tips_mm)


def test_a_circle_of_small_radius_is_fitted():
    angles = np.deg2rad(np.arange(0.0, 360.0, 45.0))[:, None]
    radii = np.array([0.4, 3.0])  # a pin 0.4 mm from the axis: its r^2 is below 1 mm^2
    points = np.stack((0.1 + radii * np.sin(angles), -0.2 + radii * np.cos(angles)), -1)
    centre, got = fit_shared_centre_circles(points, np.ones((8, 2)))
    assert centre == pytest.approx([0.1, -0.2], abs=1e-12) and got == pytest.approx(radii, abs=1e-12)
