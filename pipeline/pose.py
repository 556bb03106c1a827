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

Every estimator also solves a batch: ``(T, K, N, 2)`` observations (commanded angles ``(K,)`` or
``(T, K)``, ``valid`` ``(K, N)`` or ``(T, K, N)``) give a :class:`PoseFits`, every trial solved
together with its own stopping point, its failure recorded rather than raised.  A single trial is
a batch of one: the two give the same answers to round-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import (
    Calibration,
    normalized_coordinates,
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
    lone_view_tol_rad : float, optional
        A later view with one valid pin, in a fit that stops before meeting its stopping rule, is
        refused when its angle is still this far from where the loop is heading (the last move
        times r / (1 - r), r the ratio of the last two moves), or when r >= 1, rad.  Default 0.01
        (0.57 deg: on the default rig's 2- and 4-pin parts a one-pin view stops at M = 10 up to
        0.005 rad from where it is heading, within its own noise of 0.4-1.4 deg; one stalled near
        the tangent is 0.07 rad or more away).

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
    lone_view_tol_rad: float = 0.01  # 0.57 deg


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


# --------------------------------------------------------------------------- batches and input checks


@dataclass(frozen=True)
class PoseFits:
    """Results of one estimator on a batch of T trials of the same shape (one ``PoseFit`` each).

    Attributes
    ----------
    tips_mm : ndarray (T, N, 3)
        Pin tips of each trial in frame R at its first view's pose, mm; NaN for a failed trial.
    view_angles_rad : ndarray (T, K)
        Shaft angle of each view from the first, rad; NaN for a failed trial.
    residuals_px : ndarray (T, K, N, 2)
        Observed minus predicted (u, v), px; NaN where withheld and for a failed trial.
    converged : ndarray (T,) of bool
        Whether each fit met its stopping rule (False for a failed trial).
    iterations : ndarray (T,) of int
        Iterations each fit took.
    method : str
        Estimator name.
    failures : tuple of str
        Why each trial failed, the message a single fit raises; ``""`` where it succeeded.

    Examples
    --------
    Indexing gives one trial's :class:`PoseFit`, or raises ValueError with its failure:

    >>> import numpy as np
    >>> from pipeline.pose import PoseFits
    >>> fits = PoseFits(np.zeros((2, 1, 3)), np.zeros((2, 2)), np.zeros((2, 2, 1, 2)), np.array([True, False]),
    ...                 np.array([3, 0]), "joint", ("", "joint fit diverged"))
    >>> len(fits), fits.ok.tolist(), fits[0].iterations
    (2, [True, False], 3)
    >>> fits[1]
    Traceback (most recent call last):
        ...
    ValueError: joint fit diverged
    """

    tips_mm: np.ndarray
    view_angles_rad: np.ndarray
    residuals_px: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    method: str
    failures: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.failures)

    @property
    def ok(self) -> np.ndarray:
        """(T,) bool: which trials have a fit."""
        return np.array([not f for f in self.failures], bool)

    def __getitem__(self, t: int) -> PoseFit:
        if self.failures[t]:
            raise ValueError(self.failures[t])
        return PoseFit(
            self.tips_mm[t],
            self.view_angles_rad[t],
            self.residuals_px[t],
            bool(self.converged[t]),
            int(self.iterations[t]),
            self.method,
        )


def _inputs(observations_uv, commanded_rad, valid):
    """Shapes checked and made batches: obs (T, K, N, 2), angles (T, K) from the first view, mask
    (T, K, N), and whether the call was a single trial.  Malformed shapes raise for the whole call."""
    obs = np.asarray(observations_uv, dtype=float)
    single = obs.ndim == 3
    if obs.ndim not in (3, 4) or obs.shape[-1] != 2:
        raise ValueError(
            f"observations must be a (K, N, 2) array of (u, v) px (or (T, K, N, 2), a batch), got shape {obs.shape}"
        )
    if single:
        obs = obs[None]
    n_trials, n_views, n_pins = obs.shape[:3]
    if n_views < 2:
        raise ValueError(f"need at least 2 views to locate pins, got {n_views}")
    if n_pins < 1:
        raise ValueError("need at least one pin")
    cmd = np.asarray(commanded_rad, dtype=float)
    if cmd.shape not in ((n_views,), (n_trials, n_views)):
        raise ValueError(f"commanded angles must have shape ({n_views},), got {cmd.shape}")
    if not np.all(np.isfinite(cmd)):
        raise ValueError("commanded angles contain NaN or inf")
    cmd = np.broadcast_to(cmd, (n_trials, n_views))
    if valid is None:
        mask = np.ones((n_trials, n_views, n_pins), bool)
    else:
        mask = np.asarray(valid, bool)
        if mask.shape not in ((n_views, n_pins), (n_trials, n_views, n_pins)):
            raise ValueError(f"valid must have shape ({n_views}, {n_pins}), got {mask.shape}")
        mask = np.broadcast_to(mask, (n_trials, n_views, n_pins))
    return obs, cmd - cmd[:, :1], mask, single


def _input_failures(obs, mask, unknowns_per_pin: int, rows_per_obs: int, angle_unknowns: bool) -> list[str]:
    """Why each trial's observations cannot be fitted (``""`` where they can), in the order checked."""
    n_trials, n_views, n_pins = mask.shape
    unknowns = unknowns_per_pin * n_pins + (n_views - 1 if angle_unknowns else 0)
    failures = [""] * n_trials
    if mask.all():  # every observation valid: only non-finite ones or too few can fail
        if np.isfinite(obs).all() and rows_per_obs * n_views * n_pins >= unknowns:
            return failures
    bad = mask & ~np.isfinite(obs).all(axis=3)
    per_pin = mask.sum(axis=1)  # (T, N)
    per_view = mask[:, 1:].sum(axis=2)  # (T, K - 1)
    equations = rows_per_obs * mask.sum(axis=(1, 2))
    flagged = bad.any(axis=(1, 2)) | (per_pin.min(axis=1) < 2) | (equations < unknowns)
    if angle_unknowns:
        flagged |= per_view.min(axis=1) < 1
    for t in np.flatnonzero(flagged):
        if bad[t].any():
            k, i = np.argwhere(bad[t])[0]
            failures[t] = f"observation of pin {i} in view {k} is NaN or inf; withhold it with valid=False"
        elif per_pin[t].min() < 2:
            i = int(np.argmin(per_pin[t]))
            failures[t] = f"pin {i} is observed in {per_pin[t, i]} view(s); need at least 2"
        elif angle_unknowns and per_view[t].min() < 1:
            failures[t] = f"view {int(np.argmin(per_view[t])) + 1} has no valid observation; its angle cannot be fitted"
        else:
            failures[t] = f"{equations[t]} equations for {unknowns} unknowns: too few observations"
    return failures


def _solve(normal: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve a stack of T normal equations (T, ..., P, P) x = (T, ..., P); a singular one gives NaN
    and True in the (T,) second result, the others their solutions."""
    try:
        return np.linalg.solve(normal, rhs[..., None])[..., 0], np.zeros(len(normal), bool)
    except np.linalg.LinAlgError:
        x, singular = np.full(rhs.shape, np.nan), np.zeros(len(normal), bool)
        for t in range(len(normal)):
            try:
                x[t] = np.linalg.solve(normal[t], rhs[t][..., None])[..., 0]
            except np.linalg.LinAlgError:
                singular[t] = True
        return x, singular


def _fit_batch(method, calibration, observations_uv, commanded_rad, valid, checks, solve):
    """Check the inputs, run ``solve`` on the trials that pass, and gather the results.

    ``checks`` are the arguments of :func:`_input_failures`; ``solve(obs, angles, mask)`` works on a
    batch and returns tips (T, N, 3), angles (T, K), converged (T,), iterations (T,) and failures
    (T strings).  A single trial's failure is raised; a batch records it per trial."""
    obs, angles, mask, single = _inputs(observations_uv, commanded_rad, valid)
    n_trials, n_views, n_pins = mask.shape
    failures = _input_failures(obs, mask, *checks)
    tips = np.full((n_trials, n_pins, 3), np.nan)
    fitted = np.full((n_trials, n_views), np.nan)
    converged = np.zeros(n_trials, bool)
    iterations = np.zeros(n_trials, int)
    if not any(failures):
        tips, fitted, converged, iterations, failures = solve(obs, angles, mask)
        failures = list(failures)
    elif not all(failures):
        idx = np.array([t for t, f in enumerate(failures) if not f])
        got = solve(obs[idx], angles[idx], mask[idx])
        tips[idx], fitted[idx], converged[idx], iterations[idx] = got[:4]
        for j, t in enumerate(idx):
            failures[t] = got[4][j]
    residuals = _residuals(calibration, obs, tips, fitted, mask)
    # a fit is returned only when its tips, angles and sum of squared residuals are finite
    kept = np.where(mask[..., None], residuals, 0.0)
    finite = np.isfinite(np.einsum("tkic,tkic->t", kept, kept) + tips.sum(axis=(1, 2)) + fitted.sum(axis=1))
    for t in np.flatnonzero(~finite):
        if not failures[t]:  # a fit that diverged (on a wild observation, say) is refused
            failures[t] = f"{method} fit diverged: non-finite tips, angles or residuals (an outlying observation?)"
    if any(failures):
        failed = np.array([bool(f) for f in failures])
        tips, fitted, residuals = tips.copy(), fitted.copy(), residuals.copy()
        tips[failed], fitted[failed], residuals[failed] = np.nan, np.nan, np.nan
        converged = converged & ~failed
    fits = PoseFits(tips, fitted, residuals, converged, iterations, method, tuple(failures))
    return fits[0] if single else fits


def _residuals(calibration, obs, tips, angles, mask):
    """Observed minus predicted (u, v) (T, K, N, 2), px, NaN where withheld (:func:`pipeline.camera.project`)."""
    turned = tips[:, None, :, :] @ np.swapaxes(shaft_rotation_matrix(angles), -1, -2)
    p_c = (turned + np.array([0.0, 0.0, calibration.axis_distance_mm])) @ calibration.rotation.T
    fx = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    res = np.empty(obs.shape)
    res[..., 0] = obs[..., 0] - (cx + fx * p_c[..., 0] / p_c[..., 2])
    res[..., 1] = obs[..., 1] - (cy - fx * p_c[..., 1] / p_c[..., 2])
    if not mask.all():
        res[~mask] = np.nan
    return res


# --------------------------------------------------------------------------- triangulation


class _Triangulator:
    """Linear triangulation (paper 000, eq. 4) of a batch, with the angle-independent rows computed once.

    Each view gives x_C - a z_C = 0 and y_C - b z_C = 0, linear in the tip P:
    g . (Ry(theta) P) = -Lz g_z with g = T[0] - a T[2] or T[1] - b T[2].
    """

    def __init__(self, calibration: Calibration, obs: np.ndarray, mask: np.ndarray):
        rot = calibration.rotation
        every = mask.all()
        ab = normalized_coordinates(calibration, obs if every else np.where(mask[..., None], obs, 0.0))
        self.rows = rot[:2, :] - ab[..., None] * rot[2]  # (T, K, N, 2, 3)
        if not every:
            self.rows *= mask[..., None, None]
        self.rhs = -calibration.axis_distance_mm * self.rows[..., 2]  # (T, K, N, 2)

    def __call__(self, view_angles_rad: np.ndarray, index=slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """Tips (T, N, 3) of the trials ``index`` at their view angles (T, K), and which were singular."""
        rows = self.rows[index]
        n_trials, n_views, n_pins = rows.shape[:3]
        turned = rows @ shaft_rotation_matrix(view_angles_rad)[:, :, None, :, :]
        # sum over views and both rows of each observation: (T, N, 2K, 3)
        stacked = turned.transpose(0, 2, 1, 3, 4).reshape(n_trials, n_pins, 2 * n_views, 3)
        normal = stacked.swapaxes(-1, -2) @ stacked
        rhs = np.einsum("tkijm,tkij->tim", turned, self.rhs[index])
        return _solve(normal, rhs)


_DEGENERATE_TRIANGULATION = "triangulation is degenerate: the views do not constrain every pin"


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
    tips, singular = _Triangulator(calibration, obs[None], mask[None])(np.asarray(view_angles_rad, float)[None])
    if singular[0]:
        raise ValueError(_DEGENERATE_TRIANGULATION)
    return tips[0]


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

    def solve(obs, angles, mask):
        tips, singular = _Triangulator(calibration, obs, mask)(angles)
        failures = [_DEGENERATE_TRIANGULATION if s else "" for s in singular]
        return tips, angles, np.ones(len(obs), bool), np.ones(len(obs), int), failures

    return _fit_batch("noniterative", calibration, observations_uv, commanded_rad, valid, (3, 2, False), solve)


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
    centre, radii, failures = _circles(np.asarray(points_xz, float)[None], np.asarray(weights, float)[None])
    if failures[0]:
        raise ValueError(failures[0])
    return centre[0], radii[0]


def _circles(points_xz: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """:func:`fit_shared_centre_circles` of a batch: points (T, K, N, 2), weights (T, K, N) ->
    centres (T, 2), radii (T, N) and why each trial failed (``""`` where it did not)."""
    n_trials, _, n_pins = weights.shape
    w = weights[..., None]
    target = (points_xz**2).sum(axis=3)  # (T, K, N)
    # normal equations of eq. 11, unknowns (b1, b2, beta_1..beta_N) with beta_i = -b_r,i
    normal = np.zeros((n_trials, 2 + n_pins, 2 + n_pins))
    normal[:, :2, :2] = np.einsum("tkia,tkib->tab", points_xz * w, points_xz)
    cross = (points_xz * w).sum(axis=1)  # (T, N, 2)
    normal[:, :2, 2:] = cross.swapaxes(1, 2)
    normal[:, 2:, :2] = cross
    diag = 2 + np.arange(n_pins)
    normal[:, diag, diag] = weights.sum(axis=1)
    rhs = np.concatenate((np.einsum("tkia,tki->ta", points_xz * w, target), (weights * target).sum(axis=1)), axis=1)
    sol, singular = _solve(normal, rhs)
    # the centre is fixed only by each pin's spread about its own mean position (the 2 x 2 Schur
    # complement of the radii): no spread, or spread along one direction only, leaves it free, yet
    # round-off lets the solve return an arbitrary point
    counts = weights.sum(axis=1)
    scatter = normal[:, :2, :2] - np.einsum("tia,tib,ti->tab", cross, cross, 1 / np.where(counts > 0, counts, np.inf))
    spread = scatter[:, 0, 0] + scatter[:, 1, 1]
    det = scatter[:, 0, 0] * scatter[:, 1, 1] - scatter[:, 0, 1] ** 2
    singular |= (spread <= 1e-12 * (normal[:, 0, 0] + normal[:, 1, 1])) | (det <= 1e-12 * spread**2)
    centre = sol[:, :2] / 2
    radii_sq = (centre**2).sum(axis=1)[:, None] + sol[:, 2:]
    flat = ~singular & (radii_sq <= 0).any(axis=1)
    radii = np.sqrt(np.maximum(radii_sq, 0.0))
    failures = [""] * n_trials
    for t in np.flatnonzero(singular | flat) if singular.any() or flat.any() else ():
        failures[t] = (
            "circle fit is degenerate: the pins' positions do not span a circle"
            if singular[t]
            else "circle fit failed: a pin's trajectory has no positive radius"
        )
    return centre, radii, failures


# a lone pin's fitted angle stands when its mirror angle reprojects it worse by this many times the
# fit's mean squared residual (per coordinate): a 5-sigma separation of the two roots in (u, v)
_MIRROR_MARGIN = 25.0


def _iterative(calibration: Calibration, options: IterativeOptions):
    """The batched solver of :func:`fit_iterative`: each trial runs its own loop (its own stopping
    points); the trials still in a loop are kept in compact working arrays, computed together."""
    lz = calibration.axis_distance_mm
    origin = np.array([0.0, 0.0, -lz])
    fx = calibration.focal_length_px
    cx = calibration.principal_point_px[0]
    (r00, r01, r02), _, (r20, r21, r22) = calibration.rotation

    def solve(obs, angles, mask, restart=True):
        n_trials, n_views, n_pins = mask.shape
        failures = [""] * n_trials
        start, angles = angles, angles.copy()
        triangulator = _Triangulator(calibration, obs, mask)
        tips, singular = triangulator(angles)
        for t in np.flatnonzero(singular):
            failures[t] = failures[t] or _DEGENERATE_TRIANGULATION
        converged = np.full(n_trials, options.outer_iterations == 1)
        iterations = np.ones(n_trials, int)
        work = np.flatnonzero(np.array([not f for f in failures]) & ~converged)
        if not work.size:
            return tips, angles, converged, iterations, failures
        weights = mask[work].astype(float)
        rays = ray_directions(calibration, np.where(mask[work, ..., None], obs[work], 0.0))
        row_weight = weights * options.weight_other_views  # W of eq. 15 weights residual rows
        row_weight[:, 0] = weights[:, 0] * options.weight_first_view
        u_obs = np.where(mask[work], obs[work, ..., 0], 0.0)
        tips_w, angles_w = tips[work], angles[work]
        n_par = n_pins + n_views - 1
        # the diagonals of the pin and view blocks in a flattened (n_par x n_par) normal matrix
        pin_diag = np.arange(n_pins) * (n_par + 1)
        view_diag = np.arange(n_pins, n_par) * (n_par + 1)
        step_last = np.full((len(work), n_views), np.nan)  # the last two outer moves of each view angle
        # which side of its tangent each pin is in each view at the start (the sign of du/dtheta), and
        # whether the loop has moved it to the other: a view of one pin is trusted only on its own side
        side = None
        crossed = np.zeros((n_trials, n_views, n_pins), bool)
        crossed_w = crossed[work]

        def u_slope_sign(theta0, theta_k, radii, x_fixed, z_fixed):
            s = theta0[:, None, :] + theta_k[:, :, None]  # (T, K, N), as in the inner loop
            rs, rc = radii[:, None, :] * np.sin(s), radii[:, None, :] * np.cos(s)
            xc = x_fixed[:, None, :] + r00 * rs + r02 * rc
            zc = z_fixed[:, None, :] + r20 * rs + r22 * rc
            return np.sign((r00 * rc - r02 * rs) * zc - xc * (r20 * rc - r22 * rs))

        for outer in range(2, options.outer_iterations + 1):
            if not work.size:
                break
            iterations[work] = outer
            turned = rotate_about_axis(tips_w[:, None, :, :], angles_w[:, :, None])
            along = np.einsum("tkij,tkij->tki", turned - origin, rays)
            centre, radii, circle_failures = _circles((origin + rays * along[..., None])[..., [0, 2]], weights)
            failed = np.array([bool(f) for f in circle_failures]) if any(circle_failures) else np.zeros(len(work), bool)
            # the angle-independent parts of the camera-frame coordinates
            x_fixed = r01 * tips_w[:, :, 1] + r02 * (centre[:, 1:] + lz) + r00 * centre[:, :1]  # (T, N)
            z_fixed = r21 * tips_w[:, :, 1] + r22 * (centre[:, 1:] + lz) + r20 * centre[:, :1]
            theta0 = np.arctan2(tips_w[:, :, 0] - centre[:, :1], tips_w[:, :, 2] - centre[:, 1:])
            theta_k = angles_w.copy()
            if outer == 2:
                side = u_slope_sign(theta0, theta_k, radii, x_fixed, z_fixed)
            residual = np.zeros(u_obs.shape)
            # the inner loop's working set: positions in the outer one and compact copies
            inner = np.flatnonzero(~failed)
            normal = np.zeros((len(inner), n_par, n_par))
            i_theta0, i_theta_k, i_radii = theta0[inner], theta_k[inner], radii[inner]
            i_x, i_z, i_u, i_w = x_fixed[inner], z_fixed[inner], u_obs[inner], row_weight[inner]
            for _ in range(options.inner_iterations):
                if not inner.size:
                    break
                s = i_theta0[:, None, :] + i_theta_k[:, :, None]  # (T, K, N)
                rs, rc = i_radii[:, None, :] * np.sin(s), i_radii[:, None, :] * np.cos(s)
                xc = i_x[:, None, :] + r00 * rs + r02 * rc
                zc = i_z[:, None, :] + r20 * rs + r22 * rc
                du = fx * ((r00 * rc - r02 * rs) * zc - xc * (r20 * rc - r22 * rs)) / zc**2
                res = i_u - (cx + fx * xc / zc)
                wdu = i_w * du
                block = wdu * du  # J^T W J of eq. 15 in blocks: pins x pins and views x views are diagonal
                flat = normal.reshape(len(normal), -1)
                flat[:, pin_diag] = block.sum(axis=1)
                flat[:, view_diag] = block[:, 1:].sum(axis=2)
                normal[:, :n_pins, n_pins:] = block[:, 1:].swapaxes(1, 2)
                normal[:, n_pins:, :n_pins] = block[:, 1:]
                grad = wdu * res
                step, sing = _solve(normal, np.concatenate((grad.sum(axis=1), grad[:, 1:].sum(axis=2)), axis=1))
                i_theta0 += step[:, :n_pins]
                i_theta_k[:, 1:] += step[:, n_pins:]
                done = sing | (np.abs(step).max(axis=1) < options.angle_tol_rad)
                if done.any():
                    failed[inner[sing]] = True
                    stop = inner[done]
                    theta0[stop], theta_k[stop], residual[stop] = i_theta0[done], i_theta_k[done], res[done]
                    keep = ~done
                    inner, i_theta0, i_theta_k, i_radii = inner[keep], i_theta0[keep], i_theta_k[keep], i_radii[keep]
                    i_x, i_z, i_u, i_w, res = i_x[keep], i_z[keep], i_u[keep], i_w[keep], res[keep]
                    normal = normal[keep]
                residual_inner = res
            if inner.size:
                theta0[inner], theta_k[inner], residual[inner] = i_theta0, i_theta_k, residual_inner
            for t in np.flatnonzero(failed) if failed.any() else ():
                failures[work[t]] = (
                    circle_failures[t] or "angle fit is degenerate: the views do not constrain the angles"
                )
            step_prev, step_last = step_last, theta_k - angles_w
            crossed_w |= u_slope_sign(theta0, theta_k, radii, x_fixed, z_fixed) != side
            moved = np.abs(step_last).max(axis=1)
            angles_w = theta_k
            tips_w, singular = triangulator(angles_w, work if len(work) < n_trials else slice(None))
            if singular.any():
                for t in work[singular & ~failed]:
                    failures[t] = _DEGENERATE_TRIANGULATION
                failed |= singular
            cost = (row_weight * residual**2).sum(axis=(1, 2))
            done = (moved < options.angle_tol_rad) | (cost < options.residual_tol_px2)
            converged[work[done & ~failed]] = True
            finished = done | failed
            if finished.any():
                tips[work[finished]], angles[work[finished]] = tips_w[finished], angles_w[finished]
                crossed[work[finished]] = crossed_w[finished]
                keep = ~finished
                work, tips_w, angles_w, rays = work[keep], tips_w[keep], angles_w[keep], rays[keep]
                step_prev, step_last = step_prev[keep], step_last[keep]
                side, crossed_w = side[keep], crossed_w[keep]
                weights, row_weight, u_obs = weights[keep], row_weight[keep], u_obs[keep]
        tips[work], angles[work], crossed[work] = tips_w, angles_w, crossed_w
        lone = np.argwhere(mask[:, 1:].sum(axis=2, keepdims=True) * mask[:, 1:] == 1)
        if not lone.size:
            return tips, angles, converged, iterations, failures
        stalled = np.zeros((n_trials, n_views), bool)
        if work.size:  # unconverged: the distance left to the loop's fixed point, from its contraction
            with np.errstate(divide="ignore", invalid="ignore"):  # the first view never moves: 0 / 0
                ratio = step_last / step_prev
            left = np.abs(step_last * ratio / (1 - ratio))
            stalled[work] = (ratio >= 1) | (left > options.lone_view_tol_rad)
        mirrors = {}  # trial -> {view: its mirror angle}, where the mirror reprojects clearly better
        for t, k, i in lone:
            if failures[t]:
                continue
            margin_px2, mirror = _mirror_margin(calibration, obs[t, k + 1, i], tips[t, i], angles[t, k + 1])
            one = slice(t, t + 1)
            noise_px2 = np.nanmean(_residuals(calibration, obs[one], tips[one], angles[one], mask[one]) ** 2)
            if crossed[t, k + 1, i]:
                failures[t] = (
                    f"view {k + 1} has one valid pin, and the fit moved its angle across where the pin's ray "
                    "grazes its circle (from the pin's near side to its far side or back), so it did not keep to "
                    "one of the two angles its x-coordinate fits: the angle is ambiguous"
                )
            elif margin_px2 == np.inf:  # u at or past the pin's extreme: the two roots meet at the tangent
                failures[t] = (
                    f"view {k + 1} has one valid pin, and its x-coordinate is at or beyond the pin's extreme (its "
                    "ray misses the pin's circle, where the angles on the near and the far side meet): the angle "
                    "is ambiguous"
                )
            elif margin_px2 < 0 and restart:
                mirrors.setdefault(t, {})[k + 1] = mirror
            elif margin_px2 < 0:
                failures[t] = (
                    f"view {k + 1} has one valid pin, and the other view angle its x-coordinate fits (the pin on "
                    "the other side of its circle, a mirror solution) reprojects it better in (u, v), but the "
                    "fit started there does not stay there: the angle is ambiguous"
                )
            elif margin_px2 < _MIRROR_MARGIN * noise_px2:
                failures[t] = (
                    f"view {k + 1} has one valid pin, and the other view angle its x-coordinate fits (the pin on "
                    "the other side of its circle, a mirror solution) reprojects it about as well in (u, v): "
                    "the angle is ambiguous"
                )
            elif stalled[t, k + 1]:
                failures[t] = (
                    f"view {k + 1} has one valid pin, and the fit had not settled on its angle after "
                    f"{iterations[t]} outer iterations (near where the pin's ray grazes its circle its "
                    "x-coordinate hardly moves with the angle): the angle is unreliable"
                )
        again = np.array([t for t in mirrors if not failures[t]], int)
        if again.size:  # run again from the mirror angles: the loop keeps to the side of the tangent it starts on
            restarted = start[again].copy()
            for j, t in enumerate(again):
                for k, mirror in mirrors[t].items():
                    restarted[j, k] = mirror
            got = solve(obs[again], restarted, mask[again], restart=False)
            tips[again], angles[again], converged[again] = got[:3]
            iterations[again] += got[3]
            for j, t in enumerate(again):
                failures[t] = got[4][j]
        return tips, angles, converged, iterations, failures

    return solve


def _mirror_margin(
    calibration: Calibration, uv_px: np.ndarray, tip_mm: np.ndarray, angle_rad: float
) -> tuple[float, float]:
    """How much worse a lone pin's mirror angle reprojects it in (u, v) than the fitted angle, px^2
    (the squared reprojection error at the mirror less that at the fit; inf where there is no
    mirror), and the mirror angle, rad.

    The x-coordinate of a pin seen alone in a view is met by two shaft angles: the pin where the
    observation's ray plane cuts its circle on the near and on the far side.  With the tip fixed,
    g . (Ry(theta) P) + Lz g_z = 0 (g = T[0] - a T[2]) is A sin theta + B cos theta + C = 0; the root
    nearer the fitted angle is the fitted one, the other its mirror, and v, through the depth,
    tells them apart."""
    rot = calibration.rotation
    g = rot[0] - (uv_px[0] - calibration.principal_point_px[0]) / calibration.focal_length_px * rot[2]
    x0, y0, z0 = tip_mm
    a, b = g[0] * z0 - g[2] * x0, g[0] * x0 + g[2] * z0
    c = g[1] * y0 + calibration.axis_distance_mm * g[2]
    radius = np.hypot(a, b)
    if not abs(c) < radius:
        return np.inf, np.nan
    phi, base = np.arctan2(b, a), np.arcsin(-c / radius)
    roots = np.array([base - phi, np.pi - base - phi])
    roots = angle_rad + (roots - angle_rad + np.pi) % (2 * np.pi) - np.pi  # the turn nearest the fit
    fitted, mirror = roots[np.argsort(np.abs(roots - angle_rad))]
    errors = [
        np.sum(
            (
                _residuals(
                    calibration, uv_px[None, None, None], tip_mm[None, None], np.array([[th]]), np.ones((1, 1, 1), bool)
                )
            )
            ** 2
        )
        for th in (fitted, mirror)
    ]
    return float(errors[1] - errors[0]), float(mirror)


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

    A later view with one valid pin rests on one x-coordinate, which two view angles meet: the pin
    on the near or the far side of its circle, either side of where its ray is tangent to it.  The
    loop keeps to the side of the tangent it starts on, so at the end each such view's other root
    (its mirror) is found in closed form and compared in (u, v), where v tells the two apart
    through the depth.  If the mirror reprojects the pin better, the fit runs once more from the
    mirror angles.  The fit is refused if the mirror is not worse by 25 times the fit's mean
    squared residual; if the loop did not keep to one side (the sign of du/dtheta of the pin
    changed on the way: near the tangent a Gauss-Newton step on u can overshoot it); if the pin's
    ray misses its circle at the end (the observed u at or beyond the pin's extreme, where the two
    roots meet); or if the loop stopped short of its rule with the view's angle not settled (see
    ``IterativeOptions.lone_view_tol_rad``: near the tangent u hardly moves with the angle and the
    loop slows).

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
        ``method`` ``iterative``; ``iterations`` counts the outer iterations (of both runs where
        a one-pin view was fitted again from its mirror).

    Raises
    ------
    ValueError
        If the inputs are malformed (see :func:`fit_noniterative`; here every view k >= 2 also
        needs a valid observation), ``options.outer_iterations`` is below 1, the circle or angle
        fit is degenerate, the fit diverges, or a view of one valid pin is ambiguous (the mirror
        angle its x-coordinate also fits reprojects the pin about as well in (u, v), or better
        even after the fit ran again from it; the loop moved the angle across the tangent; the
        pin's ray misses its circle) or unsettled (the loop stopped short of its rule with that
        view's angle still moving by more than ``options.lone_view_tol_rad``).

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
    if options.outer_iterations < 1:
        raise ValueError("outer_iterations must be >= 1")
    return _fit_batch(
        "iterative", calibration, observations_uv, commanded_rad, valid, (2, 1, True), _iterative(calibration, options)
    )


# --------------------------------------------------------------------------- joint and MAP


def _bundle_adjust(calibration: Calibration, prior: AnglePrior | None, options: JointOptions, method: str):
    """The batched solver of :func:`fit_joint` and :func:`fit_map`: Gauss-Newton over tips (3N), view
    angles k >= 2 and optionally the runout (x, z) of every view, the normal equations of each trial
    built in blocks; each trial stops and halves its steps on its own, the trials still iterating kept in compact
    working arrays."""
    rot = calibration.rotation
    fx = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    offset = np.array([0.0, 0.0, calibration.axis_distance_mm])
    with_runout = options.runout_sigma_mm > 0 and options.obs_sigma_px > 0
    runout_weight_sq = (options.obs_sigma_px / options.runout_sigma_mm) ** 2 if with_runout else 0.0

    def solve(obs, angles, mask):
        n_trials, n_views, n_pins = mask.shape
        failures = [""] * n_trials
        tips, singular = _Triangulator(calibration, obs, mask)(angles)
        for t in np.flatnonzero(singular):
            failures[t] = _DEGENERATE_TRIANGULATION
        n_tip = 3 * n_pins
        n_geo = n_tip + n_views - 1
        n_par = n_geo + (2 * n_views if with_runout else 0)
        prior_weight_sq = 0.0
        if prior is not None:
            mean = np.asarray(prior.mean_offset_rad, float)
            sigma = np.asarray(prior.sigma_rad, float)
            if mean.shape != (n_views,) or sigma.shape != (n_views,):
                raise ValueError(f"angle prior must have shape ({n_views},)")
            if np.any(sigma[1:] <= 0) or not prior.obs_sigma_px > 0:
                raise ValueError("angle prior widths and obs_sigma_px must be positive")
            prior_weight_sq = (prior.obs_sigma_px / sigma[1:]) ** 2
        # where the blocks of the normal matrix land: each pin's 3 x 3 and each view's runout 2 x 2
        pin_rows = (3 * np.arange(n_pins)[:, None, None] + np.arange(3)[:, None]).repeat(3, axis=2).ravel()
        pin_cols = (3 * np.arange(n_pins)[:, None, None] + np.arange(3)).repeat(3, axis=1).ravel()
        run_rows = (n_geo + 2 * np.arange(n_views)[:, None, None] + np.arange(2)[:, None]).repeat(2, axis=2).ravel()
        run_cols = (n_geo + 2 * np.arange(n_views)[:, None, None] + np.arange(2)).repeat(2, axis=1).ravel()
        view_idx = np.arange(n_tip, n_geo)
        run_idx = np.arange(n_geo, n_par)

        def evaluate(tips, angles, runout, measured, weights, target):
            mats = shaft_rotation_matrix(angles)  # (T, K, 3, 3)
            q = tips[:, None, :, :] @ mats.swapaxes(-1, -2)  # (T, K, N, 3) turned tips, runout excluded
            shifted = q + offset
            if with_runout:
                shifted[..., 0] += runout[:, :, None, 0]
                shifted[..., 2] += runout[:, :, None, 1]
            p_c = shifted @ rot.T
            inv_z = 1.0 / p_c[..., 2]
            res = np.empty(p_c.shape[:-1] + (2,))
            res[..., 0] = measured[..., 0] - (cx + fx * p_c[..., 0] * inv_z)
            res[..., 1] = measured[..., 1] - (cy - fx * p_c[..., 1] * inv_z)
            if not every:
                res *= weights[..., None]
            cost = np.einsum("tkic,tkic->t", res, res)
            if prior is not None:
                cost += np.sum(prior_weight_sq * (target - angles[:, 1:]) ** 2, axis=1)
            if with_runout:
                cost += runout_weight_sq * np.sum(runout.reshape(len(runout), -1) ** 2, axis=1)
            return cost, res, q, p_c, inv_z, mats

        def stepped(tips, angles, runout, step, scale):
            """Tips, angles and runout after the steps times their scales (T,)."""
            k = scale[:, None]
            new_tips = tips + k[..., None] * step[:, :n_tip].reshape(-1, n_pins, 3)
            new_angles = angles.copy()
            new_angles[:, 1:] += k * step[:, n_tip:n_geo]
            if with_runout:
                return new_tips, new_angles, runout + k[..., None] * step[:, n_geo:].reshape(-1, n_views, 2)
            return new_tips, new_angles, runout

        converged = np.zeros(n_trials, bool)
        iterations = np.zeros(n_trials, int)
        angles = angles.copy()
        work = np.flatnonzero(~singular)
        tips_w, angles_w = tips[work], angles[work]
        runout_w = np.zeros((len(work), n_views, 2))
        every = mask.all()
        weights = mask[work].astype(float)
        measured = obs[work] if every else np.where(mask[work, ..., None], obs[work], 0.0)
        target = angles_w[:, 1:] + mean[1:] - mean[0] if prior is not None else None
        state = evaluate(tips_w, angles_w, runout_w, measured, weights, target)
        for iteration in range(1, options.max_iterations + 1):
            if not work.size:
                break
            n_a = len(work)
            _, res, q, p_c, inv_z, mats = state
            # d(u, v)/dq: the pinhole derivative d(u, v)/dp_C times T, withheld rows zero
            a = (fx * inv_z if every else fx * inv_z * weights)[..., None]
            d_q = np.empty(p_c.shape[:-1] + (2, 3))
            d_q[..., 0, :] = a * (rot[0] - (p_c[..., 0] * inv_z)[..., None] * rot[2])
            d_q[..., 1, :] = a * ((p_c[..., 1] * inv_z)[..., None] * rot[2] - rot[1])
            d_tip = d_q @ mats[:, :, None, :, :]  # dq/dP = Ry, (T, K, N, 2, 3)
            d_angle = d_q[..., 0] * q[..., None, 2] - d_q[..., 2] * q[..., None, 0]  # dq/dtheta = (q_z, 0, -q_x)
            # J^T J and J^T r in blocks: each pin's rows over all views, each view's angle and runout
            by_pin = d_tip.transpose(0, 2, 1, 3, 4).reshape(n_a, n_pins, 2 * n_views, 3)
            res_by_pin = res.transpose(0, 2, 1, 3).reshape(n_a, n_pins, 2 * n_views, 1)
            tip_t = d_tip.swapaxes(-1, -2)  # (T, K, N, 3, 2)
            normal = np.zeros((n_a, n_par, n_par))
            normal[:, pin_rows, pin_cols] = (by_pin.swapaxes(-1, -2) @ by_pin).reshape(n_a, -1)
            cross = (tip_t[:, 1:] @ d_angle[:, 1:, ..., None])[..., 0]  # (T, K - 1, N, 3)
            cross = cross.transpose(0, 2, 3, 1).reshape(n_a, n_tip, n_views - 1)
            normal[:, :n_tip, n_tip:n_geo] = cross
            normal[:, n_tip:n_geo, :n_tip] = cross.swapaxes(1, 2)
            normal[:, view_idx, view_idx] = np.einsum("tkia,tkia->tk", d_angle[:, 1:], d_angle[:, 1:])
            grad = np.empty((n_a, n_par))
            grad[:, :n_tip] = (by_pin.swapaxes(-1, -2) @ res_by_pin).reshape(n_a, n_tip)
            grad[:, n_tip:n_geo] = np.einsum("tkia,tkia->tk", d_angle[:, 1:], res[:, 1:])
            if with_runout:
                d_run = d_q[..., [0, 2]]  # (T, K, N, 2, 2): runout moves q along x and z
                by_view = d_run.reshape(n_a, n_views, 2 * n_pins, 2)
                normal[:, run_rows, run_cols] = (by_view.swapaxes(-1, -2) @ by_view).reshape(n_a, -1)
                tip_run = (tip_t @ d_run).transpose(0, 2, 3, 1, 4).reshape(n_a, n_tip, 2 * n_views)
                normal[:, :n_tip, n_geo:] = tip_run
                normal[:, n_geo:, :n_tip] = tip_run.swapaxes(1, 2)
                angle_run = np.sum(d_angle[:, 1:, ..., None] * d_run[:, 1:], axis=(2, 3))  # view k's own runout
                normal[:, view_idx, run_idx[2::2]] = angle_run[..., 0]
                normal[:, view_idx, run_idx[3::2]] = angle_run[..., 1]
                normal[:, run_idx[2::2], view_idx] = angle_run[..., 0]
                normal[:, run_idx[3::2], view_idx] = angle_run[..., 1]
                grad[:, n_geo:] = np.sum(d_run * res[..., None], axis=(2, 3)).reshape(n_a, -1)
            if prior is not None:
                normal[:, view_idx, view_idx] += prior_weight_sq
                grad[:, n_tip:n_geo] += prior_weight_sq * (target - angles_w[:, 1:])
            if with_runout:
                normal[:, run_idx, run_idx] += runout_weight_sq
                grad[:, n_geo:] -= runout_weight_sq * runout_w.reshape(n_a, -1)
            step, sing = _solve(normal, grad)
            # a step this small is at the optimum: the cost no longer resolves it, so take it as it is
            small = np.abs(step).max(axis=1) < options.step_tol
            finished = small | sing
            any_finished = finished.any()
            scale = np.ones(n_a)
            new_tips, new_angles, new_runout = stepped(tips_w, angles_w, runout_w, step, scale)
            todo = np.flatnonzero(~finished) if any_finished else None  # None: every trial
            while todo is None or todo.size:
                sel = slice(None) if todo is None else todo
                new = evaluate(
                    new_tips[sel],
                    new_angles[sel],
                    new_runout[sel],
                    measured[sel],
                    weights[sel],
                    None if target is None else target[sel],
                )
                accept = (new[0] <= state[0][sel] * (1 + 1e-10)) | (scale[sel] < 1e-3)  # round-off margin
                if todo is None and accept.all():
                    state = new
                    break
                todo = np.arange(n_a) if todo is None else todo
                for part, value in zip(state, new):
                    part[todo[accept]] = value[accept]
                todo = todo[~accept]
                scale[todo] /= 2
                new_tips[todo], new_angles[todo], new_runout[todo] = stepped(
                    tips_w[todo], angles_w[todo], runout_w[todo], step[todo], scale[todo]
                )
            tips_w, angles_w, runout_w = new_tips, new_angles, new_runout
            if any_finished:
                done = work[finished]
                for t in work[sing]:
                    failures[t] = f"{method} fit is degenerate: the views do not constrain every unknown"
                converged[work[small]] = True
                iterations[done] = iteration
                tips[done], angles[done] = tips_w[finished], angles_w[finished]
                keep = ~finished
                work, tips_w, angles_w, runout_w = work[keep], tips_w[keep], angles_w[keep], runout_w[keep]
                weights, measured = weights[keep], measured[keep]
                target = None if target is None else target[keep]
                state = tuple(part[keep] for part in state)
        iterations[work] = options.max_iterations
        tips[work], angles[work] = tips_w, angles_w
        return tips, angles, converged, iterations, failures

    return solve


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
    return _fit_batch(
        "joint",
        calibration,
        observations_uv,
        commanded_rad,
        valid,
        (3, 2, True),
        _bundle_adjust(calibration, None, options, "joint"),
    )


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
    return _fit_batch(
        "map",
        calibration,
        observations_uv,
        commanded_rad,
        valid,
        (3, 2, False),
        _bundle_adjust(calibration, prior, options, "map"),
    )
