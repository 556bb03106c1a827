"""Calibrated camera model of the rotational-vision rig, as the pipeline knows it.

Conventions (fixed here, once, and pinned by tests):

* Axis frame R: origin on the rotation axis in plane A (the plane through the optical centre
  perpendicular to the axis); +Y along the axis, up; the optical centre sits at (0, 0, -Lz);
  +X = Y x Z.  Lengths in mm, angles in radians.
* A shaft rotation by theta about +Y maps (x, z) -> (x cos t + z sin t, -x sin t + z cos t)
  (paper 000, eq. 2), so a pin at radius r and start angle theta0 (from +Z toward +X) is at
  (r sin theta0, r cos theta0) and its image x-coordinate is f r sin(theta0 + theta) /
  (r cos(theta0 + theta) + Lz) (eq. 6-7).
* The camera frame C is R shifted to the optical centre and turned by the calibrated axis tilt:
  p_C = T (p_R + (0, 0, Lz)) with T = Rx(alpha) Rz(beta), so the axis direction seen from the
  camera is T (0, 1, 0).  alpha tips the axis toward the camera, beta leans it in the image.
* Image: u to the right, v down, in pixels, continuous coordinates in which pixel i covers
  [i, i + 1) and its centre is i + 0.5 (Mitsuba's convention; subtract 0.5 for OpenCV's).
  u = cx + f/pitch * x_C / z_C and v = cy - f/pitch * y_C / z_C (v grows downward while +Y is up).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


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
    axis_tilt_rad : tuple of float
        (alpha, beta), the calibrated tilt of the axis from the camera's Y axis.
    """

    focal_length_mm: float
    pixel_pitch_mm: float
    principal_point_px: tuple[float, float]
    axis_distance_mm: float
    axis_tilt_rad: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("focal_length_mm", "pixel_pitch_mm", "axis_distance_mm"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"Calibration.{name} must be a positive number, got {value!r}")

    @property
    def focal_length_px(self) -> float:
        return self.focal_length_mm / self.pixel_pitch_mm

    @cached_property
    def rotation(self) -> np.ndarray:
        """T, the 3x3 rotation from axis-frame directions to camera-frame directions."""
        return tilt_rotation(*self.axis_tilt_rad)


def tilt_rotation(alpha_rad: float, beta_rad: float) -> np.ndarray:
    """T = Rx(alpha) Rz(beta): axis-frame directions to camera-frame directions."""
    ca, sa = np.cos(alpha_rad), np.sin(alpha_rad)
    cb, sb = np.cos(beta_rad), np.sin(beta_rad)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    rz = np.array([[cb, -sb, 0.0], [sb, cb, 0.0], [0.0, 0.0, 1.0]])
    return rx @ rz


def rotate_about_axis(points_mm: np.ndarray, angle_rad: np.ndarray | float) -> np.ndarray:
    """Turn points about +Y by angle (paper 000, eq. 2).

    Parameters
    ----------
    points_mm : array (..., 3)
    angle_rad : array broadcastable to points_mm.shape[:-1]

    Returns
    -------
    array (..., 3)
    """
    points_mm = np.asarray(points_mm, dtype=float)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    x, y, z = points_mm[..., 0], points_mm[..., 1], points_mm[..., 2]
    return np.stack(np.broadcast_arrays(x * c + z * s, y, -x * s + z * c), axis=-1)


def to_camera(calibration: Calibration, points_mm: np.ndarray) -> np.ndarray:
    """Axis-frame points (..., 3) to camera-frame points (..., 3), mm."""
    shifted = np.asarray(points_mm, dtype=float) + np.array([0.0, 0.0, calibration.axis_distance_mm])
    return shifted @ calibration.rotation.T


def project(calibration: Calibration, points_mm: np.ndarray) -> np.ndarray:
    """Image coordinates (..., 2) = (u, v) in px of axis-frame points (..., 3) in mm."""
    p_c = to_camera(calibration, points_mm)
    fx = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    return np.stack((cx + fx * p_c[..., 0] / p_c[..., 2], cy - fx * p_c[..., 1] / p_c[..., 2]), axis=-1)


def normalized_coordinates(calibration: Calibration, uv_px: np.ndarray) -> np.ndarray:
    """(u, v) px (..., 2) to normalised camera coordinates (x_C/z_C, y_C/z_C) (..., 2)."""
    uv_px = np.asarray(uv_px, dtype=float)
    fx = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    return np.stack(((uv_px[..., 0] - cx) / fx, -(uv_px[..., 1] - cy) / fx), axis=-1)


def ray_directions(calibration: Calibration, uv_px: np.ndarray) -> np.ndarray:
    """Unit back-projection directions (..., 3) in the axis frame; every ray starts at (0, 0, -Lz)."""
    ab = normalized_coordinates(calibration, uv_px)
    d_c = np.concatenate((ab, np.ones(ab.shape[:-1] + (1,))), axis=-1)
    d_r = d_c @ calibration.rotation  # T^T d for each row
    return d_r / np.linalg.norm(d_r, axis=-1, keepdims=True)
