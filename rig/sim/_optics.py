"""The lens's diffraction and the illumination's non-uniformity, without a renderer (pure numpy).

*Diffraction.*  A circular aperture in incoherent light images a point as the Airy pattern

    I(r) = pi / (4 (lambda N)^2) [2 J1(x) / x]^2,   x = pi r / (lambda N)

(r in the image plane, mm; energy-normalised, 1/mm^2; first dark ring at r = 1.22 lambda N),
with N the working f-number F / D: the lens-to-sensor distance F (the camera constant) over the
pupil's diameter D (:func:`diffraction_of`).  Its encircled energy has Rayleigh's closed form
EE(r) = 1 - J0(x)^2 - J1(x)^2.  A band of wavelengths (a flat spectrum) averages the patterns of
:data:`BAND_WAVELENGTHS` wavelengths spread evenly across it.  The pattern is truncated at the
radius that holds :data:`PSF_ENCIRCLED_ENERGY` of the energy and renormalised (docs/specs.md
says what that does to the edge-spread function).

A pixel's value is the radiance convolved with the PSF and integrated over the pixel's box.  The
PSF is split at :attr:`Diffraction.core_radius_px` (its first dark ring) into a *core* and a
*tail*, integrated differently:

* the core, by Monte Carlo: each sample's image-plane position is drawn from the pixel's core
  kernel box * core (:meth:`Diffraction.pixel_kernel`), tabulated on a grid of
  :data:`KERNEL_NODES_PER_LAMBDA_N` nodes per lambda N (and a whole, even number per pixel), and
  sampled by inversion (:meth:`Diffraction.sampling_tables`): x from the quantiles of its
  x-marginal, then y from the quantiles of its distribution in y at the x node nearest that x,
  both linear between quantiles;
* the tail (the rings beyond, to the truncation radius), deterministically
  (:meth:`Diffraction.apply_tail`): the rendered image is convolved with the tail integrated over
  a pixel at each whole-pixel offset (:meth:`Diffraction.tail_weights`), in exact integer
  arithmetic (weights in units of 2^-:data:`TAIL_WEIGHT_BITS`, the image in units of
  2^-:data:`TAIL_SOURCE_BITS`), so a pixel's value does not depend on the window it is computed in.

The core's tables and the tail's weights are symmetric about the pixel's centre in x and in y,
so neither moves an isolated edge.

*Illumination* (:func:`illuminate`), on the linear image before the sensor: the backlight's
smooth radial fall-off and its diffuser's texture (a multiplicative field, where the chief ray
of each pixel's centre meets the backlight plane), the lens's cos^4 vignetting (at the pixel's
position on the sensor), then the veiling glare (a fraction of the sensor's mean backlight level
added everywhere).  The pins still block the backlight: the field multiplies the render, whose
pins are 0.  The texture is a sum of :data:`TEXTURE_MODES` random plane waves drawn from the
backlight's own seed, so it is the same in every view and trial and a crop window holds the same
values as the full frame.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import fft
from scipy.ndimage import convolve1d
from scipy.optimize import brentq
from scipy.special import j0, j1

from rig.core import BacklightSpec, RigSpec

from ._camera import Camera

__all__ = [
    "BACKLIGHT_BEHIND_MM",
    "PSF_ENCIRCLED_ENERGY",
    "BAND_WAVELENGTHS",
    "KERNEL_NODES_PER_LAMBDA_N",
    "MARGINAL_QUANTILES",
    "CONDITIONAL_QUANTILES",
    "TAIL_WEIGHT_BITS",
    "TAIL_SOURCE_BITS",
    "TAIL_SOURCE_LIMIT",
    "TEXTURE_MODES",
    "GLARE_GRID_PX",
    "airy_psf",
    "airy_encircled_energy",
    "working_f_number",
    "Diffraction",
    "diffraction_of",
    "illumination_field",
    "veiling_glare",
    "illuminate",
]

BACKLIGHT_BEHIND_MM = 60.0  # distance of the backlight behind the rotation axis

PSF_ENCIRCLED_ENERGY = 0.995  # the PSF is truncated at the radius holding this fraction of its energy

BAND_WAVELENGTHS = 21  # wavelengths averaged across a band (a flat spectrum)

KERNEL_NODES_PER_LAMBDA_N = 16  # nodes of the tabulated pixel kernel per lambda N (at least)

MARGINAL_QUANTILES = 4096  # quantiles of the kernel's x-marginal in the renderer's sampling table

CONDITIONAL_QUANTILES = 256  # quantiles of the kernel's y-distribution per x node

TAIL_WEIGHT_BITS = 24  # the tail's weights are whole multiples of 2^-24

TAIL_SOURCE_BITS = 15  # the image the tail spreads is rounded to whole multiples of 2^-15

TAIL_SOURCE_LIMIT = 8.0  # the largest value it may hold: the FFT's round-off then stays far below half a unit

TEXTURE_MODES = 256  # plane waves summed into the diffuser's texture

GLARE_GRID_PX = 4  # the sensor's mean backlight level is taken at every 4th pixel in x and y


def airy_psf(r_mm, wavelength_mm: float, f_number: float) -> np.ndarray:
    """The energy-normalised Airy PSF of a circular aperture, 1/mm^2.

    Parameters
    ----------
    r_mm : array_like
        Distance from the pattern's centre in the image plane, mm.
    wavelength_mm : float
        lambda, mm.
    f_number : float
        The working f-number N (image distance over pupil diameter).

    Returns
    -------
    ndarray
        pi / (4 (lambda N)^2) [2 J1(x) / x]^2 with x = pi r / (lambda N) (its integral over the
        plane is 1).

    Examples
    --------
    >>> from rig.sim import airy_psf
    >>> float(airy_psf(1.22 * 0.00055 * 8, 0.00055, 8.0)) < 1e-4 * float(airy_psf(0.0, 0.00055, 8.0))  # first zero
    True
    """
    scale = wavelength_mm * f_number
    x = math.pi * np.asarray(r_mm, float) / scale
    with np.errstate(invalid="ignore", divide="ignore"):
        amplitude = np.where(x > 1e-8, 2 * j1(x) / x, 1.0)
    return math.pi / (4 * scale**2) * amplitude**2


def airy_encircled_energy(r_mm, wavelength_mm: float, f_number: float) -> np.ndarray:
    """The fraction of the Airy pattern's energy within radius ``r_mm``: 1 - J0(x)^2 - J1(x)^2 (Rayleigh).

    Examples
    --------
    >>> from rig.sim import airy_encircled_energy
    >>> round(float(airy_encircled_energy(1.2197 * 0.00055 * 8, 0.00055, 8.0)), 3)  # within the first dark ring
    0.838
    """
    x = math.pi * np.asarray(r_mm, float) / (wavelength_mm * f_number)
    return 1.0 - j0(x) ** 2 - j1(x) ** 2


def working_f_number(rig: RigSpec) -> float:
    """The image-side working f-number F / D of the rig's lens.

    The thin lens that focuses ``focus_distance_mm`` s_f (default Lz) onto the sensor at the camera
    constant F has the focal length f = F s_f / (F + s_f) and the pupil diameter D = f / N, so
    F / D = N (F + s_f) / s_f = N (1 + m), m = F / s_f the magnification.

    Examples
    --------
    >>> from rig.core import load_rig
    >>> from rig.sim import working_f_number
    >>> rig = load_rig("default")
    >>> rig = rig.model_copy(update={"camera": rig.camera.model_copy(update={"f_number": 8.0})})
    >>> round(working_f_number(rig), 4)  # 8 (1 + 16 / 121)
    9.0579
    """
    cam = rig.camera
    s_f = cam.focus_distance_mm or cam.distance_to_axis_mm
    return cam.f_number * (cam.focal_length_mm + s_f) / s_f


@dataclass(frozen=True)
class Diffraction:
    """The Airy PSF of a rig's lens, in pixels of its sensor.

    Attributes
    ----------
    wavelengths_mm : tuple of float
        The wavelengths whose (energy-normalised) patterns are averaged, mm.
    f_number : float
        The working f-number (:func:`working_f_number`).
    pixel_pitch_mm : float
        The sensor's pitch, mm.

    Examples
    --------
    >>> from rig.sim import Diffraction
    >>> psf = Diffraction((0.00055,), 8.0, 0.0048)
    >>> round(psf.first_zero_px, 3), round(psf.radius_px, 1)  # 1.22 lambda N; where 99.5 % is held
    (1.118, 37.2)
    """

    wavelengths_mm: tuple[float, ...]
    f_number: float
    pixel_pitch_mm: float

    @property
    def first_zero_px(self) -> float:
        """The first dark ring's radius at the mean wavelength, 1.2197 lambda N, px."""
        return 1.2197 * float(np.mean(self.wavelengths_mm)) * self.f_number / self.pixel_pitch_mm

    def psf(self, r_px) -> np.ndarray:
        """The band's PSF at ``r_px`` (untruncated), per px^2 (its integral over the plane is 1)."""
        r_mm = np.asarray(r_px, float) * self.pixel_pitch_mm
        return np.mean([airy_psf(r_mm, w, self.f_number) for w in self.wavelengths_mm], axis=0) * self.pixel_pitch_mm**2

    def encircled_energy(self, r_px) -> np.ndarray:
        """The band's encircled energy within ``r_px`` (untruncated)."""
        r_mm = np.asarray(r_px, float) * self.pixel_pitch_mm
        return np.mean([airy_encircled_energy(r_mm, w, self.f_number) for w in self.wavelengths_mm], axis=0)

    @functools.cached_property
    def radius_px(self) -> float:
        """The truncation radius: where the encircled energy reaches :data:`PSF_ENCIRCLED_ENERGY`, px."""
        scale_px = min(self.wavelengths_mm) * self.f_number / self.pixel_pitch_mm
        # 1 - EE(x) ~ 2 / (pi x) for large x: the root lies well inside 4x that estimate
        top = 4 * 2 / (math.pi * (1 - PSF_ENCIRCLED_ENERGY)) * scale_px / math.pi + 10 * scale_px
        return float(brentq(lambda r: float(self.encircled_energy(r)) - PSF_ENCIRCLED_ENERGY, 1e-6, top, xtol=1e-9))

    @property
    def core_radius_px(self) -> float:
        """Where the core ends and the tail begins: the first dark ring (:attr:`first_zero_px`), px.

        The core holds about 84 % of the energy; the renderer samples it by rays, so adaptive
        sampling widens its edge marks by this radius only."""
        return self.first_zero_px

    @functools.cache  # noqa: B019 - one table per (frozen, hashable) PSF and part, kept for the process
    def pixel_kernel(self, part: str) -> tuple[np.ndarray, float]:
        """A part of the pixel's kernel K = box * PSF (truncated) on a square grid of nodes.

        Parameters
        ----------
        part : {"core", "tail"}
            ``core``: the PSF within :attr:`core_radius_px`; ``tail``: beyond it, to
            :attr:`radius_px`.  The two add up to the whole kernel, node for node.

        Returns
        -------
        table : (n, n) ndarray of float64
            The part of K at the nodes x_i = i / m px, i = -(n - 1) / 2 .. (n - 1) / 2, in y (rows)
            and x, about the pixel's centre; unnormalised (the two parts' sums times 1 / m^2 add up
            to about 0.995).  Read-only.
        half_extent_px : float
            The nodes' extent (n - 1) / (2 m), px: the table covers [-half, half]^2 about the centre.

        Notes
        -----
        m is the least even number of nodes per pixel with at most lambda_min N /
        :data:`KERNEL_NODES_PER_LAMBDA_N` between nodes (and at least 4).  The PSF is taken at the
        nodes (zero beyond the part's radii) and the box by the trapezoidal rule over exactly one
        pixel (m + 1 nodes, the end ones at half weight), separably in x and y.
        """
        if part not in ("core", "tail"):
            raise ValueError(f"part must be core or tail, got {part!r}")
        scale_px = min(self.wavelengths_mm) * self.f_number / self.pixel_pitch_mm
        m = max(4, 2 * math.ceil(KERNEL_NODES_PER_LAMBDA_N / scale_px / 2))
        outer = self.core_radius_px if part == "core" else self.radius_px
        half_nodes = math.ceil(outer * m) + m // 2 + 1
        x = np.arange(-half_nodes, half_nodes + 1) / m
        # the radial profile on a fine table, then interpolated: one Bessel evaluation per table entry
        r_table = np.linspace(0.0, self.radius_px, max(4096, int(self.radius_px * m * 8)))
        r = np.hypot(x[:, None], x[None, :])
        inside = r <= self.core_radius_px if part == "core" else (r > self.core_radius_px) & (r <= self.radius_px)
        psf = np.where(inside, np.interp(r, r_table, self.psf(r_table)), 0.0)
        box = np.ones(m + 1) / m
        box[[0, -1]] = 0.5 / m
        table = convolve1d(convolve1d(psf, box, axis=0, mode="constant"), box, axis=1, mode="constant")
        table.flags.writeable = False
        return table, half_nodes / m

    @functools.cache  # noqa: B019 - one table per (frozen, hashable) PSF, kept for the process
    def tail_weights(self) -> tuple[np.ndarray, float]:
        """The tail integrated over a pixel at every whole-pixel offset, and the core's share.

        Returns
        -------
        weights : (2 n + 1, 2 n + 1) ndarray of float64
            The tail part of the kernel (:meth:`pixel_kernel`) at offsets -n .. n px in y (rows) and
            x: the share of a pixel's light that comes from the pixel that far away, as fractions
            of the truncated PSF's energy, whole multiples of 2^-:data:`TAIL_WEIGHT_BITS`, exactly
            symmetric in x, in y and under transposition.  n is the largest offset that holds any
            weight (about the truncation radius).  Read-only.
        core_share : float
            1 - the weights' sum, exactly: the share of the core (about 0.84), so that a uniform
            image stays the same.

        Examples
        --------
        >>> from rig.sim import Diffraction
        >>> weights, core = Diffraction((0.00055,), 8.0, 0.0048).tail_weights()
        >>> weights.shape, round(core, 3), round(float(weights.sum()) + core, 12)
        ((75, 75), 0.842, 1.0)
        """
        core, _ = self.pixel_kernel("core")
        tail, half = self.pixel_kernel("tail")
        m = round((tail.shape[0] - 1) / (2 * half))  # nodes per px
        energy = (core.sum() + tail.sum()) / m**2
        centre = (tail.shape[0] - 1) // 2
        n = int(half)
        nodes = centre + m * np.arange(-n, n + 1)
        weights = tail[np.ix_(nodes, nodes)] / energy  # the table holds box integrals already
        # exactly symmetric (the table's sums round differently from either side)
        weights = (weights + weights[::-1]) / 2
        weights = (weights + weights[:, ::-1]) / 2
        weights = (weights + weights.T) / 2
        weights = np.rint(weights * 2.0**TAIL_WEIGHT_BITS) / 2.0**TAIL_WEIGHT_BITS
        reach = int(np.max(np.abs(np.flatnonzero(weights.any(axis=0)) - n)))
        weights = weights[n - reach : n + reach + 1, n - reach : n + reach + 1]
        weights.flags.writeable = False
        return weights, 1.0 - float(weights.sum())

    def apply_tail(self, core_image: np.ndarray, source: np.ndarray) -> np.ndarray:
        """The whole PSF's image from the core's: ``core_share`` x ``core_image`` + the tail's
        weights convolved with ``source``.

        The sum is exact: the source is rounded to whole multiples of 2^-:data:`TAIL_SOURCE_BITS`
        and the convolution of those integers with the weights' integers is computed by FFT and
        rounded back to integers (its round-off is far below a half), so a pixel's value is the
        same whatever window holds it.

        Parameters
        ----------
        core_image : (h, w) ndarray
            The render of the window with the core's blur (background 1, pin 0).
        source : (h + 2 n, w + 2 n) ndarray
            The image the tail spreads: the same window widened by the weights' reach n
            (:meth:`tail_weights`) on every side, values within [-:data:`TAIL_SOURCE_LIMIT`,
            :data:`TAIL_SOURCE_LIMIT`] (renders hold 0 to about 1).

        Returns
        -------
        (h, w) ndarray of float32

        Raises
        ------
        ValueError
            A source of the wrong shape, or one too large for the exact sum.

        Examples
        --------
        >>> import numpy as np
        >>> from rig.sim import Diffraction
        >>> psf = Diffraction((0.00055,), 8.0, 0.0048)
        >>> n = (psf.tail_weights()[0].shape[0] - 1) // 2
        >>> source = np.ones((3 + 2 * n, 4 + 2 * n))
        >>> psf.apply_tail(np.ones((3, 4)), source).tolist()[0]  # the backlight stays 1
        [1.0, 1.0, 1.0, 1.0]
        >>> source[n + 1, : n + 2] = 0.0  # a dark bar ending at the second pixel of the middle row
        >>> blurred = psf.apply_tail(np.ones((3, 4)), source)
        >>> bool(blurred[1, 0] < blurred[1, 1] < blurred[1, 3] < 1.0), bool(blurred[0, 0] == blurred[2, 0])
        (True, True)
        """

        weights, core_share = self.tail_weights()
        n = (weights.shape[0] - 1) // 2
        h, w = np.shape(core_image)
        if np.shape(source) != (h + 2 * n, w + 2 * n):
            raise ValueError(
                f"the tail's source must be the window widened by {n} px: {(h + 2 * n, w + 2 * n)}, "
                f"got {np.shape(source)}"
            )
        values = np.rint(np.asarray(source, np.float64) * 2.0**TAIL_SOURCE_BITS)
        if np.max(np.abs(values), initial=0.0) > TAIL_SOURCE_LIMIT * 2.0**TAIL_SOURCE_BITS:
            raise ValueError(f"the tail's source holds values beyond +-{TAIL_SOURCE_LIMIT} (renders hold 0 to about 1)")
        # a circular convolution as long as the source: what wraps round lands outside the h x w kept
        shape = tuple(fft.next_fast_len(a, real=True) for a in values.shape)
        # every core (each 1-D transform is computed alone, as with one: the same numbers)
        spread = fft.irfft2(fft.rfft2(values, shape, workers=-1) * self._weights_spectrum(shape), shape, workers=-1)
        spread = np.rint(spread[2 * n : 2 * n + h, 2 * n : 2 * n + w])
        tail = spread * 2.0 ** -(TAIL_SOURCE_BITS + TAIL_WEIGHT_BITS)
        return (core_share * np.asarray(core_image, np.float64) + tail).astype(np.float32)

    @functools.lru_cache(maxsize=8)  # noqa: B019 - a window size's spectrum, reused by its every view
    def _weights_spectrum(self, shape: tuple[int, int]) -> np.ndarray:
        """The FFT of the tail's weights (in whole units of 2^-TAIL_WEIGHT_BITS) on a grid of ``shape``."""

        return fft.rfft2(self.tail_weights()[0] * 2.0**TAIL_WEIGHT_BITS, shape)

    @functools.cache  # noqa: B019 - one table per (frozen, hashable) PSF, kept for the process
    def sampling_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the renderer samples the pixel's core kernel (:meth:`pixel_kernel` ``core``) from, by inversion.

        Returns
        -------
        x_quantiles : (MARGINAL_QUANTILES + 1,) ndarray of float64
            The quantiles k / Q of the kernel's x-marginal, px about the pixel's centre: a sample's
            x is their linear interpolation at a uniform u * Q.
        y_quantiles : (n, CONDITIONAL_QUANTILES + 1) ndarray of float64
            Per x node, the quantiles of the kernel's distribution in y at that x, px: a sample's y
            is the nearest node's, linearly interpolated at a uniform v * Q'.
        x_nodes : (n,) ndarray of float64
            The x nodes, px (evenly spaced; the columns of the kernel that hold any mass).

        Examples
        --------
        >>> from rig.sim import Diffraction
        >>> x_q, y_q, x_nodes = Diffraction((0.00055,), 8.0, 0.0048).sampling_tables()
        >>> float(x_q[2048]), float(y_q[len(x_nodes) // 2, 128])  # the medians: the pixel's centre
        (0.0, 0.0)
        """
        table, half = self.pixel_kernel("core")
        nodes = (np.arange(table.shape[1]) - (table.shape[1] - 1) / 2) * (half / ((table.shape[1] - 1) / 2))
        columns = table.sum(axis=0)
        keep = np.flatnonzero(columns > 0)
        keep = np.arange(keep[0], keep[-1] + 1)
        x_quantiles = _quantiles(columns[keep], nodes[keep], MARGINAL_QUANTILES)
        y_quantiles = np.stack([_quantiles(table[:, j], nodes, CONDITIONAL_QUANTILES) for j in keep])
        # exactly symmetric (the sums above round differently from either side)
        x_quantiles = (x_quantiles - x_quantiles[::-1]) / 2
        y_quantiles = (y_quantiles - y_quantiles[:, ::-1]) / 2
        y_quantiles = (y_quantiles + y_quantiles[::-1]) / 2
        for array in (x_quantiles, y_quantiles):
            array.flags.writeable = False
        return x_quantiles, y_quantiles, nodes[keep]


def _quantiles(masses: np.ndarray, centres: np.ndarray, count: int) -> np.ndarray:
    """The ``count + 1`` quantiles k / count of a histogram (cell masses at ``centres``, cells
    of the centres' spacing), linear between the cells' edges."""
    step = centres[1] - centres[0]
    edges = np.append(centres - step / 2, centres[-1] + step / 2)
    cdf = np.append(0.0, np.cumsum(masses))
    return np.interp(np.linspace(0.0, 1.0, count + 1) * cdf[-1], cdf, edges)


def diffraction_of(rig: RigSpec) -> Diffraction | None:
    """The rig's :class:`Diffraction` (its ``[optics]`` at the working f-number), or None when it is off.

    Examples
    --------
    >>> from rig.core import OpticsSpec, load_rig
    >>> from rig.sim import diffraction_of
    >>> rig = load_rig("default")
    >>> diffraction_of(rig) is None
    True
    >>> lens = rig.camera.model_copy(update={"f_number": 8.0})
    >>> on = rig.model_copy(update={"camera": lens, "optics": OpticsSpec(diffraction=True)})
    >>> round(diffraction_of(on).first_zero_px, 3)  # 1.22 x 0.55 um x 9.06 / 4.8 um
    1.266
    """
    if not rig.optics.diffraction:
        return None
    wavelengths = tuple(w * 1e-6 for w in rig.optics.wavelengths_nm(BAND_WAVELENGTHS))
    return Diffraction(wavelengths, working_f_number(rig), rig.camera.pixel_pitch_um * 1e-3)


def illumination_field(rig: RigSpec, window) -> np.ndarray | None:
    """The multiplicative field of the backlight and the lens on a window: fall-off x texture x cos^4.

    Parameters
    ----------
    rig : RigSpec
        Its ``[backlight]``, ``[optics]`` ``vignetting_cos4`` and camera.
    window : (x0, y0, w, h) tuple of int
        Where on the sensor, px.

    Returns
    -------
    (h, w) ndarray of float64 or None
        The factor per pixel (at its centre), or None when every effect is off.  Read-only (cached).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import BacklightSpec, load_rig
    >>> from rig.sim import illumination_field
    >>> rig = load_rig("default").model_copy(update={"backlight": BacklightSpec(falloff_at_corner=0.1)})
    >>> field = illumination_field(rig, (0, 0, 1280, 960))
    >>> round(float(field[480, 640]), 4), round(float(field[0, 0]), 3)  # the centre, a corner
    (1.0, 0.9)
    >>> bool(np.array_equal(illumination_field(rig, (600, 400, 8, 8)), field[400:408, 600:608]))
    True
    """
    if _flat_field(rig):
        return None
    return _field(rig.backlight, rig.optics.vignetting_cos4, Camera.from_spec(rig), tuple(window))


def _flat_field(rig: RigSpec) -> bool:
    """Whether the field is 1 everywhere (no fall-off, texture or vignetting; glare aside)."""
    light = rig.backlight
    return light.falloff_at_corner == 0 and light.texture_amplitude == 0 and not rig.optics.vignetting_cos4


@functools.lru_cache(maxsize=16)
def _field(light: BacklightSpec, cos4: bool, camera: Camera, window) -> np.ndarray:
    x0, y0, w, h = window
    v, u = np.mgrid[y0 : y0 + h, x0 : x0 + w] + 0.5  # pixel centres
    field = _field_at(light, cos4, camera, u, v)
    field.flags.writeable = False
    return field


def _field_at(light: BacklightSpec, cos4: bool, camera: Camera, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The field at sensor positions (u, v) px (continuous coordinates)."""
    cx, cy = camera.principal_point_px
    width, height = camera.resolution_px
    # where the chief ray through (u, v) meets the backlight plane, mm (pinhole magnification)
    scale = camera.pixel_pitch_mm * (camera.distance_to_axis_mm + BACKLIGHT_BEHIND_MM) / camera.focal_length_mm
    xb, yb = (u - cx) * scale, (cy - v) * scale
    field = np.ones(np.broadcast(u, v).shape)
    if light.falloff_at_corner > 0:
        corner = max(math.hypot(a - cx, b - cy) for a in (0, width) for b in (0, height)) * scale
        field = field * (1.0 - light.falloff_at_corner * (xb**2 + yb**2) / corner**2)
    if light.texture_amplitude > 0:
        rng = np.random.default_rng([light.texture_seed, 0x7465787475726500])  # the backlight's own stream
        k = rng.standard_normal((TEXTURE_MODES, 2)) / light.texture_scale_mm  # correlation exp(-d^2 / 2 l^2)
        phase = rng.uniform(0.0, 2 * math.pi, TEXTURE_MODES)
        texture = np.zeros_like(field)
        for kx, ky, p in zip(k[:, 0], k[:, 1], phase):
            texture += np.cos(kx * xb + ky * yb + p)
        field = field * np.maximum(1.0 + light.texture_amplitude * math.sqrt(2 / TEXTURE_MODES) * texture, 0.0)
    if cos4:
        tan2 = ((u - cx) ** 2 + (v - cy) ** 2) * (camera.pixel_pitch_mm / camera.focal_length_mm) ** 2
        field = field / (1.0 + tan2) ** 2  # cos^4 = 1 / (1 + tan^2)^2
    return field


def veiling_glare(rig: RigSpec) -> float:
    """The glare added to every pixel: ``veiling_glare_fraction`` x the sensor's mean backlight level.

    The mean is the field's (:func:`illumination_field`) at the centres of every
    :data:`GLARE_GRID_PX`-th pixel of the whole sensor, so every window gets the same glare.

    Examples
    --------
    >>> from rig.core import BacklightSpec, load_rig
    >>> from rig.sim import veiling_glare
    >>> rig = load_rig("default")
    >>> veiling_glare(rig)
    0.0
    >>> veiling_glare(rig.model_copy(update={"backlight": BacklightSpec(veiling_glare_fraction=0.02)}))
    0.02
    """
    light = rig.backlight
    if light.veiling_glare_fraction == 0:
        return 0.0
    if _flat_field(rig):
        return light.veiling_glare_fraction
    return _glare(light, rig.optics.vignetting_cos4, Camera.from_spec(rig))


@functools.lru_cache(maxsize=16)
def _glare(light: BacklightSpec, cos4: bool, camera: Camera) -> float:
    width, height = camera.resolution_px
    step = GLARE_GRID_PX
    v, u = np.mgrid[step // 2 + 0.5 : height : step, step // 2 + 0.5 : width : step]  # pixel centres
    return light.veiling_glare_fraction * float(_field_at(light, cos4, camera, u, v).mean())


def illuminate(linear: np.ndarray, rig: RigSpec, window) -> np.ndarray:
    """The linear image as the sensor receives it: ``linear`` x the field, plus the veiling glare.

    Parameters
    ----------
    linear : (h, w) ndarray
        The render (background 1, pin 0) of ``window``.
    rig : RigSpec
    window : (x0, y0, w, h) tuple of int
        Where ``linear`` lies on the sensor, px.

    Returns
    -------
    (h, w) ndarray
        ``linear`` itself when every effect is off; else float32 of linear x field + glare.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import BacklightSpec, load_rig
    >>> from rig.sim import illuminate
    >>> rig = load_rig("default")
    >>> image = np.array([[1.0, 0.0]], np.float32)
    >>> illuminate(image, rig, (640, 480, 2, 1)) is image
    True
    >>> glare = rig.model_copy(update={"backlight": BacklightSpec(veiling_glare_fraction=0.05)})
    >>> illuminate(image, glare, (640, 480, 2, 1))  # the pin is no longer black
    array([[1.05, 0.05]], dtype=float32)
    """
    if rig.backlight.uniform and not rig.optics.vignetting_cos4:
        return linear
    field = illumination_field(rig, window)
    out = np.asarray(linear, np.float64) if field is None else linear * field
    return (out + veiling_glare(rig)).astype(np.float32)
