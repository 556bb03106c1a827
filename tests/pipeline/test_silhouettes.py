"""Touching silhouettes from the dark cores of each row, on images drawn by hand."""

import numpy as np
import pytest

from pipeline.silhouettes import dark_cores_per_row, silhouettes_touch


def _two_pins(gap_value=1.0, left_at=2):
    """Two pins 3 px wide, 2 px apart, in a 10-column image; the left one reaches a row lower."""
    image = np.ones((6, 10))
    image[:5, left_at : left_at + 3] = 0.0
    image[:4, left_at + 5 : left_at + 8] = 0.0
    image[:4, left_at + 3 : left_at + 5] = gap_value
    return image


def test_cores_and_dark_pixels_by_hand():
    cores, dark = dark_cores_per_row(_two_pins())
    assert cores.tolist() == [2, 2, 2, 2, 1, 0] and dark.tolist() == [6, 6, 6, 6, 3, 0]


def test_a_core_on_the_left_border_is_counted():
    cores, dark = dark_cores_per_row(_two_pins(left_at=0))
    assert cores.tolist() == [2, 2, 2, 2, 1, 0] and dark.tolist() == [6, 6, 6, 6, 3, 0]
    # a pin cut to one column by the border, the next column light
    cores, dark = dark_cores_per_row(np.array([[0.0, 1.0, 1.0, 0.0, 0.0], [0.0, 1.0, 1.0, 1.0, 1.0]]))
    assert cores.tolist() == [2, 1] and dark.tolist() == [3, 1]


def test_the_dark_level_is_inclusive_and_is_the_callers():
    # a gap of value 0.05 is at the default level: dark, so the cores merge
    assert dark_cores_per_row(_two_pins(gap_value=0.05))[0].tolist() == [1, 1, 1, 1, 1, 0]
    assert silhouettes_touch(_two_pins(gap_value=0.05), 2)
    # at 0.2 the gap is light for the default level and dark for a level of 0.25
    assert not silhouettes_touch(_two_pins(gap_value=0.2), 2)
    assert silhouettes_touch(_two_pins(gap_value=0.2), 2, dark_level=0.25)
    assert dark_cores_per_row(_two_pins(gap_value=0.2), dark_level=0.25)[0].tolist() == [1, 1, 1, 1, 1, 0]


def test_only_the_full_width_rows_decide():
    # rows 0-3 show both pins (6 dark px, 2 cores each); four rows below show the left pin only (3 px,
    # 1 core): they are full-width rows only for a share of at most 3 / 6, and then the median of
    # [2, 2, 2, 2, 1, 1, 1, 1] is 1.5, below the 2 pins
    image = np.vstack((_two_pins()[:4], np.repeat(_two_pins()[4:5], 4, axis=0)))
    assert not silhouettes_touch(image, 2)
    assert not silhouettes_touch(image, 2, full_width_fraction=0.51)
    assert silhouettes_touch(image, 2, full_width_fraction=0.5)


def test_an_image_without_a_pin_is_refused():
    with pytest.raises(ValueError, match="no pin in the image"):
        silhouettes_touch(np.ones((4, 5)), 1)
    assert not silhouettes_touch(np.r_[np.ones((1, 5)), [[1, 0, 1, 1, 1]]], 1)  # one dark pixel is a pin
