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

    Parameters
    ----------
    image : (H, W) linear image, background ~ 1, pin ~ 0
    dark_level : a pixel at or below this value is covered by a pin (a gap narrower than about
        dark_level px between two silhouettes is not seen)

    Returns
    -------
    cores, dark : (H,) int arrays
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
    image : (H, W) linear image of the pins (background ~ 1, pin ~ 0)
    n_pins : how many pins the part has (from its model)
    dark_level : see :func:`dark_cores_per_row`
    full_width_fraction : rows with at least this share of the most dark pixels in any row are
        the rows where all pins are at full width

    Returns
    -------
    bool, the median core count over those rows is below n_pins
    """
    cores, dark = dark_cores_per_row(image, dark_level)
    if dark.max() == 0:
        raise ValueError("no pin in the image: no pixel at or below the dark level")
    band = dark >= full_width_fraction * dark.max()
    return bool(np.median(cores[band]) < n_pins)
