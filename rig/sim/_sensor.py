"""Sensor effects after rendering: lens distortion, and EMVA 1288's linear camera model.

The rendered linear image has background 1 (the backlight) and pin 0.  :func:`to_digital` turns it
into the digital numbers a camera of :class:`rig.core.SensorSpec` delivers, by the linear model of
EMVA 1288 (release 4.0), with the figures of :func:`sensor_model`:

* photo-electrons: mean mu_e = exposure x mu_e.sat x linear, times the pixel's photo-response
  (1 + PRNU x its fixed pattern), Poisson-distributed (shot noise, variance mu_e);
* dark signal: the pixel's fixed offset DSNU x its pattern, e-, plus a hot pixel's extra dark
  signal; then the temporal dark noise sigma_d (Gaussian, e- rms);
* saturation: the electrons clip at the saturation capacity mu_e.sat;
* output: DN = round(K x electrons + black level), clipped to 0 .. 2**bit_depth - 1; the rounding
  adds the quantisation variance 1/12 DN^2.

So mu_y = K mu_e + black and sigma_y^2 = K^2 (sigma_d^2 + mu_e) + 1/12 away from the clips.  The
fixed patterns (:func:`fixed_patterns`) are drawn per sensor pixel from the camera's serial alone,
one stream per pattern and row, so a crop window holds the same values as those pixels of the full
frame and every view and trial of one camera has the same patterns.  Without ``[sensor.emva]`` the
model is the rig's first one: mu_e.sat = ``full_well_e``, sigma_d = ``read_noise_e``, K maps the
full well to the top code, no fixed patterns (bit for bit the images it always gave).

:func:`distort_image` applies an OpenCV lens model (k1, k2, p1, p2, k3) by remapping the ideal
pinhole render; the model and its inverse are :mod:`pipeline.camera`'s (one implementation for
the rig and the pipeline).  Pixel coordinates are continuous with pixel centres at i + 0.5
(:mod:`pipeline.camera`); the normalised coordinates of OpenCV's model are ((u - cx) / f,
(v - cy) / f), the same in both conventions because the principal point shifts with the pixel
origin.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import replace

import cv2
import numpy as np

from pipeline.camera import Calibration
from pipeline.camera import distort_points as pipeline_distort_points
from pipeline.camera import undistort_points as pipeline_undistort_points
from rig.core import EmvaSpec, SensorSpec

from ._camera import Camera

__all__ = [
    "sensor_model",
    "fixed_patterns",
    "background_dn",
    "to_digital",
    "has_distortion",
    "distort_points",
    "undistort_points",
    "distort_image",
]


def sensor_model(sensor: SensorSpec) -> EmvaSpec:
    """The EMVA 1288 figures of a sensor: its ``[sensor.emva]``, or those its first fields imply.

    Without ``[sensor.emva]``: eta 1 (``exposure`` is in electrons), K = (2**bit_depth - 1) /
    full_well_e, sigma_d = read_noise_e, mu_e.sat = full_well_e, no fixed patterns.

    Parameters
    ----------
    sensor : SensorSpec

    Returns
    -------
    EmvaSpec

    Examples
    --------
    >>> from rig.core import load_rig
    >>> from rig.sim import sensor_model
    >>> model = sensor_model(load_rig("default").sensor)
    >>> model.saturation_capacity_e, model.dark_noise_e, round(model.system_gain_dn_per_e, 4), model.prnu_percent
    (10000.0, 5.0, 0.4095, 0.0)
    """
    if sensor.emva is not None:
        return sensor.emva
    return EmvaSpec(
        quantum_efficiency=1.0,
        system_gain_dn_per_e=sensor.gain_dn_per_e,
        dark_noise_e=sensor.read_noise_e,
        saturation_capacity_e=sensor.full_well_e,
    )


def _serial_seed(serial: str) -> int:
    return int.from_bytes(hashlib.sha256(serial.encode()).digest()[:8], "little")


def _pattern_rows(seed: int, tag: int, window, draw) -> np.ndarray:
    """Rows y0 .. y0 + h of a per-pixel pattern, each row its own stream: crop-invariant."""
    x0, y0, w, h = window
    return np.stack([draw(np.random.default_rng([seed, tag, y]), x0 + w)[x0:] for y in range(y0, y0 + h)])


@functools.lru_cache(maxsize=8)
def fixed_patterns(model: EmvaSpec, window: tuple[int, int, int, int]) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The sensor's fixed patterns on a window: photo-response factor and dark signal per pixel.

    Drawn from ``model.serial`` alone (the same for every view and trial of one camera), one
    stream per pattern and sensor row, so a window holds the same values as those pixels of any
    larger one.  The patterns are Gaussian: PRNU and DSNU are their standard deviations over the
    sensor; a hot pixel (each one with probability ``hot_pixel_fraction``) adds
    ``hot_pixel_dark_e`` to the dark signal.

    Parameters
    ----------
    model : EmvaSpec
        The figures (:func:`sensor_model`).
    window : (x0, y0, w, h) tuple of int
        Where on the sensor, px.

    Returns
    -------
    gain : (h, w) ndarray of float or None
        1 + PRNU x N(0, 1) per pixel (None when PRNU is 0).  Read-only (cached).
    dark_e : (h, w) ndarray of float or None
        DSNU x N(0, 1) + the hot pixels' extra signal, e- (None without DSNU and hot pixels).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import EmvaSpec
    >>> from rig.sim import fixed_patterns
    >>> model = EmvaSpec(quantum_efficiency=0.5, system_gain_dn_per_e=0.4, dark_noise_e=8.0,
    ...                  saturation_capacity_e=10000.0, dsnu_e=2.0, prnu_percent=1.0, serial="A1")
    >>> gain, dark = fixed_patterns(model, (0, 0, 64, 32))
    >>> gain.shape, bool(np.allclose(fixed_patterns(model, (10, 5, 8, 4))[1], dark[5:9, 10:18]))
    ((32, 64), True)
    >>> fixed_patterns(model.model_copy(update={"prnu_percent": 0.0}), (0, 0, 4, 4))[0] is None
    True
    """
    seed = _serial_seed(model.serial)
    gain = dark = None
    if model.prnu_percent > 0:
        gain = 1.0 + model.prnu_percent / 100 * _pattern_rows(seed, 0, window, lambda g, n: g.standard_normal(n))
        gain.flags.writeable = False
    if model.dsnu_e > 0 or (model.hot_pixel_fraction > 0 and model.hot_pixel_dark_e > 0):
        dark = model.dsnu_e * _pattern_rows(seed, 1, window, lambda g, n: g.standard_normal(n))
        hot = _pattern_rows(seed, 2, window, lambda g, n: g.random(n)) < model.hot_pixel_fraction
        dark = dark + model.hot_pixel_dark_e * hot
        dark.flags.writeable = False
    return gain, dark


def background_dn(sensor: SensorSpec) -> float:
    """Mean digital number of a pixel that sees only the backlight (before clipping).

    Parameters
    ----------
    sensor : SensorSpec

    Returns
    -------
    float
        exposure x mu_e.sat x K + black_level_dn, DN (a dataset's ``image.background_dn``); the
        fixed patterns average out over the sensor (hot pixels aside).

    Examples
    --------
    >>> from rig.core import EmvaSpec, SensorSpec, load_rig
    >>> from rig.sim import background_dn
    >>> round(background_dn(load_rig("default").sensor), 6)  # 0.8 of the 12-bit range
    3276.0
    >>> background_dn(SensorSpec(bit_depth=16, full_well_e=65535.0, exposure=0.5, black_level_dn=100.0))
    32867.5
    >>> emva = EmvaSpec(quantum_efficiency=0.5, system_gain_dn_per_e=0.3, dark_noise_e=8.0, saturation_capacity_e=1e4)
    >>> round(background_dn(SensorSpec(exposure=0.5, black_level_dn=64.0, emva=emva)), 6)
    1564.0
    """
    model = sensor_model(sensor)
    return sensor.exposure * model.saturation_capacity_e * model.system_gain_dn_per_e + sensor.black_level_dn


def to_digital(linear: np.ndarray, sensor: SensorSpec, rng: np.random.Generator, window=None) -> np.ndarray:
    """Digital numbers (uint16, 0 .. 2**bit_depth - 1) of a linear image, by EMVA 1288's linear model.

    Parameters
    ----------
    linear : (h, w) array_like of float
        Radiance relative to the backlight (background 1, pin 0); negative values count as 0.
    sensor : SensorSpec
        Exposure, black level, bit depth, shot noise and the EMVA figures (:func:`sensor_model`).
    rng : numpy.random.Generator
        For the shot and dark noise (the view's own stream).
    window : (x0, y0, w, h) tuple of int, optional
        Where ``linear`` lies on the sensor, px, for the fixed patterns (default: the top-left
        corner of the sensor).

    Returns
    -------
    (h, w) ndarray of uint16
        round(K min(Poisson(mu_e x gain) + dark + N(0, sigma_d), mu_e.sat) + black), clipped to
        the bit depth's range, with mu_e = exposure x mu_e.sat x linear and the pixel's fixed
        ``gain`` and ``dark`` signal (:func:`fixed_patterns`).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import EmvaSpec, SensorSpec
    >>> from rig.sim import to_digital
    >>> clean = SensorSpec(shot_noise=False, read_noise_e=0.0)  # 12 bits, background at 0.8 of full well
    >>> to_digital(np.array([[1.0, 0.0, 0.5, 2.0]]), clean, np.random.default_rng(0))
    array([[3276,    0, 1638, 4095]], dtype=uint16)
    >>> noisy = to_digital(np.ones((64, 64)), SensorSpec(), np.random.default_rng(0))
    >>> noisy.dtype, bool(abs(noisy.mean() - 3276) < 5)
    (dtype('uint16'), True)
    >>> emva = EmvaSpec(quantum_efficiency=0.5, system_gain_dn_per_e=0.3, dark_noise_e=0.0,
    ...                 saturation_capacity_e=1e4, hot_pixel_fraction=0.01, hot_pixel_dark_e=3000.0)
    >>> dark = to_digital(np.zeros((100, 100)), SensorSpec(shot_noise=False, emva=emva), np.random.default_rng(0))
    >>> sorted(set(dark.ravel().tolist())), int((dark > 0).sum())  # 1 % hot pixels, 900 DN each
    ([0, 900], 93)
    """
    model = sensor_model(sensor)
    linear = np.asarray(linear, np.float64)
    gain, dark = fixed_patterns(model, tuple(window) if window is not None else (0, 0, *linear.shape[::-1]))
    electrons = np.clip(linear, 0.0, None) * sensor.exposure * model.saturation_capacity_e
    if gain is not None:
        electrons = electrons * gain
    if sensor.shot_noise:
        electrons = rng.poisson(electrons).astype(np.float64)
    if dark is not None:
        electrons = electrons + dark
    if model.dark_noise_e > 0:
        electrons = electrons + rng.normal(0.0, model.dark_noise_e, electrons.shape)
    # the output saturates at mu_e.sat (without [sensor.emva] that is the top code, where it clipped)
    electrons = np.minimum(electrons, model.saturation_capacity_e)
    dn = np.rint(electrons * model.system_gain_dn_per_e + sensor.black_level_dn)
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


def _lens(camera: Camera, coefficients) -> Calibration:
    """The camera's calibration with the lens ``coefficients`` (only f and the principal point matter)."""
    return replace(camera.calibration(), distortion=tuple(float(c) for c in coefficients))


def distort_points(camera: Camera, coefficients, uv_px: np.ndarray) -> np.ndarray:
    """Ideal pinhole image points (..., 2) px -> where the distorted lens images them (OpenCV model):
    :func:`pipeline.camera.distort_points` with this camera's focal length and principal point.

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
    return pipeline_distort_points(_lens(camera, coefficients), uv_px)


def undistort_points(camera: Camera, coefficients, uv_px: np.ndarray) -> np.ndarray:
    """Inverse of :func:`distort_points`: :func:`pipeline.camera.undistort_points` (Newton's method,
    to 1e-9 px) with this camera's focal length and principal point.

    Parameters
    ----------
    camera : Camera
    coefficients : (5,) sequence of float
        OpenCV (k1, k2, p1, p2, k3).
    uv_px : (..., 2) array_like
        Distorted image points, px.

    Returns
    -------
    (..., 2) ndarray
        The ideal (pinhole) points, px.

    Raises
    ------
    ValueError
        Where the lens model does not invert (beyond its fold; a rig spec's lens is checked to
        invert over the whole sensor).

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
    return pipeline_undistort_points(_lens(camera, coefficients), uv_px)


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
