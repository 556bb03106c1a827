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
    """Mean digital number of a pixel that sees only the backlight (before clipping).

    Parameters
    ----------
    sensor : SensorSpec

    Returns
    -------
    float
        exposure x full_well_e x gain + black_level_dn, DN (a dataset's ``image.background_dn``).

    Examples
    --------
    >>> from rig.core import SensorSpec, load_rig
    >>> from rig.sim import background_dn
    >>> round(background_dn(load_rig("default").sensor), 6)  # 0.8 of the 12-bit range
    3276.0
    >>> background_dn(SensorSpec(bit_depth=16, full_well_e=65535.0, exposure=0.5, black_level_dn=100.0))
    32867.5
    """
    return sensor.exposure * sensor.full_well_e * sensor.gain_dn_per_e + sensor.black_level_dn


def to_digital(linear: np.ndarray, sensor: SensorSpec, rng: np.random.Generator) -> np.ndarray:
    """Digital numbers (uint16, 0 .. 2**bit_depth - 1) of a linear image.

    Parameters
    ----------
    linear : (h, w) array_like of float
        Radiance relative to the backlight (background 1, pin 0); negative values count as 0.
    sensor : SensorSpec
        Exposure, full well, noise, black level and bit depth.
    rng : numpy.random.Generator
        For the shot and read noise (the view's own stream).

    Returns
    -------
    (h, w) ndarray of uint16
        round(gain * (Poisson(exposure * full_well * linear) + N(0, read_noise)) + black),
        clipped to the bit depth's range.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import SensorSpec
    >>> from rig.sim import to_digital
    >>> clean = SensorSpec(shot_noise=False, read_noise_e=0.0)  # 12 bits, background at 0.8 of full well
    >>> to_digital(np.array([[1.0, 0.0, 0.5, 2.0]]), clean, np.random.default_rng(0))
    array([[3276,    0, 1638, 4095]], dtype=uint16)
    >>> noisy = to_digital(np.ones((64, 64)), SensorSpec(), np.random.default_rng(0))
    >>> noisy.dtype, bool(abs(noisy.mean() - 3276) < 5)
    (dtype('uint16'), True)
    """
    electrons = np.clip(np.asarray(linear, np.float64), 0.0, None) * sensor.exposure * sensor.full_well_e
    if sensor.shot_noise:
        electrons = rng.poisson(electrons).astype(np.float64)
    if sensor.read_noise_e > 0:
        electrons = electrons + rng.normal(0.0, sensor.read_noise_e, electrons.shape)
    dn = np.rint(electrons * sensor.gain_dn_per_e + sensor.black_level_dn)
    return np.clip(dn, 0, 2**sensor.bit_depth - 1).astype(np.uint16)


def has_distortion(sensor: SensorSpec) -> bool:
    """Whether the sensor's lens has any distortion coefficient other than 0.

    Parameters
    ----------
    sensor : SensorSpec

    Returns
    -------
    bool

    Examples
    --------
    >>> from rig.core import SensorSpec, load_rig
    >>> from rig.sim import has_distortion
    >>> has_distortion(load_rig("default").sensor), has_distortion(SensorSpec(distortion=(-0.1, 0.0, 0.0, 0.0, 0.0)))
    (False, True)
    """
    return any(c != 0.0 for c in sensor.distortion)


def distort_points(camera: Camera, coefficients, uv_px: np.ndarray) -> np.ndarray:
    """Ideal pinhole image points (..., 2) px -> where the distorted lens images them (OpenCV model).

    Parameters
    ----------
    camera : Camera
        Focal length, pixel pitch and principal point (the normalisation).
    coefficients : (5,) sequence of float
        OpenCV (k1, k2, p1, p2, k3).
    uv_px : (..., 2) array_like
        Ideal image points, px.

    Returns
    -------
    (..., 2) ndarray
        Distorted image points, px.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_rig
    >>> from rig.sim import Camera, distort_points
    >>> cam = Camera.from_spec(load_rig("default"))
    >>> np.round(distort_points(cam, (0.1, 0.0, 0.0, 0.0, 0.0), [[640.0, 480.0], [740.0, 480.0]]), 4)
    array([[640.   , 480.   ],
           [740.009, 480.   ]])
    """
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
    the mild distortions of a machine-vision lens).

    Parameters
    ----------
    camera : Camera
    coefficients : (5,) sequence of float
        OpenCV (k1, k2, p1, p2, k3).
    uv_px : (..., 2) array_like
        Distorted image points, px.
    iterations : int, optional
        Fixed-point steps (default 20).

    Returns
    -------
    (..., 2) ndarray
        The ideal (pinhole) points, px.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_rig
    >>> from rig.sim import Camera, distort_points, undistort_points
    >>> cam, k = Camera.from_spec(load_rig("default")), (-0.2, 0.05, 1e-3, -1e-3, 0.0)
    >>> ideal = np.array([[10.0, 20.0], [1000.0, 700.0]])
    >>> bool(np.abs(undistort_points(cam, k, distort_points(cam, k, ideal)) - ideal).max() < 1e-6)
    True
    """
    target = np.asarray(uv_px, np.float64)
    ideal = target.copy()
    for _ in range(iterations):
        ideal = ideal + (target - distort_points(camera, coefficients, ideal))
    return ideal


def distort_image(ideal: np.ndarray, camera: Camera, coefficients, window=None) -> np.ndarray:
    """The image a distorted lens forms, from the ideal pinhole render, by bilinear remapping.

    Each output pixel centre is undistorted to the ideal image and sampled there.  Near the
    border of a crop window the source may lie outside it and the edge pixel is repeated.

    Parameters
    ----------
    ideal : (h, w) array_like of float
        The pinhole render of ``window`` (converted to float32).
    camera : Camera
    coefficients : (5,) sequence of float
        OpenCV (k1, k2, p1, p2, k3) of the true lens.
    window : (x0, y0, w, h) tuple of int, optional
        Where ``ideal`` lies on the sensor, px (default: the full frame from (0, 0)).

    Returns
    -------
    (h, w) ndarray of float32
        The distorted image of the same window.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_rig
    >>> from rig.sim import Camera, distort_image
    >>> cam = Camera.from_spec(load_rig("default"))
    >>> ideal = np.tile(np.linspace(0.0, 1.0, 8, dtype=np.float32), (4, 1))
    >>> same = distort_image(ideal, cam, (0.0,) * 5, window=(636, 478, 8, 4))  # no distortion
    >>> same.dtype, bool(np.abs(same - ideal).max() < 1e-4)
    (dtype('float32'), True)
    >>> distort_image(ideal, cam, (0.1, 0.0, 0.0, 0.0, 0.0), window=(0, 0, 8, 4)).shape
    (4, 8)
    """

    h, w = ideal.shape
    x0, y0 = (window[0], window[1]) if window is not None else (0, 0)
    u, v = np.meshgrid(x0 + np.arange(w) + 0.5, y0 + np.arange(h) + 0.5)
    src = undistort_points(camera, coefficients, np.stack((u, v), axis=-1))
    map_x = (src[..., 0] - x0 - 0.5).astype(np.float32)  # cv2: pixel centres at integers
    map_y = (src[..., 1] - y0 - 0.5).astype(np.float32)
    return cv2.remap(np.asarray(ideal, np.float32), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
