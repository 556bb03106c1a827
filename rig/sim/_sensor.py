"""Sensor effects after rendering: lens distortion, exposure and gain, shot and read noise, quantisation.

The rendered linear image has background 1 (the backlight) and pin 0.  :func:`to_digital` turns it
into the digital numbers a camera of :class:`rig.core.SensorSpec` delivers; :func:`distort_image`
applies an OpenCV lens model (k1, k2, p1, p2, k3) by remapping the ideal pinhole render.
Pixel coordinates are continuous with pixel centres at i + 0.5 (:mod:`pipeline.camera`); the
normalised coordinates of OpenCV's model are ((u - cx) / f, (v - cy) / f), the same in both
conventions because the principal point shifts with the pixel origin.
"""

from __future__ import annotations

import cv2
import numpy as np

from rig.core import SensorSpec

from ._camera import Camera

__all__ = ["background_dn", "to_digital", "has_distortion", "distort_points", "undistort_points", "distort_image"]


def background_dn(sensor: SensorSpec) -> float:
    """Mean digital number of a pixel that sees only the backlight (before clipping)."""
    return sensor.exposure * sensor.full_well_e * sensor.gain_dn_per_e + sensor.black_level_dn


def to_digital(linear: np.ndarray, sensor: SensorSpec, rng: np.random.Generator) -> np.ndarray:
    """Digital numbers (uint16, 0 .. 2**bit_depth - 1) of a linear image.

    Parameters
    ----------
    linear : (h, w) float array, radiance relative to the backlight (background 1)
    sensor : SensorSpec
    rng : numpy Generator for the shot and read noise

    Returns
    -------
    (h, w) uint16: round(gain * (Poisson(exposure * full_well * linear) + N(0, read_noise)) + black),
    clipped to the bit depth's range.
    """
    electrons = np.clip(np.asarray(linear, np.float64), 0.0, None) * sensor.exposure * sensor.full_well_e
    if sensor.shot_noise:
        electrons = rng.poisson(electrons).astype(np.float64)
    if sensor.read_noise_e > 0:
        electrons = electrons + rng.normal(0.0, sensor.read_noise_e, electrons.shape)
    dn = np.rint(electrons * sensor.gain_dn_per_e + sensor.black_level_dn)
    return np.clip(dn, 0, 2**sensor.bit_depth - 1).astype(np.uint16)


def has_distortion(sensor: SensorSpec) -> bool:
    """Whether the sensor's lens has any distortion coefficient other than 0."""
    return any(c != 0.0 for c in sensor.distortion)


def distort_points(camera: Camera, coefficients, uv_px: np.ndarray) -> np.ndarray:
    """Ideal pinhole image points (..., 2) px -> where the distorted lens images them (OpenCV model)."""
    k1, k2, p1, p2, k3 = coefficients
    f = camera.focal_length_mm / camera.pixel_pitch_mm
    cx, cy = camera.principal_point_px
    uv = np.asarray(uv_px, np.float64)
    x, y = (uv[..., 0] - cx) / f, (uv[..., 1] - cy) / f
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack((cx + f * xd, cy + f * yd), axis=-1)


def undistort_points(camera: Camera, coefficients, uv_px: np.ndarray, iterations: int = 20) -> np.ndarray:
    """Inverse of :func:`distort_points` by fixed-point iteration (converged far below 1e-6 px for
    the mild distortions of a machine-vision lens)."""
    target = np.asarray(uv_px, np.float64)
    ideal = target.copy()
    for _ in range(iterations):
        ideal = ideal + (target - distort_points(camera, coefficients, ideal))
    return ideal


def distort_image(ideal: np.ndarray, camera: Camera, coefficients, window=None) -> np.ndarray:
    """The image a distorted lens forms, from the ideal pinhole render, by bilinear remapping.

    Parameters
    ----------
    ideal : (h, w) float32, the pinhole render of ``window`` (x0, y0, w, h) (default: full frame)

    Each output pixel centre is undistorted to the ideal image and sampled there.  Near the
    border of a crop window the source may lie outside it and the edge pixel is repeated.
    """

    h, w = ideal.shape
    x0, y0 = (window[0], window[1]) if window is not None else (0, 0)
    u, v = np.meshgrid(x0 + np.arange(w) + 0.5, y0 + np.arange(h) + 0.5)
    src = undistort_points(camera, coefficients, np.stack((u, v), axis=-1))
    map_x = (src[..., 0] - x0 - 0.5).astype(np.float32)  # cv2: pixel centres at integers
    map_y = (src[..., 1] - y0 - 0.5).astype(np.float32)
    return cv2.remap(np.asarray(ideal, np.float32), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
