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

    The optical centre is at (0, 0, -Lz) in frame R, looking along +Z (camera frame: x right, y up,
    z forward); u = cx + f/pitch x_C / z_C, v = cy - f/pitch y_C / z_C.

    Attributes
    ----------
    focal_length_mm, pixel_pitch_mm : float
        Lens and sensor, mm.
    resolution_px : (2,) tuple of int
        (width, height), px.
    principal_point_px : (2,) tuple of float
        (cx, cy), continuous pixel coordinates (pixel centres at i + 0.5).
    distance_to_axis_mm : float
        Lz, mm.
    tilt_rad : (2,) tuple of float
        True (alpha, beta) of the axis, rad: its direction seen from the camera is
        Rx(alpha) Rz(beta) (0, 1, 0).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_rig
    >>> from rig.sim import Camera
    >>> cam = Camera.from_spec(load_rig("default"))
    >>> cam.pixel_pitch_mm, cam.distance_to_axis_mm, cam.resolution_px
    (0.0048, 121.0, (1280, 960))
    >>> cam.project([0.0, 0.0, 0.0])  # the axis in plane A images at the principal point
    array([640., 480.])
    """

    focal_length_mm: float
    pixel_pitch_mm: float
    resolution_px: tuple[int, int]
    principal_point_px: tuple[float, float]
    distance_to_axis_mm: float
    tilt_rad: tuple[float, float]

    @classmethod
    def from_spec(cls, rig: RigSpec) -> Camera:
        """The rig's true camera: its ``[camera]`` (pitch µm -> mm) and its axis's true tilt (deg -> rad).

        Parameters
        ----------
        rig : RigSpec

        Returns
        -------
        Camera

        Examples
        --------
        >>> from rig.core import AxisSpec, load_rig
        >>> from rig.sim import Camera
        >>> rig = load_rig("default").model_copy(update={"axis": AxisSpec(tilt_deg=(0.3, -0.2))})
        >>> cam = Camera.from_spec(rig)
        >>> cam.principal_point_px, [round(float(t), 6) for t in cam.tilt_rad]
        ((640.0, 480.0), [0.005236, -0.003491])
        """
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
        """4x4 homogeneous transform taking camera-frame points to frame R.

        Its translation is the optical centre (0, 0, -Lz); its rotation the inverse of the tilt
        T = Rx(alpha) Rz(beta).
        """
        tilt = _axis_rotation(0, self.tilt_rad[0]) @ _axis_rotation(2, self.tilt_rad[1])
        m = np.eye(4)
        m[:3, :3] = tilt.T
        m[:3, 3] = (0.0, 0.0, -self.distance_to_axis_mm)
        return m

    def project(self, points_mm: np.ndarray) -> np.ndarray:
        """(u, v) px (..., 2) of frame-R points (..., 3).

        Parameters
        ----------
        points_mm : (..., 3) array_like
            Points in frame R, mm (in front of the camera).

        Returns
        -------
        (..., 2) ndarray
            Continuous pixel coordinates, u right and v down.

        Examples
        --------
        >>> import numpy as np
        >>> from rig.core import load_rig
        >>> from rig.sim import Camera
        >>> cam = Camera.from_spec(load_rig("default"))
        >>> np.round(cam.project([[1.0, -5.0, 0.0], [0.0, 0.0, 0.0]]), 3)  # +X right, -Y down
        array([[667.548, 617.741],
               [640.   , 480.   ]])
        """
        pts = np.asarray(points_mm, float)
        homo = np.concatenate((pts, np.ones(pts.shape[:-1] + (1,))), axis=-1)
        p_c = homo @ np.linalg.inv(self.camera_to_axis).T
        scale = self.focal_length_mm / self.pixel_pitch_mm / p_c[..., 2]
        return np.stack(
            (self.principal_point_px[0] + scale * p_c[..., 0], self.principal_point_px[1] - scale * p_c[..., 1]),
            axis=-1,
        )

    def calibration(self, tilt_error_rad: tuple[float, float] = (0.0, 0.0)) -> Calibration:
        """The calibration the pipeline is given: this camera with the calibrated tilt.

        Parameters
        ----------
        tilt_error_rad : (2,) tuple of float, optional
            Calibrated minus true (alpha, beta), rad (default none).

        Returns
        -------
        pipeline.camera.Calibration
        """
        return Calibration(
            self.focal_length_mm,
            self.pixel_pitch_mm,
            self.principal_point_px,
            self.distance_to_axis_mm,
            (self.tilt_rad[0] + tilt_error_rad[0], self.tilt_rad[1] + tilt_error_rad[1]),
        )


def rig_calibration(rig: RigSpec) -> Calibration:
    """Calibration of a rig as the machine knows it (true tilt plus the spec's calibration error).

    Parameters
    ----------
    rig : RigSpec
        Its camera, ``axis.tilt_deg`` and ``axis.calibration_error_deg``.

    Returns
    -------
    pipeline.camera.Calibration
        Focal length and pixel pitch (mm), principal point (px), Lz (mm) and the calibrated tilt
        (rad): what the pipeline is told.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import AxisSpec, load_rig
    >>> from rig.sim import rig_calibration
    >>> axis = AxisSpec(tilt_deg=(0.3, 0.0), calibration_error_deg=(0.01, 0.0))
    >>> rig = load_rig("default").model_copy(update={"axis": axis})
    >>> cal = rig_calibration(rig)
    >>> cal.axis_distance_mm, round(float(np.rad2deg(cal.axis_tilt_rad[0])), 6)
    (121.0, 0.31)
    """
    return Camera.from_spec(rig).calibration(tuple(np.deg2rad(rig.axis.calibration_error_deg)))
