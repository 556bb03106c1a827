"""Feature-extraction behaviours that mutation testing found unpinned (docs/mutation.md, sample of 80)."""

import numpy as np
import pytest

from pipeline.camera import Calibration
from pipeline.features import (
    FeatureOptions,
    PartModel,
    _nanmean_rows,
    axis_lean,
    edges_on_line_L,
    extract_view,
    line_L,
)

MODEL = PartModel(np.array([[6.0, 8.0], [-4.5, 8.0]]), np.full(2, 0.6), -5.0, ("P1", "P2"))


def test_line_band_rows_zero_is_allowed_and_negative_refused():
    assert FeatureOptions(line_band_rows=0).line_band_rows == 0
    with pytest.raises(ValueError, match="line_band_rows"):
        FeatureOptions(line_band_rows=-1)


def test_nanmean_rows_ignores_the_nans():
    values = np.array([[1.0, np.nan, 3.0, np.nan], [np.nan, 2.0, np.nan, np.nan], [4.0, 5.0, 6.0, 9.0]])
    assert _nanmean_rows(values) == pytest.approx([2.0, 2.0, 6.0])


CAL = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)  # untilted: line L is the sensor row v = 480
ORIGIN = (300, 470)  # L at crop v = 10.0, between the crop's rows 9 and 10
SHAPE = (60, 400)
LEFT = 250.0 + 0.1 * (np.arange(SHAPE[0]) % 3)  # the bar's left side in each crop row, px: steps of 0.1
RIGHT = 262.4


def _bar_image():
    """A dark bar (0) on background 1, its left side at LEFT[row], box-filtered per row."""
    u = np.arange(SHAPE[1])
    cover = np.clip(np.minimum(RIGHT, u + 1) - np.maximum(LEFT[:, None], u), 0.0, 1.0)
    return 1.0 - cover


@pytest.mark.parametrize("band_rows", [1, 4])
def test_line_L_band_is_the_mean_over_the_rows_within_band_plus_a_half(band_rows):
    # the rows whose centres (r + 0.5) lie within band_rows + 1/2 of L (v = 10): r = 9 - band_rows
    # ... 10 + band_rows; the untilted axis does not lean, so each row's side counts as it is
    rows = np.arange(9 - band_rows, 11 + band_rows)
    points, polarity = edges_on_line_L(_bar_image(), CAL, ORIGIN, band_rows=band_rows)
    assert polarity.tolist() == [-1, 1]
    assert points[0] == pytest.approx([ORIGIN[0] + LEFT[rows].mean(), ORIGIN[0] + RIGHT], abs=1e-4)


def test_extract_view_measures_line_L_over_the_options_band():
    # extract_view works on a float32 copy of the image (as normalise returns it)
    options = FeatureOptions(line_band_rows=1)
    got = extract_view(_bar_image(), CAL, MODEL, 0.0, ORIGIN, options)
    points, _ = edges_on_line_L(_bar_image().astype(np.float32), CAL, ORIGIN, options.edge, band_rows=1)
    assert np.array_equal(got.edges_L_uv, points)


@pytest.mark.parametrize("y0", [480, 480 - SHAPE[0]])
def test_line_L_on_the_crop_s_top_or_bottom_edge_is_inside(y0):
    # L (v = 480) exactly on the first row's top or the last row's bottom: still in the crop
    points, _ = edges_on_line_L(_bar_image(), CAL, (ORIGIN[0], y0), band_rows=0)
    assert points.shape == (2, 2)


def test_line_L_band_carries_a_leaning_side_to_L():
    # a tilted axis: L slopes and an axis-parallel side leans; a straight dark bar whose left
    # side runs along the lean through (U_STAR, L) gives that crossing from every band row
    cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (np.deg2rad(3.0), np.deg2rad(-2.0)))
    v0, slope = line_L(cal)
    u_star = 560.3
    v_star = v0 + slope * (u_star - 640.0)
    lean = float(axis_lean(cal, np.array([[u_star, v_star]]))[0])
    assert abs(lean) > 0.01 and abs(slope) > 0.01  # both effects present: the test can fail
    x0, y0 = 300, int(v_star) - 10
    rows_v = y0 + np.arange(SHAPE[0]) + 0.5
    left = u_star + lean * (rows_v - v_star) - x0  # the side in each row, crop px
    u = np.arange(SHAPE[1])
    image = 1.0 - np.clip(np.minimum(left[:, None] + 12.0, u + 1) - np.maximum(left[:, None], u), 0.0, 1.0)
    points, polarity = edges_on_line_L(image, cal, (x0, y0), band_rows=4)
    assert points[0, polarity == -1] == pytest.approx([u_star], abs=2e-3)
