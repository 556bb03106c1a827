"""Sub-pixel edges of backlit silhouettes along scan lines.

Images are normalised first (:func:`normalise`): background about 1, pin about 0, from a
background estimate of the image itself, never from knowledge of the renderer.  Edges are then
found on 1-D profiles (image rows, or samples along a line) in two stages, as in NASA GIANT's
edge detectors: :func:`identify` finds each crossing of the half level to the pixel, and
:func:`refine` measures its sub-pixel position with one of three operators:

``moment``
    Tabatabai & Mitchell's moment-preserving edge (IEEE PAMI 6(2), 1984): the first three sample
    moments of the window are matched by an ideal step with levels h1 < h2 and a fraction p1 of
    the window at h1; the edge is at the start of the window plus n p1 (dark first) or n (1 - p1)
    (bright first).  This is the spatial-moment family of paper 001's refs. 2 and 10.
``area``
    The zeroth moment of the normalised profile: with the two levels taken from the ends of the
    window, the edge lies where the bright part's area ends.  Exact for an ideal step imaged by
    area-integrating pixels (a box reconstruction filter), whatever the sub-pixel phase.
``crossing``
    The baseline: linear interpolation of the half-level crossing between pixel centres.

Positions are continuous pixel coordinates along the profile: sample i covers [i, i + 1) and its
centre is i + 0.5 (the convention of :mod:`pipeline.camera`).  Point sets are returned 2 x n,
x (u) first, then y (v).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = [
    "OPERATORS",
    "EdgeOptions",
    "ProfileEdges",
    "estimate_background",
    "normalise",
    "identify",
    "refine",
    "profile_edges",
    "sample_line",
]

OPERATORS = ("moment", "area", "crossing")


@dataclass(frozen=True)
class EdgeOptions:
    """Options of edge identification and refinement.

    operator : ``moment``, ``area`` or ``crossing``.
    half_window_px : samples each side of the crossing used by the operator (window 2w + 2).
    level : normalised level whose crossings identify edges.
    min_contrast : smallest level difference across a window to accept it as an edge.
    """

    operator: str = "area"
    half_window_px: int = 4
    level: float = 0.5
    min_contrast: float = 0.3

    def __post_init__(self) -> None:
        if self.operator not in OPERATORS:
            raise ValueError(f"unknown edge operator '{self.operator}' (choose from {', '.join(OPERATORS)})")
        if self.half_window_px < 1:
            raise ValueError("half_window_px must be >= 1")


@dataclass(frozen=True)
class ProfileEdges:
    """Edges found on a stack of 1-D profiles.

    profile : (n,) index of the profile each edge is on
    position_px : (n,) sub-pixel position along the profile, continuous coordinates
    polarity : (n,) -1 where the profile goes from bright to dark, +1 from dark to bright
    contrast : (n,) bright minus dark level across the edge (normalised units)
    """

    profile: np.ndarray
    position_px: np.ndarray
    polarity: np.ndarray
    contrast: np.ndarray


def estimate_background(image: np.ndarray, kernel_px: int = 31, degree: int = 2, step_px: int = 4) -> np.ndarray:
    """Smooth estimate of the backlight behind dark silhouettes, same shape as the image.

    On a grid of every ``step_px``-th pixel, a grey-level closing with a kernel wider than any pin
    fills the dark pins; the grid pixels close to that closing are background, and a 2-D
    polynomial fitted to them is the estimate.  The fit, unlike the closing itself, stays
    right up to the image border where a vignetted backlight slopes.

    Parameters
    ----------
    image : (H, W) array, any numeric type
    kernel_px : side of the closing's kernel; must exceed the widest silhouette in pixels
    degree : degree of the polynomial in u and v
    step_px : grid spacing of the pixels used in the fit

    Returns
    -------
    (H, W) float32 background in the image's units
    """
    img = np.asarray(image, dtype=np.float32)
    h, w = img.shape
    sample = img[::step_px, ::step_px]
    side = max(kernel_px // step_px, 1) | 1
    reference = cv2.morphologyEx(
        sample, cv2.MORPH_CLOSE, np.ones((side, side), np.uint8), borderType=cv2.BORDER_REPLICATE
    )
    mask = sample > 0.9 * reference
    if mask.sum() < 4 * (degree + 1) ** 2:
        return cv2.resize(reference, (w, h), interpolation=cv2.INTER_LINEAR)
    vv, uu = np.nonzero(mask)

    def powers(index, size):  # normalised coordinate to the powers 0..degree
        x = 2 * np.asarray(index, np.float64) / max(size, 1) - 1
        return x[:, None] ** np.arange(degree + 1)

    pairs = [(i, j) for i in range(degree + 1) for j in range(degree + 1 - i)]
    pu, pv = powers(uu * step_px, w), powers(vv * step_px, h)
    design = np.stack([pu[:, i] * pv[:, j] for i, j in pairs], axis=1)
    coef, *_ = np.linalg.lstsq(design, sample[mask], rcond=None)
    table = np.zeros((degree + 1, degree + 1))  # table[j, i] multiplies v^j u^i
    for (i, j), c in zip(pairs, coef):
        table[j, i] = c
    return (powers(np.arange(h), h) @ table @ powers(np.arange(w), w).T).astype(np.float32)


def normalise(
    image: np.ndarray, black_level: float = 0.0, background: np.ndarray | float | None = None, kernel_px: int = 31
) -> np.ndarray:
    """Image as a camera delivers it (8 to 16 bit) to float: background about 1, pin about 0.

    Parameters
    ----------
    image : (H, W) digital numbers
    black_level : digital number of no light (the sensor's offset)
    background : background in digital numbers (array or scalar); estimated from the image when None
    kernel_px : kernel of :func:`estimate_background`

    Returns
    -------
    (H, W) float32
    """
    if background is not None and np.ndim(background) == 0:  # one fused pass (OpenCV): 4x numpy's time
        scale = 1.0 / max(float(background) - black_level, 1e-6)
        image = np.asarray(image)
        return cv2.addWeighted(image, scale, image, 0.0, -black_level * scale, dtype=cv2.CV_32F)
    img = np.asarray(image, dtype=np.float32)
    bg = estimate_background(img, kernel_px) if background is None else np.asarray(background, np.float32)
    span = np.maximum(bg - black_level, 1e-6)
    return (img - black_level) / span


def identify(profiles: np.ndarray, options: EdgeOptions = EdgeOptions()):
    """Crossings of the half level, to the pixel, whose windows fit and hold a single edge.

    Parameters
    ----------
    profiles : (P, L) normalised profiles

    Returns
    -------
    profile : (n,) profile index
    left : (n,) sample index just before the crossing
    polarity : (n,) -1 bright to dark, +1 dark to bright
    """
    prof = np.atleast_2d(np.asarray(profiles, dtype=np.float64))
    above = prof >= options.level
    change = above[:, 1:] != above[:, :-1]
    rows, left = np.nonzero(change)
    polarity = np.where(above[rows, left + 1], 1, -1)
    w = options.half_window_px
    inside = (left - w >= 0) & (left + w + 1 < prof.shape[1])
    same_row_next = np.r_[rows[1:] == rows[:-1], False]
    gap_next = np.r_[left[1:] - left[:-1], np.iinfo(np.int64).max]
    # the levels come from the window's two end samples, which must lie on the plateau between the
    # two crossings: a neighbour closer than w + 2 samples would bias them (and the edge) toward it
    crowded = same_row_next & (gap_next <= w + 1)
    lone = ~crowded
    lone[1:] &= ~crowded[:-1]
    keep = inside & lone
    return rows[keep], left[keep], polarity[keep]


def refine(profiles: np.ndarray, identified, options: EdgeOptions = EdgeOptions()) -> ProfileEdges:
    """Sub-pixel position of each identified edge with the chosen operator."""
    prof = np.atleast_2d(np.asarray(profiles, dtype=np.float64))
    rows, left, polarity = identified
    w = options.half_window_px
    offsets = np.arange(-w, w + 2)
    start = left - w  # first sample of the window
    window = prof[rows[:, None], left[:, None] + offsets]  # (n, 2w + 2)
    n = window.shape[1]
    ends = min(2, w)
    first = window[:, :ends].mean(axis=1)
    last = window[:, -ends:].mean(axis=1)
    bright = np.maximum(first, last)
    dark = np.minimum(first, last)
    contrast = bright - dark
    falling = polarity < 0
    if options.operator == "area":
        frac = np.clip((window - dark[:, None]) / np.maximum(contrast, 1e-12)[:, None], -0.5, 1.5)
        bright_len = frac.sum(axis=1)
        position = np.where(falling, start + bright_len, start + n - bright_len)
    elif options.operator == "moment":
        m1 = window.mean(axis=1)
        m2 = (window**2).mean(axis=1)
        m3 = (window**3).mean(axis=1)
        sigma = np.sqrt(np.maximum(m2 - m1**2, 1e-18))
        skew = (m3 + 2 * m1**3 - 3 * m1 * m2) / sigma**3
        p_dark = 0.5 * (1 + skew * np.sqrt(1 / (4 + skew**2)))
        position = np.where(falling, start + n * (1 - p_dark), start + n * p_dark)
    else:
        half = (bright + dark) / 2
        a = prof[rows, left]
        b = prof[rows, left + 1]
        t = (a - half) / np.where(a != b, a - b, 1.0)
        position = left + 0.5 + np.clip(t, 0.0, 1.0)
    good = contrast >= options.min_contrast
    return ProfileEdges(rows[good], position[good], polarity[good], contrast[good])


def profile_edges(profiles: np.ndarray, options: EdgeOptions = EdgeOptions()) -> ProfileEdges:
    """:func:`identify` then :func:`refine`."""
    return refine(profiles, identify(profiles, options), options)


def sample_line(normalised: np.ndarray, start_uv, end_uv, step_px: float = 1.0):
    """Bilinear samples of the image along a segment, for edges on a line that is not a row.

    Parameters
    ----------
    start_uv, end_uv : (2,) segment ends in continuous pixel coordinates
    step_px : spacing of the samples

    Returns
    -------
    profile : (L,) float samples, sample i centred at start + (i + 0.5) step along the segment
    points : (2, L) their (u, v) positions

    Raises
    ------
    ValueError : the ends coincide or are not finite
    """
    start = np.asarray(start_uv, float)
    end = np.asarray(end_uv, float)
    length = float(np.hypot(*(end - start)))
    if not (np.isfinite(length) and length > 0):  # a point or non-finite ends: no direction to sample along
        raise ValueError(f"sample_line needs two distinct finite ends, got {start.tolist()} and {end.tolist()}")
    n = max(int(length / step_px), 2)
    t = (np.arange(n) + 0.5) * (length / n)
    direction = (end - start) / length
    pts = start[:, None] + direction[:, None] * t[None, :]
    # cv2.remap indexes pixel centres at integers: shift continuous coordinates by 0.5
    map_x = (pts[0] - 0.5).astype(np.float32)[None, :]
    map_y = (pts[1] - 0.5).astype(np.float32)[None, :]
    profile = cv2.remap(
        np.asarray(normalised, np.float32), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )[0]
    return profile.astype(np.float64), pts
