"""Cramer-Rao lower bound on the pin-tip positions of a rotational-vision measurement.

Measurement model (the conventions of :mod:`pipeline.camera`): in view k the image of tip i is

    (u, v)_ki = project(Ry(theta_k) P_i + (r_x,k, 0, r_z,k)) + e_ki,

with P_i the tip in frame R at the first view's pose, theta_k the shaft angle of view k from the
first (theta_0 = 0 fixes the gauge), r_k the radial runout of the rotation centre in view k, and
e_ki independent Gaussian image errors of standard deviation ``obs_sigma_px`` per coordinate.

Unknowns and what is known of them:

* the 3N tip coordinates -- deterministic, no prior;
* the view angles theta_k, k >= 1 -- free (no prior: the bound of the joint fit), with a Gaussian
  prior (the Bayesian bound of the MAP fit), or known exactly (sigma 0: triangulation);
* the runout -- a nuisance with a zero-mean Gaussian prior of ``runout_sigma_mm`` per coordinate.
  Runout moves every pin of a view together, so it is not independent image noise; as a nuisance
  with a Gaussian prior it is exactly equivalent to a correlated noise covariance
  sigma^2 I + J_r S_r J_r^T within each view.

The bound is the tip block of the inverse (Bayesian) Fisher information
F = J^T J / sigma^2 + diag(prior precisions), J the Jacobian of the predicted (u, v) with respect
to all unknowns at the nominal geometry.  With a prior it bounds the mean squared error averaged
over the prior (Van Trees); without one it bounds the covariance of any unbiased estimator.
"""

from __future__ import annotations

import numpy as np

from .camera import Calibration, rotate_about_axis, shaft_rotation_matrix

__all__ = [
    "measurement_jacobian",
    "tip_crb",
]


def measurement_jacobian(
    calibration: Calibration, tips_mm: np.ndarray, view_angles_rad: np.ndarray, valid: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Jacobian of the predicted tip images with respect to tips, view angles and runout.

    The derivatives of (u, v)_ki of the module's measurement model at the nominal geometry (zero
    runout), analytic: the pinhole derivative d(u, v)/dp_C, times T, times Ry(theta_k) (tips),
    dRy/dtheta P_i (angles) or the x and z columns (runout).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    tips_mm : array_like (N, 3)
        Tips in frame R at the first view's pose, mm.
    view_angles_rad : array_like (K,)
        Shaft angle of each view from the first, rad.
    valid : array_like (K, N) of bool, optional
        Observations to keep; the rows of withheld ones are left out.  Default: all.

    Returns
    -------
    d_tips : ndarray (M, 3N)
        px/mm, columns (x, y, z) of pin 0, then pin 1, ...
    d_angles : ndarray (M, K)
        px/rad, one column per view (column 0 belongs to the gauge view).
    d_runout : ndarray (M, 2K)
        px/mm, columns (r_x, r_z) of view 0, then view 1, ...

    where M = 2 x (number of valid observations), rows (u, v) per observation in (k, i) order.

    Raises
    ------
    ValueError
        If the shapes of ``tips_mm``, ``view_angles_rad`` and ``valid`` do not agree.

    Examples
    --------
    Two pins in four views, one observation withheld:

    >>> import numpy as np
    >>> from pipeline.bounds import measurement_jacobian
    >>> from pipeline.camera import Calibration
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> tips = np.array([[6.0, -5.0, 8.0], [-4.5, -5.2, 8.0]])
    >>> angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    >>> valid = np.ones((4, 2), bool)
    >>> valid[1, 0] = False
    >>> [d.shape for d in measurement_jacobian(cal, tips, angles, valid)]
    [(14, 6), (14, 4), (14, 8)]
    >>> d_tips, _, _ = measurement_jacobian(cal, tips, angles)
    >>> np.round(d_tips[:2, :3], 3)  # (u, v) of pin 0 in view 0 by its (x, y, z), px/mm
    array([[ 25.84 ,   0.   ,  -1.202],
           [  0.   , -25.84 ,  -1.002]])
    """
    tips = np.asarray(tips_mm, float)
    angles = np.asarray(view_angles_rad, float)
    n_pins, n_views = len(tips), len(angles)
    mask = np.ones((n_views, n_pins), bool) if valid is None else np.asarray(valid, bool)
    if tips.shape != (n_pins, 3) or angles.ndim != 1 or mask.shape != (n_views, n_pins):
        raise ValueError(
            f"need tips (N, 3), angles (K,) and valid (K, N); got {tips.shape}, {angles.shape}, {mask.shape}"
        )
    rot = calibration.rotation
    fx = calibration.focal_length_px
    q = rotate_about_axis(tips[None, :, :], angles[:, None])  # (K, N, 3) turned tips
    p_c = (q + np.array([0.0, 0.0, calibration.axis_distance_mm])) @ rot.T
    inv_z = 1.0 / p_c[..., 2]
    d_proj = np.zeros((n_views, n_pins, 2, 3))  # d(u, v) / d p_C
    d_proj[..., 0, 0] = fx * inv_z
    d_proj[..., 0, 2] = -fx * p_c[..., 0] * inv_z**2
    d_proj[..., 1, 1] = -fx * inv_z
    d_proj[..., 1, 2] = fx * p_c[..., 1] * inv_z**2
    d_q = d_proj @ rot  # d(u, v) / dq, q in frame R
    shaft = shaft_rotation_matrix(angles)  # (K, 3, 3) Ry(theta_k) on column vectors (eq. 2)
    d_tip = d_q @ shaft[:, None, :, :]  # (K, N, 2, 3)
    dq_dtheta = np.stack((q[..., 2], np.zeros_like(inv_z), -q[..., 0]), axis=-1)
    d_angle = np.einsum("kiam,kim->kia", d_q, dq_dtheta)  # (K, N, 2)

    d_tips = np.zeros((n_views, n_pins, 2, n_pins, 3))
    d_angles = np.zeros((n_views, n_pins, 2, n_views))
    d_runout = np.zeros((n_views, n_pins, 2, n_views, 2))
    views, pins = np.meshgrid(np.arange(n_views), np.arange(n_pins), indexing="ij")
    d_tips[views, pins, :, pins, :] = d_tip
    d_angles[views, pins, :, views] = d_angle
    d_runout[views, pins, :, views, :] = d_q[..., [0, 2]]  # runout moves q along x and z
    rows = mask.reshape(-1)
    return (
        d_tips.reshape(n_views * n_pins, 2, 3 * n_pins)[rows].reshape(-1, 3 * n_pins),
        d_angles.reshape(n_views * n_pins, 2, n_views)[rows].reshape(-1, n_views),
        d_runout.reshape(n_views * n_pins, 2, 2 * n_views)[rows].reshape(-1, 2 * n_views),
    )


def tip_crb(
    calibration: Calibration,
    tips_mm: np.ndarray,
    view_angles_rad: np.ndarray,
    obs_sigma_px: float,
    angle_prior_sigma_rad: float | np.ndarray | None = None,
    runout_sigma_mm: float | None = None,
    valid: np.ndarray | None = None,
) -> np.ndarray:
    """Lower bound on the covariance of each pin tip's estimate.

    The tip block of the inverse (Bayesian) Fisher information of the module docstring, from
    the Jacobian of :func:`measurement_jacobian`; the Fisher matrix is equilibrated before it is
    inverted, since tips, angles and runout carry different units.

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    tips_mm : array_like (N, 3)
        Nominal tips in frame R at the first view's pose, mm.
    view_angles_rad : array_like (K,)
        Nominal shaft angle of each view from the first, rad.
    obs_sigma_px : float
        Standard deviation of one image coordinate (u or v) from image noise and edge
        quantisation, px -- runout excluded, it is modelled by ``runout_sigma_mm``.
    angle_prior_sigma_rad : float or array_like (K,), optional
        None (default): the view angles k >= 1 are free unknowns (the joint fit's bound);
        a scalar or (K,) array (entry 0 unused): the standard deviation of each view angle's
        Gaussian prior, rad (the MAP fit's Bayesian bound), 0 marking an angle known exactly.
    runout_sigma_mm : float, optional
        Standard deviation of each runout coordinate (x, z) of each view, mm;
        None (default) or 0 for no runout.
    valid : array_like (K, N) of bool, optional
        Observations to use; those left out (occluded pins) are False.  Default: all.

    Returns
    -------
    ndarray (N, 3, 3)
        Covariance bound of each tip (x, y, z), mm^2.

    Raises
    ------
    ValueError
        If ``obs_sigma_px`` is not positive, an angle prior width is negative, the shapes do not
        agree (see :func:`measurement_jacobian`), or the views do not determine every tip (the
        Fisher information is singular).

    Examples
    --------
    Two pins seen in four views a quarter turn apart, 0.1 px image noise; the bound's standard
    deviations in um, with the view angles free and with them known exactly:

    >>> import numpy as np
    >>> from pipeline.bounds import tip_crb
    >>> from pipeline.camera import Calibration
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> tips = np.array([[6.0, -5.0, 8.0], [-4.5, -5.2, 8.0]])
    >>> angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    >>> cov = tip_crb(cal, tips, angles, obs_sigma_px=0.1)
    >>> cov.shape
    (2, 3, 3)
    >>> np.round(1e3 * np.sqrt(np.diagonal(cov, axis1=1, axis2=2)), 2)
    array([[ 3.26,  1.81, 16.02],
           [ 3.28,  1.81, 12.15]])
    >>> known = tip_crb(cal, tips, angles, obs_sigma_px=0.1, angle_prior_sigma_rad=0.0)
    >>> np.round(1e3 * np.sqrt(np.diagonal(known, axis1=1, axis2=2)), 2)
    array([[2.54, 1.81, 2.55],
           [2.54, 1.81, 2.56]])

    One view cannot place a tip in depth:

    >>> tip_crb(cal, tips, angles[:1], obs_sigma_px=0.1)
    Traceback (most recent call last):
        ...
    ValueError: the views do not determine every tip: the Fisher information is singular
    """
    if not obs_sigma_px > 0:
        raise ValueError(f"obs_sigma_px must be positive, got {obs_sigma_px!r}")
    d_tips, d_angles, d_runout = measurement_jacobian(calibration, tips_mm, view_angles_rad, valid)
    n_views = d_angles.shape[1]
    n_tip = d_tips.shape[1]
    if angle_prior_sigma_rad is None:
        angle_sigma = np.full(n_views - 1, np.inf)
    else:
        angle_sigma = np.broadcast_to(np.asarray(angle_prior_sigma_rad, float), (n_views,))[1:]
        if np.any(angle_sigma < 0):
            raise ValueError("angle prior widths must be >= 0")
    free = angle_sigma > 0
    columns = [d_tips, d_angles[:, 1:][:, free]]
    precision = [np.zeros(n_tip), 1.0 / angle_sigma[free] ** 2]
    if runout_sigma_mm:
        columns.append(d_runout)
        precision.append(np.full(d_runout.shape[1], 1.0 / runout_sigma_mm**2))
    jac = np.concatenate(columns, axis=1)
    fisher = jac.T @ jac / obs_sigma_px**2 + np.diag(np.concatenate(precision))
    # equilibrate first: tips, angles and runout carry different units and scales
    scale = 1.0 / np.sqrt(np.maximum(np.diag(fisher), np.finfo(float).tiny))
    scaled = fisher * scale[:, None] * scale[None, :]
    if np.linalg.eigvalsh(scaled)[0] < 1e-10:
        raise ValueError("the views do not determine every tip: the Fisher information is singular")
    cov = (np.linalg.inv(scaled) * scale[:, None] * scale[None, :])[:n_tip, :n_tip]
    n_pins = n_tip // 3
    return cov.reshape(n_pins, 3, n_pins, 3)[np.arange(n_pins), :, np.arange(n_pins), :]
