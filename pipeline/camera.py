"""Calibrated camera model of the rotational-vision rig, as the pipeline knows it.

Conventions (fixed here, once, and pinned by tests):

* Axis frame R: origin on the rotation axis in plane A (the plane through the optical centre
  perpendicular to the axis); +Y along the axis, up; the optical centre sits at (0, 0, -Lz);
  +X = Y x Z.  Lengths in mm, angles in radians.
* A shaft rotation by theta about +Y maps (x, z) -> (x cos t + z sin t, -x sin t + z cos t)
  (paper 000, eq. 2), so a pin at radius r and start angle theta0 (from +Z toward +X) is at
  (r sin theta0, r cos theta0) and its image x-coordinate is f r sin(theta0 + theta) /
  (r cos(theta0 + theta) + Lz) (eq. 6-7).  The map is defined here only, and every stage turns
  points with these: :func:`rotate_xz_components` (the arithmetic), :func:`rotate_xz` and
  :func:`rotate_about_axis` on it, and the matrix forms :func:`shaft_rotation_matrix` and
  :func:`shaft_rotation_matrix_xz`.
* The camera frame C is R shifted to the optical centre and turned by the calibrated axis tilt:
  p_C = T (p_R + (0, 0, Lz)) with T = Rx(alpha) Rz(beta), so the axis direction seen from the
  camera is T (0, 1, 0).  alpha tips the axis toward the camera, beta leans it in the image.
* Image: u to the right, v down, in pixels, continuous coordinates in which pixel i covers
  [i, i + 1) and its centre is i + 0.5 (Mitsuba's convention; subtract 0.5 for OpenCV's).
  u = cx + f/pitch * x_C / z_C and v = cy - f/pitch * y_C / z_C (v grows downward while +Y is up).
* Lens distortion: OpenCV's model with the five coefficients (k1, k2, p1, p2, k3) of
  :attr:`Calibration.distortion`, on OpenCV's normalised coordinates x = (u - cx) / f,
  y = (v - cy) / f (y down, as v; the same in both pixel conventions, since the principal point
  moves with the pixel origin).  The ideal point (x, y) images at
  x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2) and
  y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y, r^2 = x^2 + y^2.
  Every stage after the features works in ideal (pinhole) pixels: :func:`undistort_points` and
  :func:`undistort_line_L` take the measured points there, once, where the features are found;
  :func:`project` and :func:`ray_directions` are the pinhole's.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = [
    "Calibration",
    "tilt_rotation",
    "rotate_xz_components",
    "rotate_xz",
    "rotate_about_axis",
    "shaft_rotation_matrix",
    "shaft_rotation_matrix_xz",
    "to_camera",
    "project",
    "normalized_coordinates",
    "ray_directions",
    "distort_points",
    "undistort_points",
    "undistort_line_L",
]

# Newton's steps of undistort_points stop when the model maps the point to within this of the
# measured one, px; the inverse's Jacobian is about 1, so the ideal point is as close
_UNDISTORT_TOLERANCE_PX = 1e-9
_UNDISTORT_MAX_STEPS = 50


@dataclass(frozen=True)
class Calibration:
    """What the machine knows about its camera and axis after calibration.

    Parameters
    ----------
    focal_length_mm : float
        Pinhole focal length f.
    pixel_pitch_mm : float
        Sensor pixel pitch (square pixels).
    principal_point_px : tuple of float
        (cx, cy) in continuous pixel coordinates (pixel centres at i + 0.5).
    axis_distance_mm : float
        Lz, distance from the optical centre to the rotation axis.
    axis_tilt_rad : tuple of float, optional
        (alpha, beta), rad, the calibrated tilt of the axis from the camera's Y axis (see
        :func:`tilt_rotation`): alpha tips the axis toward the camera, beta leans it in the image.
        Default (0, 0), an axis along the camera's Y axis.
    distortion : tuple of 5 float, optional
        OpenCV's (k1, k2, p1, p2, k3), dimensionless, of the lens as calibrated (module notes);
        default all 0, a pinhole.

    Attributes
    ----------
    focal_length_px : float
        f / pitch, the focal length in pixels.
    rotation : ndarray (3, 3)
        T = Rx(alpha) Rz(beta), from axis-frame directions to camera-frame directions.
    has_distortion : bool
        Whether any distortion coefficient is non-zero.

    Raises
    ------
    ValueError
        If the focal length, the pixel pitch or the axis distance is not a positive finite number,
        or the distortion is not five finite numbers.

    Examples
    --------
    The rig of the tests: a 16 mm lens, 4.8 um pixels, a 1280 x 960 sensor and the axis 121 mm
    from the optical centre.

    >>> from pipeline.camera import Calibration
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> round(cal.focal_length_px, 3)
    3333.333
    >>> cal.rotation.tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    >>> Calibration(16.0, 0.0, (640.0, 480.0), 121.0)
    Traceback (most recent call last):
        ...
    ValueError: Calibration.pixel_pitch_mm must be a positive number, got 0.0
    """

    focal_length_mm: float
    pixel_pitch_mm: float
    principal_point_px: tuple[float, float]
    axis_distance_mm: float
    axis_tilt_rad: tuple[float, float] = (0.0, 0.0)
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("focal_length_mm", "pixel_pitch_mm", "axis_distance_mm"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"Calibration.{name} must be a positive number, got {value!r}")
        if len(self.distortion) != 5 or not np.all(np.isfinite(self.distortion)):
            raise ValueError(
                f"Calibration.distortion must be five finite numbers (k1, k2, p1, p2, k3), got {self.distortion!r}"
            )

    @property
    def has_distortion(self) -> bool:
        """Whether any of the five distortion coefficients is non-zero."""
        return any(k != 0.0 for k in self.distortion)

    @property
    def focal_length_px(self) -> float:
        """f / pitch, the focal length in pixels."""
        return self.focal_length_mm / self.pixel_pitch_mm

    @cached_property
    def rotation(self) -> np.ndarray:
        """T, the 3x3 rotation from axis-frame directions to camera-frame directions."""
        return tilt_rotation(*self.axis_tilt_rad)


def tilt_rotation(alpha_rad: float, beta_rad: float) -> np.ndarray:
    """T = Rx(alpha) Rz(beta): axis-frame directions to camera-frame directions.

    Rx turns about the camera's X axis (alpha tips the axis's top toward the camera), Rz about its
    Z axis (beta leans the axis in the image); the axis direction seen from the camera is
    T (0, 1, 0).

    Parameters
    ----------
    alpha_rad : float
        Tilt alpha about X, rad.
    beta_rad : float
        Tilt beta about Z, rad.

    Returns
    -------
    ndarray (3, 3)
        The rotation T (dimensionless), acting on column vectors: p_C = T p_R.

    Examples
    --------
    A quarter turn about Z (beta) takes the axis +Y to the camera's -X:

    >>> import numpy as np
    >>> from pipeline.camera import tilt_rotation
    >>> t = tilt_rotation(0.0, np.pi / 2)
    >>> np.round(t @ [0.0, 1.0, 0.0], 12) + 0.0
    array([-1.,  0.,  0.])
    >>> np.allclose(tilt_rotation(0.003, -0.002) @ tilt_rotation(0.003, -0.002).T, np.eye(3))
    True
    """
    ca, sa = np.cos(alpha_rad), np.sin(alpha_rad)
    cb, sb = np.cos(beta_rad), np.sin(beta_rad)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    rz = np.array([[cb, -sb, 0.0], [sb, cb, 0.0], [0.0, 0.0, 1.0]])
    return rx @ rz


def rotate_xz_components(
    x_mm: np.ndarray | float, z_mm: np.ndarray | float, angle_rad: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """The shaft rotation about +Y (paper 000, eq. 2) on separate x and z arrays.

    (x, z) -> (x cos t + z sin t, -x sin t + z cos t): the one place the map is computed;
    :func:`rotate_xz` and :func:`rotate_about_axis` stack its result.  For callers that hold x
    and z apart (or that broadcast them against many angles) it saves the stacking.

    Parameters
    ----------
    x_mm, z_mm : array_like or float
        x and z of the points, mm; broadcastable against each other.
    angle_rad : array_like or float
        Shaft angle t, rad; broadcastable against ``x_mm`` and ``z_mm``.

    Returns
    -------
    x, z : ndarray
        The turned coordinates, mm, both of the broadcast shape of the three inputs.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.camera import rotate_xz_components
    >>> x, z = rotate_xz_components(0.0, np.array([1.0, 2.0]), np.pi / 2)
    >>> np.round(x, 12) + 0.0, np.round(z, 12) + 0.0
    (array([1., 2.]), array([0., 0.]))
    """
    x, z = np.asarray(x_mm, dtype=float), np.asarray(z_mm, dtype=float)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return x * c + z * s, -x * s + z * c


def rotate_xz(xz_mm: np.ndarray, angle_rad: np.ndarray | float) -> np.ndarray:
    """Turn (x, z) pairs by the shaft rotation about +Y (paper 000, eq. 2).

    The map is (x, z) -> (x cos t + z sin t, -x sin t + z cos t): a positive angle turns +Z
    toward +X.  The y coordinate, along the axis, is unchanged by the turn and is not part of
    the input; :func:`rotate_about_axis` is the same map on 3-D points.

    Parameters
    ----------
    xz_mm : array_like (..., 2)
        Points (x, z) in the axis frame R (or any frame whose second axis is Z), mm.
    angle_rad : array_like or float
        Shaft angle t, rad; broadcastable to ``xz_mm.shape[:-1]``.

    Returns
    -------
    ndarray (..., 2)
        The turned points (x', z'), mm; the leading shape is that of ``xz_mm.shape[:-1]``
        broadcast with ``angle_rad``.

    Examples
    --------
    A quarter turn takes +Z to +X and +X to -Z:

    >>> import numpy as np
    >>> from pipeline.camera import rotate_xz
    >>> np.round(rotate_xz([[0.0, 1.0], [1.0, 0.0]], np.pi / 2), 12) + 0.0
    array([[ 1.,  0.],
           [ 0., -1.]])
    """
    xz_mm = np.asarray(xz_mm, dtype=float)
    return np.stack(rotate_xz_components(xz_mm[..., 0], xz_mm[..., 1], angle_rad), axis=-1)


def rotate_about_axis(points_mm: np.ndarray, angle_rad: np.ndarray | float) -> np.ndarray:
    """Turn 3-D points about +Y by the shaft rotation (paper 000, eq. 2).

    (x, y, z) -> (x cos t + z sin t, y, -x sin t + z cos t): :func:`rotate_xz` on (x, z), with y
    (along the axis) unchanged.

    Parameters
    ----------
    points_mm : array_like (..., 3)
        Points (x, y, z) in the axis frame R, mm.
    angle_rad : array_like or float
        Shaft angle t, rad; broadcastable to ``points_mm.shape[:-1]``.

    Returns
    -------
    ndarray (..., 3)
        The turned points, mm; the leading shape is ``points_mm.shape[:-1]`` broadcast with
        ``angle_rad``.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.camera import rotate_about_axis
    >>> np.round(rotate_about_axis([0.0, 2.0, 1.0], np.pi / 2), 12) + 0.0
    array([1., 2., 0.])
    """
    points_mm = np.asarray(points_mm, dtype=float)
    x, z = rotate_xz_components(points_mm[..., 0], points_mm[..., 2], angle_rad)
    return np.stack(np.broadcast_arrays(x, points_mm[..., 1], z), axis=-1)


def shaft_rotation_matrix(angle_rad: np.ndarray | float) -> np.ndarray:
    """The shaft rotation about +Y (paper 000, eq. 2) as 3x3 matrices on column vectors.

    R = [[cos t, 0, sin t], [0, 1, 0], [-sin t, 0, cos t]], so that ``R @ p`` is
    :func:`rotate_about_axis` of p: the same cosines and sines (bitwise), the products summed
    as the matrix product sums them (equal to rounding, not necessarily to the last bit).

    Parameters
    ----------
    angle_rad : array_like or float
        Shaft angle t, rad, of any shape (...).

    Returns
    -------
    ndarray (..., 3, 3)
        One matrix per angle (dimensionless); a scalar angle gives one (3, 3) matrix.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.camera import shaft_rotation_matrix
    >>> r = shaft_rotation_matrix(np.pi / 2)
    >>> np.round(r @ [0.0, 0.0, 1.0], 12) + 0.0
    array([1., 0., 0.])
    >>> shaft_rotation_matrix(np.zeros(4)).shape
    (4, 3, 3)
    """
    angle_rad = np.asarray(angle_rad, dtype=float)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    mats = np.zeros(angle_rad.shape + (3, 3))
    mats[..., 0, 0] = c
    mats[..., 0, 2] = s
    mats[..., 1, 1] = 1.0
    mats[..., 2, 0] = -s
    mats[..., 2, 2] = c
    return mats


def shaft_rotation_matrix_xz(angle_rad: np.ndarray | float) -> np.ndarray:
    """The shaft rotation (paper 000, eq. 2) as 2x2 matrices on (x, z) column vectors.

    M = [[cos t, sin t], [-sin t, cos t]], the (x, z) block of :func:`shaft_rotation_matrix`,
    so that ``M @ q`` is :func:`rotate_xz` of q (equal to rounding, as for the 3x3 form).

    Parameters
    ----------
    angle_rad : array_like or float
        Shaft angle t, rad, of any shape (...).

    Returns
    -------
    ndarray (..., 2, 2)
        One matrix per angle (dimensionless).

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.camera import shaft_rotation_matrix_xz
    >>> np.round(shaft_rotation_matrix_xz(np.pi / 2), 12) + 0.0
    array([[ 0.,  1.],
           [-1.,  0.]])
    """
    return np.ascontiguousarray(shaft_rotation_matrix(angle_rad)[..., ::2, ::2])


def to_camera(calibration: Calibration, points_mm: np.ndarray) -> np.ndarray:
    """Axis-frame points (..., 3) to camera-frame points (..., 3), mm.

    p_C = T (p_R + (0, 0, Lz)): shifted to the optical centre, then turned by the axis tilt.

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    points_mm : array_like (..., 3)
        Points (x, y, z) in the axis frame R, mm.

    Returns
    -------
    ndarray (..., 3)
        The points in the camera frame C, mm; z_C is the depth in front of the optical centre.

    Examples
    --------
    >>> from pipeline.camera import Calibration, to_camera
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> to_camera(cal, [[0.0, 0.0, 0.0], [1.0, -5.0, 8.0]])
    array([[  0.,   0., 121.],
           [  1.,  -5., 129.]])
    """
    shifted = np.asarray(points_mm, dtype=float) + np.array([0.0, 0.0, calibration.axis_distance_mm])
    return shifted @ calibration.rotation.T


def project(calibration: Calibration, points_mm: np.ndarray) -> np.ndarray:
    """Image coordinates (..., 2) = (u, v) in px of axis-frame points (..., 3) in mm.

    The pinhole model of the module docstring: u = cx + f/pitch * x_C / z_C and
    v = cy - f/pitch * y_C / z_C, with p_C from :func:`to_camera` (no lens distortion).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    points_mm : array_like (..., 3)
        Points (x, y, z) in the axis frame R, mm; in front of the camera (z_C > 0).

    Returns
    -------
    ndarray (..., 2)
        (u, v), px, continuous coordinates (pixel centres at integer + 0.5; u right, v down).

    Examples
    --------
    The axis point of plane A images at the principal point; a pin tip 5 mm below plane A
    images lower in the image (larger v):

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, project
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> np.round(project(cal, [[0.0, 0.0, 0.0], [1.0, -5.0, 8.0]]), 3)
    array([[640.   , 480.   ],
           [665.84 , 609.199]])
    """
    p_c = to_camera(calibration, points_mm)
    fx = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    return np.stack((cx + fx * p_c[..., 0] / p_c[..., 2], cy - fx * p_c[..., 1] / p_c[..., 2]), axis=-1)


def normalized_coordinates(calibration: Calibration, uv_px: np.ndarray) -> np.ndarray:
    """(u, v) px (..., 2) to normalised camera coordinates (x_C/z_C, y_C/z_C) (..., 2).

    The inverse of the pinhole projection up to depth: a = (u - cx) / f, b = -(v - cy) / f with f
    in px (b is positive above the principal point, where +Y points).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera.
    uv_px : array_like (..., 2)
        Image points (u, v), px, continuous coordinates.

    Returns
    -------
    ndarray (..., 2)
        (x_C / z_C, y_C / z_C), dimensionless.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.camera import Calibration, normalized_coordinates
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> np.round(normalized_coordinates(cal, [[640.0, 480.0], [1640.0, 180.0]]), 12) + 0.0
    array([[0.  , 0.  ],
           [0.3 , 0.09]])
    """
    uv_px = np.asarray(uv_px, dtype=float)
    fx = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    return np.stack(((uv_px[..., 0] - cx) / fx, -(uv_px[..., 1] - cy) / fx), axis=-1)


def ray_directions(calibration: Calibration, uv_px: np.ndarray) -> np.ndarray:
    """Unit back-projection directions (..., 3) in the axis frame; every ray starts at (0, 0, -Lz).

    The direction (a, b, 1) of :func:`normalized_coordinates` in the camera frame, turned back to
    frame R by T^T and normalised: the points (0, 0, -Lz) + s d, s > 0, all image at (u, v).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    uv_px : array_like (..., 2)
        Image points (u, v), px, continuous coordinates.

    Returns
    -------
    ndarray (..., 3)
        Unit directions (x, y, z) in the axis frame R (dimensionless).

    Examples
    --------
    A point along the ray projects back onto the pixel it came from:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, project, ray_directions
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (0.003, -0.002))
    >>> d = ray_directions(cal, [[1000.0, 300.0]])
    >>> np.allclose(np.linalg.norm(d, axis=-1), 1.0)
    True
    >>> np.round(project(cal, [0.0, 0.0, -121.0] + 50.0 * d), 9)
    array([[1000.,  300.]])
    """
    ab = normalized_coordinates(calibration, uv_px)
    d_c = np.concatenate((ab, np.ones(ab.shape[:-1] + (1,))), axis=-1)
    d_r = d_c @ calibration.rotation  # T^T d for each row
    return d_r / np.linalg.norm(d_r, axis=-1, keepdims=True)


def _opencv_coordinates(calibration: Calibration, uv_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's normalised (x, y) = ((u - cx) / f, (v - cy) / f) of image points (..., 2)."""
    uv_px = np.asarray(uv_px, dtype=float)
    f = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    return (uv_px[..., 0] - cx) / f, (uv_px[..., 1] - cy) / f


def _distort_normalised(distortion, x: np.ndarray, y: np.ndarray, jacobian: bool = False):
    """OpenCV's model on normalised coordinates: (x_d, y_d), and with ``jacobian`` also the four
    partial derivatives d(x_d, y_d) / d(x, y)."""
    k1, k2, p1, p2, k3 = distortion
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    if not jacobian:
        return xd, yd
    g = 2.0 * (k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3))  # d radial / d r^2, doubled: d radial / dx = g x
    dxd_dx = radial + g * x * x + 2.0 * p1 * y + 6.0 * p2 * x
    dxd_dy = g * x * y + 2.0 * p1 * x + 2.0 * p2 * y
    dyd_dx = g * x * y + 2.0 * p1 * x + 2.0 * p2 * y
    dyd_dy = radial + g * y * y + 6.0 * p1 * y + 2.0 * p2 * x
    return xd, yd, dxd_dx, dxd_dy, dyd_dx, dyd_dy


def distort_points(calibration: Calibration, uv_px: np.ndarray) -> np.ndarray:
    """Where the calibrated lens images ideal (pinhole) image points: OpenCV's model (module notes).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera: f in px, the principal point and ``distortion``.
    uv_px : array_like (..., 2)
        Ideal image points (u, v), px, continuous coordinates.

    Returns
    -------
    ndarray (..., 2)
        The distorted image points, px; ``uv_px`` itself (as floats) without distortion.

    Examples
    --------
    Barrel distortion (k1 < 0) pulls a point 100 px right of the principal point inward by
    f k1 x^3 = 3333.3 x 0.1 x 0.03^3 = 0.009 px:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, distort_points
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, distortion=(-0.1, 0.0, 0.0, 0.0, 0.0))
    >>> np.round(distort_points(cal, [[640.0, 480.0], [740.0, 480.0]]), 4)
    array([[640.   , 480.   ],
           [739.991, 480.   ]])
    """
    if not calibration.has_distortion:
        return np.asarray(uv_px, dtype=float)
    x, y = _opencv_coordinates(calibration, uv_px)
    xd, yd = _distort_normalised(calibration.distortion, x, y)
    f = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    return np.stack((cx + f * xd, cy + f * yd), axis=-1)


def undistort_points(calibration: Calibration, uv_px: np.ndarray) -> np.ndarray:
    """Ideal (pinhole) image points of measured ones: the inverse of :func:`distort_points`.

    Newton's method on OpenCV's model, from the measured point, with the model's exact 2 x 2
    Jacobian, until every point's model image is within 1e-9 px of the measured point (the ideal
    point is then as close, the Jacobian being about the identity); a few steps for a
    machine-vision lens.  NaN points (features not measured) stay NaN.

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera: f in px, the principal point and ``distortion``.
    uv_px : array_like (..., 2)
        Measured (distorted) image points (u, v), px, continuous coordinates.

    Returns
    -------
    ndarray (..., 2)
        The ideal image points, px; ``uv_px`` itself (as floats) without distortion.

    Raises
    ------
    ValueError
        If the iteration does not converge at some point (one outside the region where the
        model is one-to-one, such as far beyond the image of a strongly distorting lens).

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.camera import Calibration, distort_points, undistort_points
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, distortion=(-0.1, 0.05, 1e-3, -5e-4, 0.0))
    >>> ideal = np.array([[10.0, 20.0], [1000.0, 700.0], [np.nan, np.nan]])
    >>> back = undistort_points(cal, distort_points(cal, ideal))
    >>> bool(np.abs(back[:2] - ideal[:2]).max() < 1e-6), bool(np.isnan(back[2]).all())
    (True, True)
    """
    if not calibration.has_distortion:
        return np.asarray(uv_px, dtype=float)
    xd, yd = _opencv_coordinates(calibration, uv_px)
    x, y = xd.copy(), yd.copy()
    f = calibration.focal_length_px
    for _ in range(_UNDISTORT_MAX_STEPS):
        fx, fy, a, b, c, d = _distort_normalised(calibration.distortion, x, y, jacobian=True)
        rx, ry = xd - fx, yd - fy
        if not np.nanmax(np.abs(np.stack((rx, ry))), initial=0.0) * f > _UNDISTORT_TOLERANCE_PX:
            break
        det = a * d - b * c
        x = x + (d * rx - b * ry) / det
        y = y + (a * ry - c * rx) / det
    else:
        raise ValueError(
            "undistort_points: the lens model does not invert at some image points "
            f"(residual {np.nanmax(np.abs(np.stack((rx, ry)))) * f:.3g} px after {_UNDISTORT_MAX_STEPS} steps)"
        )
    cx, cy = calibration.principal_point_px
    return np.stack((cx + f * x, cy + f * y), axis=-1)


def undistort_line_L(calibration: Calibration, uv_px: np.ndarray) -> np.ndarray:
    """Silhouette edges measured on line L of a distorted image, as the ideal image's points on L.

    Line L is the image of plane A (through the optical centre, normal to the calibrated axis
    n = T (0, 1, 0)); in a distorted image it is curved, so edges found on the straight pinhole
    line lie off it once undistorted.  Each point is undistorted (:func:`undistort_points`),
    then carried along the image of the pin's side to L: the side is parallel to the axis, so its
    image is that of the plane through the optical centre spanned by the point's ray d and n,
    which meets plane A along the ray d - (d . n) n.  Without distortion the points are returned
    as they are (they are on L already).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis, with its ``distortion``.
    uv_px : array_like (..., 2)
        Edge points (u, v) measured on line L of the distorted image, px.

    Returns
    -------
    ndarray (..., 2)
        The ideal image points of the same edges on line L, px: their rays lie in plane A.

    Examples
    --------
    An edge point on a vertical side 300 px right of the principal point, 2 px below the
    straight L of an untilted axis (v = 480) in the distorted image, comes back to L:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, distort_points, undistort_line_L
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, distortion=(-0.1, 0.0, 0.0, 0.0, 0.0))
    >>> measured = distort_points(cal, [[940.0, 482.0]])
    >>> np.round(undistort_line_L(cal, measured), 6)
    array([[940., 480.]])
    """
    if not calibration.has_distortion:
        return np.asarray(uv_px, dtype=float)
    ab = normalized_coordinates(calibration, undistort_points(calibration, uv_px))
    d = np.concatenate((ab, np.ones(ab.shape[:-1] + (1,))), axis=-1)  # camera frame
    n = calibration.rotation[:, 1]
    in_plane = d - (d @ n)[..., None] * n
    f = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    return np.stack(
        (cx + f * in_plane[..., 0] / in_plane[..., 2], cy - f * in_plane[..., 1] / in_plane[..., 2]), axis=-1
    )
