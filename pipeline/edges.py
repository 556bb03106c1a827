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

import math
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

    Parameters
    ----------
    operator : str, optional
        ``moment``, ``area`` (default) or ``crossing``; see the module docstring.
    half_window_px : int, optional
        Samples each side of the crossing used by the operator (window 2w + 2), px.  Default 4.
    level : float, optional
        Normalised level whose crossings identify edges.  Default 0.5.
    min_contrast : float, optional
        Smallest level difference across a window to accept it as an edge (normalised units).
        Default 0.3.

    Raises
    ------
    ValueError
        If ``operator`` is not one of :data:`OPERATORS` or ``half_window_px`` is below 1.

    Examples
    --------
    >>> from pipeline.edges import EdgeOptions
    >>> EdgeOptions(operator="moment", half_window_px=3)
    EdgeOptions(operator='moment', half_window_px=3, level=0.5, min_contrast=0.3)
    >>> EdgeOptions(operator="sobel")
    Traceback (most recent call last):
        ...
    ValueError: unknown edge operator 'sobel' (choose from moment, area, crossing)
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

    Parameters
    ----------
    profile : ndarray (n,) of int
        Index of the profile each edge is on.
    position_px : ndarray (n,) of float
        Sub-pixel position along the profile, px, continuous coordinates (sample i covers
        [i, i + 1), its centre at i + 0.5).
    polarity : ndarray (n,) of int
        -1 where the profile goes from bright to dark, +1 from dark to bright.
    contrast : ndarray (n,) of float
        Bright minus dark level across the edge (normalised units).

    Examples
    --------
    What :func:`profile_edges` returns for a dark band from 12.3 px to 27.6 px:

    >>> import numpy as np
    >>> from pipeline.edges import profile_edges
    >>> x = np.arange(40)
    >>> profile = 1.0 - (np.clip(x + 1 - 12.3, 0, 1) - np.clip(x + 1 - 27.6, 0, 1))
    >>> edges = profile_edges(profile[None])
    >>> edges.profile, np.round(edges.position_px, 9), edges.polarity, np.round(edges.contrast, 9)
    (array([0, 0]), array([12.3, 27.6]), array([-1,  1]), array([1., 1.]))
    """

    profile: np.ndarray
    position_px: np.ndarray
    polarity: np.ndarray
    contrast: np.ndarray

    def of_profiles(self, start: int, stop: int) -> ProfileEdges:
        """The edges of profiles ``start`` to ``stop - 1`` of the stack, numbered from 0: what
        :func:`profile_edges` finds on that slice of the stack alone (each profile's edges are its own).

        Parameters
        ----------
        start, stop : int
            The profiles [start, stop) of the stack.

        Returns
        -------
        ProfileEdges
            Their edges, ``profile`` less ``start``.

        Examples
        --------
        >>> import numpy as np
        >>> from pipeline.edges import profile_edges
        >>> x = np.arange(40)
        >>> profile = 1.0 - (np.clip(x + 1 - 12.3, 0, 1) - np.clip(x + 1 - 27.6, 0, 1))
        >>> edges = profile_edges(np.stack((profile, profile[::-1], profile)))
        >>> edges.of_profiles(1, 3).profile, np.round(edges.of_profiles(1, 3).position_px, 9)
        (array([0, 0, 1, 1]), array([12.4, 27.7, 12.3, 27.6]))
        """
        lo, hi = np.searchsorted(self.profile, (start, stop))  # edges come in profile order
        return ProfileEdges(
            self.profile[lo:hi] - start, self.position_px[lo:hi], self.polarity[lo:hi], self.contrast[lo:hi]
        )


def estimate_background(image: np.ndarray, kernel_px: int = 31, degree: int = 2, step_px: int = 4) -> np.ndarray:
    """Smooth estimate of the backlight behind dark silhouettes, same shape as the image.

    On a grid of every ``step_px``-th pixel, a grey-level closing with a kernel wider than any pin
    fills the dark pins; the grid pixels close to that closing are background, and a 2-D
    polynomial fitted to them is the estimate.  The fit, unlike the closing itself, stays
    right up to the image border where a vignetted backlight slopes.

    When fewer than 4 (degree + 1)^2 grid pixels are background, the closing itself, resized to
    the image, is returned instead of the fit.

    Parameters
    ----------
    image : array_like (H, W)
        The image, any numeric type (rows v, columns u).
    kernel_px : int, optional
        Side of the closing's kernel, px; must exceed the widest silhouette.  Default 31.
    degree : int, optional
        Degree of the polynomial in u and v.  Default 2.
    step_px : int, optional
        Grid spacing of the pixels used in the fit, px.  Default 4.

    Returns
    -------
    ndarray (H, W) of float32
        Background in the image's units.

    Examples
    --------
    A vignetted backlight (a quadratic fall-off) behind a 10 px wide dark pin:

    >>> import numpy as np
    >>> from pipeline.edges import estimate_background
    >>> v, u = np.mgrid[0:60, 0:80]
    >>> backlight = 200.0 - 0.01 * ((u - 40) ** 2 + (v - 30) ** 2)
    >>> image = np.where((u >= 30) & (u < 40), 20.0, backlight)
    >>> background = estimate_background(image)
    >>> background.shape, background.dtype
    ((60, 80), dtype('float32'))
    >>> bool(np.abs(background - backlight).max() < 0.01)
    True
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

    (image - black_level) / (background - black_level), the denominator at least 1e-6.

    Parameters
    ----------
    image : array_like (H, W)
        Digital numbers.
    black_level : float, optional
        Digital number of no light (the sensor's offset).  Default 0.
    background : array_like (H, W) or float, optional
        Background in digital numbers (array or scalar); estimated from the image by
        :func:`estimate_background` when None (default).
    kernel_px : int, optional
        Kernel of :func:`estimate_background`, px.  Default 31.

    Returns
    -------
    ndarray (H, W) of float32
        The normalised image (dimensionless).

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.edges import normalise
    >>> image = np.full((4, 6), 200, np.uint8)
    >>> image[:, 2:4] = 20
    >>> np.round(normalise(image, black_level=20, background=200.0)[0], 6) + 0.0
    array([1., 1., 0., 0., 1., 1.], dtype=float32)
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

    A crossing between samples ``left`` and ``left + 1`` is kept when its window (w samples
    before ``left``, w + 1 after it, w = ``options.half_window_px``) lies inside the profile and
    no other crossing of the same profile lies within w + 1 samples of it: the window's end
    samples, from which the operators take the two levels, must lie on the plateaus.

    Parameters
    ----------
    profiles : array_like (P, L) or (L,)
        Normalised profiles (background about 1, pin about 0), one per row.
    options : EdgeOptions, optional
        ``level`` and ``half_window_px`` are used here.

    Returns
    -------
    profile : ndarray (n,) of int
        Profile index.
    left : ndarray (n,) of int
        Sample index just before the crossing.
    polarity : ndarray (n,) of int
        -1 bright to dark, +1 dark to bright.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.edges import identify
    >>> x = np.arange(40)
    >>> profile = 1.0 - (np.clip(x + 1 - 12.3, 0, 1) - np.clip(x + 1 - 27.6, 0, 1))
    >>> identify(profile)
    (array([0, 0]), array([11, 27]), array([-1,  1]))
    """
    prof = np.atleast_2d(np.asarray(profiles, dtype=np.float64))
    above = prof >= options.level
    change = above[:, 1:] != above[:, :-1]
    rows, left = np.divmod(change.reshape(-1).nonzero()[0], change.shape[1])  # np.nonzero's order, 2-D is slow
    polarity = np.where(above.reshape(-1)[rows * prof.shape[1] + left + 1], 1, -1)
    w = options.half_window_px
    keep = (left >= w) & (left + w + 1 < prof.shape[1])  # the window inside the profile
    # the levels come from the window's two end samples, which must lie on the plateau between the
    # two crossings: a neighbour closer than w + 2 samples would bias them (and the edge) toward it
    crowded = (rows[1:] == rows[:-1]) & (left[1:] - left[:-1] <= w + 1)  # crossing i and i + 1
    keep[:-1] &= ~crowded
    keep[1:] &= ~crowded
    return rows[keep], left[keep], polarity[keep]


def refine(profiles: np.ndarray, identified, options: EdgeOptions = EdgeOptions()) -> ProfileEdges:
    """Sub-pixel position of each identified edge with the chosen operator.

    The operators (``moment``, ``area``, ``crossing``) are described in the module docstring;
    each works on the window of 2w + 2 samples around the crossing, its two levels the means of
    the window's first and last min(2, w) samples.  Edges whose contrast is below
    ``options.min_contrast`` are dropped.

    Parameters
    ----------
    profiles : array_like (P, L) or (L,)
        The normalised profiles :func:`identify` was given.
    identified : tuple of ndarray
        ``(profile, left, polarity)`` from :func:`identify`.
    options : EdgeOptions, optional
        ``operator``, ``half_window_px`` and ``min_contrast`` are used here.

    Returns
    -------
    ProfileEdges
        Positions in continuous px along the profile (sample i centred at i + 0.5).

    Examples
    --------
    A dark band from 12.3 px to 27.6 px, imaged by area-integrating samples: the ``area``
    operator is exact, the others carry a phase bias:

    >>> import numpy as np
    >>> from pipeline.edges import EdgeOptions, identify, refine
    >>> x = np.arange(40)
    >>> profile = 1.0 - (np.clip(x + 1 - 12.3, 0, 1) - np.clip(x + 1 - 27.6, 0, 1))
    >>> found = identify(profile)
    >>> np.round(refine(profile, found).position_px, 9)
    array([12.3, 27.6])
    >>> np.round(refine(profile, found, EdgeOptions(operator="crossing")).position_px, 3)
    array([12.214, 27.667])
    """
    prof = np.atleast_2d(np.asarray(profiles, dtype=np.float64))
    rows, left, polarity = identified
    w = options.half_window_px
    start = left - w  # first sample of the window
    # (n, 2w + 2), indexed on the flat profiles: 2-D fancy indexing is several times slower
    window = prof.reshape(-1)[(rows * prof.shape[1] + start)[:, None] + np.arange(2 * w + 2)]
    n = window.shape[1]
    if w >= 2:  # the means of the end pairs (as the sum of a length-2 axis adds them)
        first = (window[:, 0] + window[:, 1]) / 2
        last = (window[:, -2] + window[:, -1]) / 2
    else:
        first, last = window[:, 0], window[:, -1]
    bright = np.maximum(first, last)
    dark = np.minimum(first, last)
    contrast = bright - dark
    falling = polarity < 0
    if options.operator == "area":
        frac = np.minimum(np.maximum((window - dark[:, None]) / np.maximum(contrast, 1e-12)[:, None], -0.5), 1.5)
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
    """:func:`identify` then :func:`refine`: sub-pixel edges on a stack of profiles.

    Parameters
    ----------
    profiles : array_like (P, L) or (L,)
        Normalised profiles (background about 1, pin about 0), one per row.
    options : EdgeOptions, optional
        Operator, window, level and contrast threshold.

    Returns
    -------
    ProfileEdges
        The edges of every profile, in profile order, then along each profile.

    Examples
    --------
    A dark band from 12.3 px to 27.6 px, and the same profile reversed:

    >>> import numpy as np
    >>> from pipeline.edges import profile_edges
    >>> x = np.arange(40)
    >>> profile = 1.0 - (np.clip(x + 1 - 12.3, 0, 1) - np.clip(x + 1 - 27.6, 0, 1))
    >>> edges = profile_edges(np.stack((profile, profile[::-1])))
    >>> edges.profile, edges.polarity
    (array([0, 0, 1, 1]), array([-1,  1, -1,  1]))
    >>> np.round(edges.position_px, 9)
    array([12.3, 27.6, 12.4, 27.7])
    """
    prof = np.atleast_2d(np.asarray(profiles, dtype=np.float64))  # converted once for both stages
    return refine(prof, identify(prof, options), options)


def sample_line(normalised: np.ndarray, start_uv, end_uv, step_px: float = 1.0):
    """Bilinear samples of the image along a segment, for edges on a line that is not a row.

    The segment is cut into L = max(int(length / step_px), 2) equal steps (so the actual step is
    length / L, about ``step_px``); outside the image the border pixels are repeated.

    Parameters
    ----------
    normalised : array_like (H, W)
        Normalised image (background about 1, pin about 0).
    start_uv, end_uv : array_like (2,)
        Segment ends (u, v), px, continuous pixel coordinates (pixel centres at i + 0.5).
    step_px : float, optional
        Spacing of the samples, px.  Default 1.

    Returns
    -------
    profile : ndarray (L,) of float
        Samples, sample i centred at start + (i + 0.5) step along the segment.
    points : ndarray (2, L)
        Their (u, v) positions, px.

    Raises
    ------
    ValueError
        If the ends coincide or are not finite.

    Examples
    --------
    Along a row the samples fall on the pixel centres, so the profile is the row itself:

    >>> import numpy as np
    >>> from pipeline.edges import sample_line
    >>> image = np.tile(np.linspace(0.0, 1.0, 5), (3, 1))
    >>> profile, points = sample_line(image, (0.0, 1.5), (5.0, 1.5))
    >>> np.round(profile, 6) + 0.0
    array([0.  , 0.25, 0.5 , 0.75, 1.  ])
    >>> points
    array([[0.5, 1.5, 2.5, 3.5, 4.5],
           [1.5, 1.5, 1.5, 1.5, 1.5]])
    >>> sample_line(image, (1.0, 1.0), (1.0, 1.0))
    Traceback (most recent call last):
        ...
    ValueError: sample_line needs two distinct finite ends, got [1.0, 1.0] and [1.0, 1.0]
    """
    start = np.asarray(start_uv, float)
    end = np.asarray(end_uv, float)
    delta = end - start
    length = float(np.hypot(delta[0], delta[1]))
    if not (math.isfinite(length) and length > 0):  # a point or non-finite ends: no direction to sample along
        raise ValueError(f"sample_line needs two distinct finite ends, got {start.tolist()} and {end.tolist()}")
    n = max(int(length / step_px), 2)
    t = (np.arange(n) + 0.5) * (length / n)
    direction = delta / length
    pts = start[:, None] + direction[:, None] * t[None, :]
    # cv2.remap indexes pixel centres at integers: shift continuous coordinates by 0.5
    maps = (pts - 0.5).astype(np.float32)
    profile = cv2.remap(
        np.asarray(normalised, np.float32), maps[:1], maps[1:], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )[0]
    return profile.astype(np.float64), pts
