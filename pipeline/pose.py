"""Pin-tip pose estimators for rotational vision.

Every estimator takes the tip observations of N pins in K views, the commanded shaft angles and
the calibration, and returns the tips in the axis frame R at the first view's pose.

* :func:`fit_noniterative` -- triangulation with the commanded angles (paper 000, eq. 4).
* :func:`fit_iterative` -- the paper's Fig. 3 loop: triangulate, shared-centre circle fit
  (eq. 8-11), weighted Gauss-Newton on the start angles and view angles (eq. 12-16).
* :func:`fit_joint` -- our bundle adjustment over all tips and the view angles k >= 2 at once.
* :func:`fit_map` -- the joint fit with a Gaussian prior on each view angle.

Observations are ``(K, N, 2)`` arrays of (u, v) in pixels (the conventions of
:mod:`pipeline.camera`); ``valid`` (K, N) marks which observations to use (withheld ones, such as
occluded pins, may hold NaN).  View angles are measured from the first view, so
``view_angles_rad[0] == 0``.  An estimator raises ValueError, saying why, when the observations
cannot determine the tips or the fit diverges; a fit it returns is finite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import (
    Calibration,
    normalized_coordinates,
    project,
    ray_directions,
    rotate_about_axis,
    shaft_rotation_matrix,
)

__all__ = [
    "PoseFit",
    "IterativeOptions",
    "JointOptions",
    "AnglePrior",
    "triangulate",
    "fit_noniterative",
    "fit_shared_centre_circles",
    "fit_iterative",
    "fit_joint",
    "fit_map",
]


@dataclass(frozen=True)
class PoseFit:
    """Result of a pose estimator.

    Attributes
    ----------
    tips_mm : ndarray (N, 3)
        Pin tips in frame R at the first view's pose, mm.
    view_angles_rad : ndarray (K,)
        Shaft angle of each view from the first (the first is 0), rad.
    residuals_px : ndarray (K, N, 2)
        Observed minus predicted (u, v), px; NaN where an observation was withheld.
    converged : bool
        Whether the stopping rule was met before the iteration limit.
    iterations : int
        Iterations taken (outer iterations for the iterative fit).
    method : str
        Estimator name: ``noniterative``, ``iterative``, ``joint`` or ``map``.
    rms_px : float
        Root mean square of the residuals over the valid observations, px (a property).

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.pose import PoseFit
    >>> fit = PoseFit(np.zeros((1, 3)), np.zeros(2), np.array([[[0.3, -0.4]], [[np.nan, np.nan]]]), True, 1, "joint")
    >>> round(fit.rms_px, 6)
    0.353553
    """

    tips_mm: np.ndarray
    view_angles_rad: np.ndarray
    residuals_px: np.ndarray
    converged: bool
    iterations: int
    method: str

    @property
    def rms_px(self) -> float:
        """Root mean square of the residuals, px; withheld (NaN) ones are left out."""
        return float(np.sqrt(np.nanmean(self.residuals_px**2)))


@dataclass(frozen=True)
class IterativeOptions:
    """Options of the paper's iterative fit (Fig. 3).

    Parameters
    ----------
    outer_iterations : int, optional
        M; M = 1 is the non-iterative triangulation.  Default 10.
    inner_iterations : int, optional
        Gauss-Newton steps per angle fit (the paper's 10).  Default 10.
    weight_first_view, weight_other_views : float, optional
        omega_0 and omega_K of eq. 15, applied to the residual rows of the first view and of the
        other views.  Default 1.
    angle_tol_rad : float, optional
        Stop when no view angle moves by more than this between outer iterations (and the inner
        loop when its step is this small), rad.  Default 1e-7 (2 nm at 20 mm radius).
    residual_tol_px2 : float, optional
        Stop when the angle fit's sum of squared residuals is below this, px^2.  Default 0.

    Examples
    --------
    >>> from pipeline.pose import IterativeOptions
    >>> IterativeOptions(outer_iterations=40).inner_iterations
    10
    """

    outer_iterations: int = 10
    inner_iterations: int = 10
    weight_first_view: float = 1.0
    weight_other_views: float = 1.0
    angle_tol_rad: float = 1e-7  # 2 nm at 20 mm radius
    residual_tol_px2: float = 0.0


@dataclass(frozen=True)
class JointOptions:
    """Options of the joint (and MAP) bundle adjustment: Gauss-Newton with step halving.

    Parameters
    ----------
    max_iterations : int, optional
        Gauss-Newton iterations at most.  Default 30.
    step_tol : float, optional
        Stop when max |step| (mm or rad) is below this.  Default 1e-11.
    runout_sigma_mm, obs_sigma_px : float, optional
        When both are > 0, the radial runout of each view (a shift (x, z) of the rotation centre,
        common to all pins of the view) is fitted as a nuisance with a zero-mean Gaussian prior of
        runout_sigma_mm (mm) per coordinate, the image rows weighted by obs_sigma_px (px; the image
        errors only, runout excluded).  Runout is noise correlated across the pins of a view;
        modelling it makes the fit the weighted least squares that reaches the Cramer-Rao bound
        (:mod:`pipeline.bounds`), where the unweighted fit loses up to ~10 % in std on parts with
        many pins.  Default: 0, not modelled.

    Examples
    --------
    >>> from pipeline.pose import JointOptions
    >>> JointOptions(runout_sigma_mm=0.002, obs_sigma_px=0.1)
    JointOptions(max_iterations=30, step_tol=1e-11, runout_sigma_mm=0.002, obs_sigma_px=0.1)
    """

    max_iterations: int = 30
    step_tol: float = 1e-11  # stop when max |step| (mm or rad) is below this
    runout_sigma_mm: float = 0.0
    obs_sigma_px: float = 0.0


@dataclass(frozen=True)
class AnglePrior:
    """Gaussian prior on each view angle, for :func:`fit_map`.

    Parameters
    ----------
    mean_offset_rad : ndarray (K,)
        Expected true minus commanded angle of each view (from the first), rad.
    sigma_rad : ndarray (K,)
        Standard deviation of each view's angle error, rad; entry 0 is unused, the others must
        be positive.
    obs_sigma_px : float
        Standard deviation of one image coordinate, px (sets the prior's weight); positive.

    Examples
    --------
    Eight views, each angle known to 0.5 deg, 0.1 px image noise:

    >>> import numpy as np
    >>> from pipeline.pose import AnglePrior
    >>> prior = AnglePrior(np.zeros(8), np.full(8, np.deg2rad(0.5)), 0.1)
    >>> round(float(prior.sigma_rad[1]), 6)
    0.008727
    """

    mean_offset_rad: np.ndarray
    sigma_rad: np.ndarray
    obs_sigma_px: float


# --------------------------------------------------------------------------- input checks


def _prepare(observations_uv, commanded_rad, valid, unknowns_per_pin: int, rows_per_obs: int, angle_unknowns: bool):
    obs = np.asarray(observations_uv, dtype=float)
    if obs.ndim != 3 or obs.shape[2] != 2:
        raise ValueError(f"observations must be a (K, N, 2) array of (u, v) px, got shape {obs.shape}")
    n_views, n_pins = obs.shape[:2]
    if n_views < 2:
        raise ValueError(f"need at least 2 views to locate pins, got {n_views}")
    if n_pins < 1:
        raise ValueError("need at least one pin")
    cmd = np.asarray(commanded_rad, dtype=float)
    if cmd.shape != (n_views,):
        raise ValueError(f"commanded angles must have shape ({n_views},), got {cmd.shape}")
    if not np.all(np.isfinite(cmd)):
        raise ValueError("commanded angles contain NaN or inf")
    mask = np.ones((n_views, n_pins), bool) if valid is None else np.asarray(valid, bool)
    if mask.shape != (n_views, n_pins):
        raise ValueError(f"valid must have shape ({n_views}, {n_pins}), got {mask.shape}")
    bad = mask & ~np.all(np.isfinite(obs), axis=2)
    if bad.any():
        k, i = np.argwhere(bad)[0]
        raise ValueError(f"observation of pin {i} in view {k} is NaN or inf; withhold it with valid=False")
    per_pin = mask.sum(axis=0)
    if per_pin.min() < 2:
        raise ValueError(f"pin {int(np.argmin(per_pin))} is observed in {per_pin.min()} view(s); need at least 2")
    if angle_unknowns:
        per_view = mask[1:].sum(axis=1)
        if per_view.size and per_view.min() < 1:
            raise ValueError(
                f"view {int(np.argmin(per_view)) + 1} has no valid observation; its angle cannot be fitted"
            )
    unknowns = unknowns_per_pin * n_pins + (n_views - 1 if angle_unknowns else 0)
    equations = rows_per_obs * int(mask.sum())
    if equations < unknowns:
        raise ValueError(f"{equations} equations for {unknowns} unknowns: too few observations")
    return obs, cmd - cmd[0], mask


def _checked(fit: PoseFit) -> PoseFit:
    """A fit is returned only when finite: one that diverged (on a wild observation, say) is refused."""
    if not (np.all(np.isfinite(fit.tips_mm)) and np.all(np.isfinite(fit.view_angles_rad)) and np.isfinite(fit.rms_px)):
        raise ValueError(f"{fit.method} fit diverged: non-finite tips, angles or residuals (an outlying observation?)")
    return fit


def _residuals(calibration, obs, tips, angles, mask):
    predicted = project(calibration, rotate_about_axis(tips[None, :, :], angles[:, None]))
    res = obs - predicted
    res[~mask] = np.nan
    return res


# --------------------------------------------------------------------------- triangulation


class _Triangulator:
    """Linear triangulation (paper 000, eq. 4) with the angle-independent rows computed once.

    Each view gives x_C - a z_C = 0 and y_C - b z_C = 0, linear in the tip P:
    g . (Ry(theta) P) = -Lz g_z with g = T[0] - a T[2] or T[1] - b T[2].
    """

    def __init__(self, calibration: Calibration, obs: np.ndarray, mask: np.ndarray):
        rot = calibration.rotation
        ab = normalized_coordinates(calibration, np.where(mask[..., None], obs, 0.0))
        self.rows = rot[None, None, :2, :] - ab[..., None] * rot[2]  # (K, N, 2, 3)
        self.rows *= mask[..., None, None]
        self.rhs = -calibration.axis_distance_mm * self.rows[..., 2]  # (K, N, 2)

    def __call__(self, view_angles_rad: np.ndarray) -> np.ndarray:
        turned = self.rows @ shaft_rotation_matrix(view_angles_rad)[:, None, :, :]
        normal = np.einsum("kijm,kijn->imn", turned, turned)
        rhs = np.einsum("kijm,kij->im", turned, self.rhs)
        try:
            return np.linalg.solve(normal, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise ValueError("triangulation is degenerate: the views do not constrain every pin") from None


def triangulate(
    calibration: Calibration, observations_uv: np.ndarray, view_angles_rad: np.ndarray, valid: np.ndarray | None = None
) -> np.ndarray:
    """Linear triangulation of each pin from its views at known angles (paper 000, eq. 4).

    Each valid observation gives two rows, linear in the tip, of x_C - a z_C = 0 and
    y_C - b z_C = 0 (a, b its normalised coordinates); the rows of all views are solved in least
    squares per pin.

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    observations_uv : array_like (K, N, 2)
        (u, v) of each pin in each view, px.
    view_angles_rad : array_like (K,)
        Shaft angle of each view from the first, rad.
    valid : array_like (K, N) of bool, optional
        Observations to use (withheld ones may hold NaN).  Default: all.

    Returns
    -------
    ndarray (N, 3)
        Tips in frame R at the first view's pose, mm.

    Raises
    ------
    ValueError
        If the views do not constrain every pin (the normal equations are singular).

    Examples
    --------
    Three pins seen in eight views 45 deg apart, the true shaft angles off the commanded ones by
    up to 0.4 deg, noise-free observations:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, project, rotate_about_axis
    >>> from pipeline.pose import triangulate
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (0.003, -0.002))
    >>> tips = np.array([[6.0, -5.0, 8.0], [-4.5, -5.2, 8.0], [9.0, -4.8, 4.0]])
    >>> commanded = np.deg2rad(np.arange(0.0, 360.0, 45.0))
    >>> true = commanded + np.deg2rad([0.0, 0.3, -0.2, 0.1, 0.4, -0.3, 0.2, -0.1])
    >>> observations = project(cal, rotate_about_axis(tips[None], true[:, None]))  # (K, N, 2) px
    >>> np.round(triangulate(cal, observations, true), 9)
    array([[ 6. , -5. ,  8. ],
           [-4.5, -5.2,  8. ],
           [ 9. , -4.8,  4. ]])
    """
    obs = np.asarray(observations_uv, dtype=float)
    mask = np.ones(obs.shape[:2], bool) if valid is None else np.asarray(valid, bool)
    return _Triangulator(calibration, obs, mask)(np.asarray(view_angles_rad, float))


def fit_noniterative(calibration: Calibration, observations_uv, commanded_rad, valid=None) -> PoseFit:
    """Triangulate every pin with the commanded shaft angles (paper 000, eq. 4).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    observations_uv : array_like (K, N, 2)
        (u, v) of each pin in each view, px (withheld ones may hold NaN).
    commanded_rad : array_like (K,)
        Commanded shaft angle of each view, rad; taken relative to the first.
    valid : array_like (K, N) of bool, optional
        Observations to use.  Default: all.

    Returns
    -------
    PoseFit
        ``method`` ``noniterative``, the view angles the commanded ones, ``iterations`` 1.

    Raises
    ------
    ValueError
        If the inputs are malformed (shapes, NaN in a valid observation, fewer than 2 views of a
        pin, too few equations), or the triangulation is degenerate.

    Examples
    --------
    Three pins seen in eight views 45 deg apart, the true shaft angles off the commanded ones by
    up to 0.4 deg, noise-free observations:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, project, rotate_about_axis
    >>> from pipeline.pose import fit_noniterative
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (0.003, -0.002))
    >>> tips = np.array([[6.0, -5.0, 8.0], [-4.5, -5.2, 8.0], [9.0, -4.8, 4.0]])
    >>> commanded = np.deg2rad(np.arange(0.0, 360.0, 45.0))
    >>> true = commanded + np.deg2rad([0.0, 0.3, -0.2, 0.1, 0.4, -0.3, 0.2, -0.1])
    >>> observations = project(cal, rotate_about_axis(tips[None], true[:, None]))  # (K, N, 2) px
    >>> fit = fit_noniterative(cal, observations, commanded)
    >>> fit.method, fit.converged, fit.iterations
    ('noniterative', True, 1)
    >>> round(float(np.abs(fit.tips_mm - tips).max()), 4)  # the angle errors move the tips, mm
    0.0156
    >>> exact = fit_noniterative(cal, observations, true)  # with the true angles it is exact
    >>> np.allclose(exact.tips_mm, tips, atol=1e-9)
    True
    """
    obs, angles, mask = _prepare(observations_uv, commanded_rad, valid, 3, 2, angle_unknowns=False)
    tips = triangulate(calibration, obs, angles, mask)
    return _checked(PoseFit(tips, angles, _residuals(calibration, obs, tips, angles, mask), True, 1, "noniterative"))


# --------------------------------------------------------------------------- paper 000, Fig. 3


def fit_shared_centre_circles(points_xz: np.ndarray, weights: np.ndarray):
    """Least-squares circles with one shared centre and a radius per pin (paper 000, eq. 9-11).

    Solves b1 x + b2 z - b_r,i = x^2 + z^2 over all pins at once (eq. 11), with the centre
    (b1 / 2, b2 / 2) shared and b_r,i per pin.

    Parameters
    ----------
    points_xz : ndarray (K, N, 2)
        Position (x, z) of each pin in each view, mm.
    weights : ndarray (K, N)
        1 for a position to use, 0 to ignore it.

    Returns
    -------
    centre_xz : ndarray (2,)
        The shared centre, mm.
    radii : ndarray (N,)
        Each pin's radius about it, mm.

    Raises
    ------
    ValueError
        If the positions do not span a circle (singular normal equations) or a fitted radius is
        not positive.

    Examples
    --------
    Three pins turned through eight views about a centre at (0.5, -0.2) mm:

    >>> import numpy as np
    >>> from pipeline.camera import rotate_xz
    >>> from pipeline.pose import fit_shared_centre_circles
    >>> start = np.array([[6.0, 8.0], [-4.5, 8.0], [9.0, 4.0]])
    >>> angles = np.deg2rad(np.arange(0.0, 360.0, 45.0))
    >>> points = rotate_xz(start[None], angles[:, None]) + [0.5, -0.2]
    >>> centre, radii = fit_shared_centre_circles(points, np.ones((8, 3)))
    >>> np.round(centre, 9) + 0.0, np.round(radii, 6)
    (array([ 0.5, -0.2]), array([10.      ,  9.17878 ,  9.848858]))
    """
    n_pins = points_xz.shape[1]
    w = weights[..., None]
    target = np.sum(points_xz**2, axis=2)  # (K, N)
    # normal equations of eq. 11, unknowns (b1, b2, beta_1..beta_N) with beta_i = -b_r,i
    normal = np.zeros((2 + n_pins, 2 + n_pins))
    normal[:2, :2] = np.einsum("kia,kib->ab", points_xz * w, points_xz)
    cross = np.sum(points_xz * w, axis=0)  # (N, 2)
    normal[:2, 2:] = cross.T
    normal[2:, :2] = cross
    normal[2:, 2:] = np.diag(weights.sum(axis=0))
    rhs = np.concatenate((np.einsum("kia,ki->a", points_xz * w, target), np.sum(weights * target, axis=0)))
    try:
        sol = np.linalg.solve(normal, rhs)
    except np.linalg.LinAlgError:
        raise ValueError("circle fit is degenerate: the pins' positions do not span a circle") from None
    centre = sol[:2] / 2
    radii_sq = centre @ centre + sol[2:]
    if np.any(radii_sq <= 0):
        raise ValueError("circle fit failed: a pin's trajectory has no positive radius")
    return centre, np.sqrt(radii_sq)


def fit_iterative(
    calibration: Calibration, observations_uv, commanded_rad, valid=None, options: IterativeOptions = IterativeOptions()
) -> PoseFit:
    """The paper's iterative pose fit (paper 000, Fig. 3, eq. 8-16).

    Each outer iteration: positions of every pin in every view (the triangulated tip turned to
    the view and moved onto that view's back-projection ray), a circle fit with one shared centre
    (eq. 11), then Gauss-Newton on the start angles theta_0,i and view angles theta_K,k (k >= 2)
    using the image x-coordinates only (eq. 7, 12-16; the sum includes the first view, which fixes
    the gauge), and a new triangulation with the fitted angles.  The x-model is eq. 7 generalised
    to the calibrated tilt and the fitted centre: the projection of (c_x + r sin, y, c_z + r cos).
    M = 1 is the non-iterative triangulation, as in the paper.

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    observations_uv : array_like (K, N, 2)
        (u, v) of each pin in each view, px (withheld ones may hold NaN).
    commanded_rad : array_like (K,)
        Commanded shaft angle of each view, rad; taken relative to the first.
    valid : array_like (K, N) of bool, optional
        Observations to use.  Default: all.
    options : IterativeOptions, optional
        Iteration counts, weights and stopping rules.

    Returns
    -------
    PoseFit
        ``method`` ``iterative``; ``iterations`` counts the outer iterations.

    Raises
    ------
    ValueError
        If the inputs are malformed (see :func:`fit_noniterative`; here every view k >= 2 also
        needs a valid observation), ``options.outer_iterations`` is below 1, the circle or angle
        fit is degenerate, or the fit diverges.

    Examples
    --------
    Three pins seen in eight views 45 deg apart, the true shaft angles off the commanded ones by
    up to 0.4 deg, noise-free observations:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, project, rotate_about_axis
    >>> from pipeline.pose import IterativeOptions, fit_iterative
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (0.003, -0.002))
    >>> tips = np.array([[6.0, -5.0, 8.0], [-4.5, -5.2, 8.0], [9.0, -4.8, 4.0]])
    >>> commanded = np.deg2rad(np.arange(0.0, 360.0, 45.0))
    >>> true = commanded + np.deg2rad([0.0, 0.3, -0.2, 0.1, 0.4, -0.3, 0.2, -0.1])
    >>> observations = project(cal, rotate_about_axis(tips[None], true[:, None]))  # (K, N, 2) px
    >>> fit = fit_iterative(cal, observations, commanded, options=IterativeOptions(outer_iterations=40))
    >>> fit.method, fit.converged
    ('iterative', True)
    >>> bool(np.abs(fit.tips_mm - tips).max() < 1e-6), bool(np.abs(fit.view_angles_rad - true).max() < 1e-6)
    (True, True)
    """
    obs, angles, mask = _prepare(observations_uv, commanded_rad, valid, 2, 1, angle_unknowns=True)
    n_views, n_pins = mask.shape
    if options.outer_iterations < 1:
        raise ValueError("outer_iterations must be >= 1")
    triangulator = _Triangulator(calibration, obs, mask)
    tips = triangulator(angles)
    rays = ray_directions(calibration, np.where(mask[..., None], obs, 0.0))
    lz = calibration.axis_distance_mm
    origin = np.array([0.0, 0.0, -lz])
    weights = mask.astype(float)
    row_weight = weights * options.weight_other_views  # W of eq. 15 weights residual rows
    row_weight[0] = weights[0] * options.weight_first_view
    u_obs = np.where(mask, obs[..., 0], 0.0)
    fx = calibration.focal_length_px
    cx = calibration.principal_point_px[0]
    (r00, r01, r02), _, (r20, r21, r22) = calibration.rotation
    n_par = n_pins + n_views - 1
    normal = np.zeros((n_par, n_par))
    pin_diag = np.arange(n_pins)
    view_diag = np.arange(n_pins, n_par)
    converged = options.outer_iterations == 1
    outer = 1
    for outer in range(2, options.outer_iterations + 1):  # noqa: B007 - the count is reported after the loop
        turned = rotate_about_axis(tips[None, :, :], angles[:, None])
        along = np.einsum("kij,kij->ki", turned - origin, rays)
        on_ray = origin + rays * along[..., None]
        centre, radii = fit_shared_centre_circles(on_ray[..., [0, 2]], weights)
        # the angle-independent parts of the camera-frame coordinates
        x_fixed = r01 * tips[:, 1] + r02 * (centre[1] + lz) + r00 * centre[0]
        z_fixed = r21 * tips[:, 1] + r22 * (centre[1] + lz) + r20 * centre[0]
        theta0 = np.arctan2(tips[:, 0] - centre[0], tips[:, 2] - centre[1])
        theta_k = angles.copy()
        for _ in range(options.inner_iterations):
            s = theta0[None, :] + theta_k[:, None]  # (K, N)
            rs, rc = radii * np.sin(s), radii * np.cos(s)
            xc = x_fixed + r00 * rs + r02 * rc
            zc = z_fixed + r20 * rs + r22 * rc
            du = fx * ((r00 * rc - r02 * rs) * zc - xc * (r20 * rc - r22 * rs)) / zc**2
            residual = u_obs - (cx + fx * xc / zc)
            wdu = row_weight * du
            block = wdu * du  # J^T W J of eq. 15 in blocks: pins x pins and views x views are diagonal
            normal[pin_diag, pin_diag] = block.sum(axis=0)
            normal[view_diag, view_diag] = block[1:].sum(axis=1)
            normal[:n_pins, n_pins:] = block[1:].T
            normal[n_pins:, :n_pins] = block[1:]
            grad = wdu * residual
            try:
                step = np.linalg.solve(normal, np.concatenate((grad.sum(axis=0), grad[1:].sum(axis=1))))
            except np.linalg.LinAlgError:
                raise ValueError("angle fit is degenerate: the views do not constrain the angles") from None
            theta0 += step[:n_pins]
            theta_k[1:] += step[n_pins:]
            if np.max(np.abs(step)) < options.angle_tol_rad:
                break
        moved = np.max(np.abs(theta_k - angles))
        angles = theta_k
        tips = triangulator(angles)
        if moved < options.angle_tol_rad or float(np.sum(row_weight * residual**2)) < options.residual_tol_px2:
            converged = True
            break
    return _checked(
        PoseFit(tips, angles, _residuals(calibration, obs, tips, angles, mask), converged, outer, "iterative")
    )


# --------------------------------------------------------------------------- joint and MAP


def _bundle_adjust(
    calibration, obs, angles, mask, prior: AnglePrior | None, options: JointOptions, method: str
) -> PoseFit:
    """Gauss-Newton over tips (3N), view angles k >= 2 and optionally the runout (x, z) of every view,
    the normal equations built in blocks."""
    n_views, n_pins = mask.shape
    tips = _Triangulator(calibration, obs, mask)(angles)
    with_runout = options.runout_sigma_mm > 0 and options.obs_sigma_px > 0
    n_geo = 3 * n_pins + n_views - 1
    n_par = n_geo + (2 * n_views if with_runout else 0)
    runout = np.zeros((n_views, 2))
    runout_weight_sq = (options.obs_sigma_px / options.runout_sigma_mm) ** 2 if with_runout else 0.0
    rot = calibration.rotation
    fx = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    lz = calibration.axis_distance_mm
    weights = mask.astype(float)
    measured = np.where(mask[..., None], obs, 0.0)
    if prior is not None:
        mean = np.asarray(prior.mean_offset_rad, float)
        sigma = np.asarray(prior.sigma_rad, float)
        if mean.shape != (n_views,) or sigma.shape != (n_views,):
            raise ValueError(f"angle prior must have shape ({n_views},)")
        if np.any(sigma[1:] <= 0) or not prior.obs_sigma_px > 0:
            raise ValueError("angle prior widths and obs_sigma_px must be positive")
        prior_weight_sq = (prior.obs_sigma_px / sigma[1:]) ** 2
        prior_target = angles[1:] + mean[1:] - mean[0]
    pin_idx = 3 * np.arange(n_pins)[:, None] + np.arange(3)
    view_idx = np.arange(3 * n_pins, n_geo)
    run_idx = n_geo + 2 * np.arange(n_views)[:, None] + np.arange(2)  # (K, 2)

    def evaluate(tips, angles, runout):
        mats = shaft_rotation_matrix(angles)
        q = np.einsum("kmn,in->kim", mats, tips)  # (K, N, 3) turned tips, runout excluded
        shift = np.stack((runout[:, 0], np.zeros(n_views), runout[:, 1]), axis=1)[:, None, :]
        p_c = (q + shift + np.array([0.0, 0.0, lz])) @ rot.T
        inv_z = 1.0 / p_c[..., 2]
        res = np.empty((n_views, n_pins, 2))
        res[..., 0] = measured[..., 0] - (cx + fx * p_c[..., 0] * inv_z)
        res[..., 1] = measured[..., 1] - (cy - fx * p_c[..., 1] * inv_z)
        res *= weights[..., None]
        cost = float(np.sum(res**2))
        if prior is not None:
            cost += float(np.sum(prior_weight_sq * (prior_target - angles[1:]) ** 2))
        cost += runout_weight_sq * float(np.sum(runout**2))
        return cost, res, q, p_c, inv_z, mats

    cost, res, q, p_c, inv_z, mats = evaluate(tips, angles, runout)
    normal = np.zeros((n_par, n_par))
    converged = False
    iteration = 0
    for iteration in range(1, options.max_iterations + 1):  # noqa: B007 - the count is reported after the loop
        d_proj = np.zeros((n_views, n_pins, 2, 3))  # d(u, v) / d p_C
        d_proj[..., 0, 0] = fx * inv_z
        d_proj[..., 0, 2] = -fx * p_c[..., 0] * inv_z**2
        d_proj[..., 1, 1] = -fx * inv_z
        d_proj[..., 1, 2] = fx * p_c[..., 1] * inv_z**2
        d_proj *= weights[..., None, None]
        d_q = d_proj @ rot  # d(u, v) / dq
        d_tip = d_q @ mats[:, None, :, :]  # dq/dP = Ry
        d_angle = np.einsum("kiam,kim->kia", d_q, np.stack((q[..., 2], np.zeros_like(inv_z), -q[..., 0]), -1))
        normal[pin_idx[:, :, None], pin_idx[:, None, :]] = np.einsum("kiam,kian->imn", d_tip, d_tip)
        cross = np.einsum("kiam,kia->imk", d_tip[1:], d_angle[1:])  # (N, 3, K-1)
        normal[: 3 * n_pins, 3 * n_pins : n_geo] = cross.reshape(3 * n_pins, n_views - 1)
        normal[3 * n_pins : n_geo, : 3 * n_pins] = normal[: 3 * n_pins, 3 * n_pins : n_geo].T
        normal[view_idx, view_idx] = np.einsum("kia,kia->k", d_angle[1:], d_angle[1:])
        grad = np.concatenate(
            (np.einsum("kiam,kia->im", d_tip, res).reshape(-1), np.einsum("kia,kia->k", d_angle[1:], res[1:]))
        )
        if prior is not None:
            normal[view_idx, view_idx] += prior_weight_sq
            grad[3 * n_pins : n_geo] += prior_weight_sq * (prior_target - angles[1:])
        if with_runout:
            d_run = d_q[..., [0, 2]]  # (K, N, 2, 2): runout moves q along x and z
            normal[run_idx[:, :, None], run_idx[:, None, :]] = np.einsum(
                "kiar,kias->krs", d_run, d_run
            ) + runout_weight_sq * np.eye(2)
            tip_run = np.einsum("kiam,kiar->imkr", d_tip, d_run).reshape(3 * n_pins, 2 * n_views)
            normal[: 3 * n_pins, n_geo:] = tip_run
            normal[n_geo:, : 3 * n_pins] = tip_run.T
            angle_run = np.einsum("kia,kiar->kr", d_angle[1:], d_run[1:])  # (K-1, 2), view k's own runout
            normal[view_idx[:, None], run_idx[1:]] = angle_run
            normal[run_idx[1:], view_idx[:, None]] = angle_run
            grad = np.concatenate(
                (grad, (np.einsum("kiar,kia->kr", d_run, res) - runout_weight_sq * runout).reshape(-1))
            )
        try:
            step = np.linalg.solve(normal, grad)
        except np.linalg.LinAlgError:
            raise ValueError(f"{method} fit is degenerate: the views do not constrain every unknown") from None
        # a step this small is at the optimum: the cost no longer resolves it, so take it as it is
        small = np.max(np.abs(step)) < options.step_tol
        scale = 1.0
        while True:
            new_tips = tips + scale * step[: 3 * n_pins].reshape(n_pins, 3)
            new_angles = angles.copy()
            new_angles[1:] += scale * step[3 * n_pins : n_geo]
            new_runout = runout + scale * step[n_geo:].reshape(-1, 2) if with_runout else runout
            if small:
                break
            new = evaluate(new_tips, new_angles, new_runout)
            if new[0] <= cost * (1 + 1e-10) or scale < 1e-3:  # round-off margin near the optimum
                break
            scale /= 2
        tips, angles, runout = new_tips, new_angles, new_runout
        if small:
            converged = True
            break
        cost, res, q, p_c, inv_z, mats = new
    return _checked(
        PoseFit(tips, angles, _residuals(calibration, obs, tips, angles, mask), converged, iteration, method)
    )


def fit_joint(
    calibration: Calibration, observations_uv, commanded_rad, valid=None, options: JointOptions = JointOptions()
) -> PoseFit:
    """Joint least squares over all tips and the view angles k >= 2 (our bundle adjustment).

    Minimises the sum of squared (u, v) reprojection errors of every valid observation over the
    3N tip coordinates and K - 1 view angles (the first view fixes the gauge), by Gauss-Newton
    with an analytic Jacobian, starting from the non-iterative triangulation.  With
    ``options.runout_sigma_mm`` and ``options.obs_sigma_px`` set, the runout of every view is fitted
    as a nuisance with a Gaussian prior (see :class:`JointOptions`).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    observations_uv : array_like (K, N, 2)
        (u, v) of each pin in each view, px (withheld ones may hold NaN).
    commanded_rad : array_like (K,)
        Commanded shaft angle of each view, rad; taken relative to the first, and the starting
        point of the fitted angles.
    valid : array_like (K, N) of bool, optional
        Observations to use.  Default: all.
    options : JointOptions, optional
        Iteration limit, stopping rule and the runout model.

    Returns
    -------
    PoseFit
        ``method`` ``joint``, with the fitted view angles.

    Raises
    ------
    ValueError
        If the inputs are malformed (see :func:`fit_noniterative`; here every view k >= 2 also
        needs a valid observation), the normal equations are singular, or the fit diverges.

    Examples
    --------
    Three pins seen in eight views 45 deg apart, the true shaft angles off the commanded ones by
    up to 0.4 deg, noise-free observations:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, project, rotate_about_axis
    >>> from pipeline.pose import fit_joint
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (0.003, -0.002))
    >>> tips = np.array([[6.0, -5.0, 8.0], [-4.5, -5.2, 8.0], [9.0, -4.8, 4.0]])
    >>> commanded = np.deg2rad(np.arange(0.0, 360.0, 45.0))
    >>> true = commanded + np.deg2rad([0.0, 0.3, -0.2, 0.1, 0.4, -0.3, 0.2, -0.1])
    >>> observations = project(cal, rotate_about_axis(tips[None], true[:, None]))  # (K, N, 2) px
    >>> fit = fit_joint(cal, observations, commanded)
    >>> fit.method, fit.converged
    ('joint', True)
    >>> np.allclose(fit.tips_mm, tips, atol=1e-9), np.allclose(fit.view_angles_rad, true, atol=1e-12)
    (True, True)

    An occluded observation is withheld with ``valid``; its NaN is then ignored:

    >>> valid = np.ones((8, 3), bool)
    >>> valid[3, 1] = False
    >>> observations[3, 1] = np.nan
    >>> np.allclose(fit_joint(cal, observations, commanded, valid).tips_mm, tips, atol=1e-9)
    True
    >>> fit_joint(cal, observations, commanded)
    Traceback (most recent call last):
        ...
    ValueError: observation of pin 1 in view 3 is NaN or inf; withhold it with valid=False
    """
    obs, angles, mask = _prepare(observations_uv, commanded_rad, valid, 3, 2, angle_unknowns=True)
    return _bundle_adjust(calibration, obs, angles, mask, None, options, "joint")


def fit_map(
    calibration: Calibration,
    observations_uv,
    commanded_rad,
    prior: AnglePrior,
    valid=None,
    options: JointOptions = JointOptions(),
) -> PoseFit:
    """The joint fit with a Gaussian prior on each view angle around its commanded value.

    Adds the rows obs_sigma_px / sigma_k * (commanded_k + mean_k - theta_k), so that the fit is the
    maximum a posteriori estimate under Gaussian image noise and Gaussian angle errors.

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    observations_uv : array_like (K, N, 2)
        (u, v) of each pin in each view, px (withheld ones may hold NaN).
    commanded_rad : array_like (K,)
        Commanded shaft angle of each view, rad; taken relative to the first.
    prior : AnglePrior
        The Gaussian prior on each view angle (shapes (K,)).
    valid : array_like (K, N) of bool, optional
        Observations to use.  Default: all.
    options : JointOptions, optional
        Iteration limit, stopping rule and the runout model.

    Returns
    -------
    PoseFit
        ``method`` ``map``, with the fitted view angles.

    Raises
    ------
    ValueError
        If the inputs are malformed (see :func:`fit_noniterative`), the prior's shapes are not
        (K,) or its widths or ``obs_sigma_px`` are not positive, the normal equations are
        singular, or the fit diverges.

    Examples
    --------
    Three pins seen in eight views 45 deg apart, the true shaft angles off the commanded ones by
    up to 0.4 deg, noise-free observations:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, project, rotate_about_axis
    >>> from pipeline.pose import AnglePrior, fit_map
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (0.003, -0.002))
    >>> tips = np.array([[6.0, -5.0, 8.0], [-4.5, -5.2, 8.0], [9.0, -4.8, 4.0]])
    >>> commanded = np.deg2rad(np.arange(0.0, 360.0, 45.0))
    >>> true = commanded + np.deg2rad([0.0, 0.3, -0.2, 0.1, 0.4, -0.3, 0.2, -0.1])
    >>> observations = project(cal, rotate_about_axis(tips[None], true[:, None]))  # (K, N, 2) px
    >>> prior = AnglePrior(np.zeros(8), np.full(8, np.deg2rad(0.5)), obs_sigma_px=0.1)
    >>> fit = fit_map(cal, observations, commanded, prior)
    >>> fit.method, fit.converged
    ('map', True)
    >>> bool(np.abs(fit.tips_mm - tips).max() < 1e-3)  # the prior holds the angles back a little
    True
    >>> np.allclose(fit_map(cal, observations, true, prior).tips_mm, tips, atol=1e-9)
    True
    """
    obs, angles, mask = _prepare(observations_uv, commanded_rad, valid, 3, 2, angle_unknowns=False)
    return _bundle_adjust(calibration, obs, angles, mask, prior, options, "map")
