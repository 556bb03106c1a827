"""The rig's true camera: where it is in the axis frame R and how it images points.

This is the simulator's own model of the hardware, written independently of the pipeline's
calibrated model (:mod:`pipeline.camera`) so that a convention slip in either shows up as a test
failure rather than cancelling out.  The camera frame has x right, y up, z along the optical axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.camera import Calibration
from rig.core import RigSpec

__all__ = ["Camera", "rig_calibration"]


def _axis_rotation(axis: int, angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


@dataclass(frozen=True)
class Camera:
    """Pinhole camera of a rig, with the axis's true tilt.

    Attributes
    ----------
    focal_length_mm, pixel_pitch_mm : lens and sensor
    resolution_px : (width, height)
    principal_point_px : (cx, cy), continuous pixel coordinates (pixel centres at i + 0.5)
    distance_to_axis_mm : Lz
    tilt_rad : true (alpha, beta) of the axis: its direction seen from the camera is
        Rx(alpha) Rz(beta) (0, 1, 0)
    """

    focal_length_mm: float
    pixel_pitch_mm: float
    resolution_px: tuple[int, int]
    principal_point_px: tuple[float, float]
    distance_to_axis_mm: float
    tilt_rad: tuple[float, float]

    @classmethod
    def from_spec(cls, rig: RigSpec) -> Camera:
        cam = rig.camera
        return cls(
            cam.focal_length_mm,
            cam.pixel_pitch_um * 1e-3,
            tuple(cam.resolution_px),
            tuple(cam.principal_point),
            cam.distance_to_axis_mm,
            tuple(np.deg2rad(rig.axis.tilt_deg)),
        )

    @property
    def camera_to_axis(self) -> np.ndarray:
        """4x4 homogeneous transform taking camera-frame points to frame R."""
        tilt = _axis_rotation(0, self.tilt_rad[0]) @ _axis_rotation(2, self.tilt_rad[1])
        m = np.eye(4)
        m[:3, :3] = tilt.T
        m[:3, 3] = (0.0, 0.0, -self.distance_to_axis_mm)
        return m

    def project(self, points_mm: np.ndarray) -> np.ndarray:
        """(u, v) px (..., 2) of frame-R points (..., 3)."""
        pts = np.asarray(points_mm, float)
        homo = np.concatenate((pts, np.ones(pts.shape[:-1] + (1,))), axis=-1)
        p_c = homo @ np.linalg.inv(self.camera_to_axis).T
        scale = self.focal_length_mm / self.pixel_pitch_mm / p_c[..., 2]
        return np.stack(
            (self.principal_point_px[0] + scale * p_c[..., 0], self.principal_point_px[1] - scale * p_c[..., 1]),
            axis=-1,
        )

    def calibration(self, tilt_error_rad: tuple[float, float] = (0.0, 0.0)) -> Calibration:
        """The calibration the pipeline is given: this camera with the calibrated tilt."""
        return Calibration(
            self.focal_length_mm,
            self.pixel_pitch_mm,
            self.principal_point_px,
            self.distance_to_axis_mm,
            (self.tilt_rad[0] + tilt_error_rad[0], self.tilt_rad[1] + tilt_error_rad[1]),
        )


def rig_calibration(rig: RigSpec) -> Calibration:
    """Calibration of a rig as the machine knows it (true tilt plus the spec's calibration error)."""
    return Camera.from_spec(rig).calibration(tuple(np.deg2rad(rig.axis.calibration_error_deg)))
