"""Do pin silhouettes touch?  Read from one backlit image alone (background ~ 1, pin ~ 0).

Vertical pins image as vertical dark bands.  In a row, each pin leaves a *core* of pixels it
covers completely (value <= ``dark_level``); two pins whose silhouettes are apart by a gap leave
at least one pixel between their cores that sees some background, so the row shows one core per
pin.  Touching or overlapping silhouettes merge into one core.  The rows used are those where
every pin shows its full width -- the rows with (nearly) the most dark pixels -- so rows below
some pin's tip, or across a chamfer, do not decide.  The image must show the pins only (a crop
between line L and the tips), not the part's body.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "dark_cores_per_row",
    "silhouettes_touch",
]


def dark_cores_per_row(image: np.ndarray, dark_level: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Number of dark cores and of dark pixels in each row.

    A core is a run of consecutive pixels of a row at or below ``dark_level``.

    Parameters
    ----------
    image : array_like (H, W)
        Linear image, background ~ 1, pin ~ 0 (rows v, columns u).
    dark_level : float, optional
        A pixel at or below this value is covered by a pin (a gap narrower than about
        dark_level px between two silhouettes is not seen).  Default 0.05.

    Returns
    -------
    cores : ndarray (H,) of int
        Number of dark cores in each row.
    dark : ndarray (H,) of int
        Number of dark pixels in each row, px.

    Examples
    --------
    Two pins, 3 px wide and 2 px apart; the left one reaches a row lower:

    >>> import numpy as np
    >>> from pipeline.silhouettes import dark_cores_per_row
    >>> image = np.ones((6, 12))
    >>> image[:5, 2:5] = 0.0
    >>> image[:4, 7:10] = 0.0
    >>> cores, dark = dark_cores_per_row(image)
    >>> cores
    array([2, 2, 2, 2, 1, 0])
    >>> dark
    array([6, 6, 6, 6, 3, 0])
    """
    dark = np.asarray(image, float) <= dark_level
    starts = dark[:, 1:] & ~dark[:, :-1]
    return starts.sum(axis=1) + dark[:, 0], dark.sum(axis=1)


def silhouettes_touch(
    image: np.ndarray, n_pins: int, dark_level: float = 0.05, full_width_fraction: float = 0.97
) -> bool:
    """True when fewer than ``n_pins`` separate silhouettes show where every pin is full width.

    Parameters
    ----------
    image : array_like (H, W)
        Linear image of the pins (background ~ 1, pin ~ 0), a crop between line L and the tips.
    n_pins : int
        How many pins the part has (from its model).
    dark_level : float, optional
        See :func:`dark_cores_per_row`.  Default 0.05.
    full_width_fraction : float, optional
        Rows with at least this share of the most dark pixels in any row are the rows where all
        pins are at full width.  Default 0.97.

    Returns
    -------
    bool
        Whether the median core count over those rows is below ``n_pins``.

    Raises
    ------
    ValueError
        If no pixel of the image is at or below ``dark_level`` (no pin in the image).

    Examples
    --------
    Two pins 2 px apart are separate; filling the gap with pixels darker than the dark level
    (0.02 <= 0.05) merges their cores, as touching silhouettes do:

    >>> import numpy as np
    >>> from pipeline.silhouettes import silhouettes_touch
    >>> image = np.ones((6, 12))
    >>> image[:5, 2:5] = 0.0
    >>> image[:4, 7:10] = 0.0
    >>> silhouettes_touch(image, n_pins=2)
    False
    >>> image[:4, 5:7] = 0.02
    >>> silhouettes_touch(image, n_pins=2)
    True
    >>> silhouettes_touch(np.ones((6, 12)), n_pins=2)
    Traceback (most recent call last):
        ...
    ValueError: no pin in the image: no pixel at or below the dark level
    """
    cores, dark = dark_cores_per_row(image, dark_level)
    if dark.max() == 0:
        raise ValueError("no pin in the image: no pixel at or below the dark level")
    band = dark >= full_width_fraction * dark.max()
    return bool(np.median(cores[band]) < n_pins)
