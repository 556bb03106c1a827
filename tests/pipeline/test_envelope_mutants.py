"""Envelope behaviours that mutation testing found unpinned (docs/mutation.md, sample of 80)."""

import numpy as np
import pytest

from pipeline.camera import Calibration
from pipeline.envelope import (
    Correction,
    Layout,
    LineEdges,
    _area,
    _clip,
    correction_eq18,
    raster_mask,
    search_box,
    view_wedges,
)


def test_area_of_each_padded_polygon():
    # a 2 x 3 rectangle (6 mm^2) and a right triangle with legs 4 and 1 (2 mm^2), the triangle
    # padded to four vertices by repeating its first one
    rectangle = [[0.0, 0.0], [2.0, 0.0], [2.0, 3.0], [0.0, 3.0]]
    triangle = [[1.0, 1.0], [5.0, 1.0], [1.0, 2.0], [1.0, 1.0]]
    assert np.allclose(_area(np.array([rectangle, triangle])), [6.0, 2.0])


def test_search_box_grows_the_prior_layout_by_margin_and_radius():
    # pins at x = +-3 mm, z = 8 mm, diameters 0.6 and 1.0 mm: the largest radius 0.5 mm plus
    # the 1.5 mm margin is added on every side of the pins' centres
    layout = Layout(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.array([0.6, 1.0]))
    box = search_box(layout, Correction(0.0, 0.0, 0.0), 1.5)
    assert np.allclose(box, [-5.0, 5.0, 6.0, 10.0])


def _view():
    cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    # two silhouettes (falling then rising edge) and a fifth, falling edge without a partner
    edges = LineEdges(np.array([[600.0, 620.0, 700.0, 720.0, 800.0], [480.0] * 5]), np.array([-1, 1, -1, 1, -1]))
    return view_wedges(cal, edges, 0.0)


def test_view_wedges_counts_the_one_unpaired_edge():
    assert _view().unpaired == 1


def test_points_far_out_on_either_side_of_the_axis_are_in_no_wedge():
    # on the optical axis (slope 0, between the wedges) and far out: one of the two lies behind
    # the optical centre (121 mm from the axis); neither is inside a wedge
    assert _view().wedge_of(np.array([[0.0, 500.0], [0.0, -500.0]])).tolist() == [-1, -1]


def test_clipping_through_a_vertex_adds_no_vertex():
    # the square [0, 2]^2 cut by x + z <= 2, the diagonal through two of its corners: the
    # triangle (0, 0), (2, 0), (0, 2), each corner once
    square = np.array([[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]])
    clipped, counts = _clip(square, np.array([4]), np.array([[1.0, 1.0]]), np.array([2.0]))
    assert counts.tolist() == [3]
    assert sorted(map(tuple, clipped[0, :3].tolist())) == [(0.0, 0.0), (0.0, 2.0), (2.0, 0.0)]


def test_eq18_recovers_a_known_pose_of_a_layout_with_a_diagonal_far_pair():
    # the farthest pair (pins 1 and 2) differs in x and in z; the pose is recovered whatever
    # the layout's own direction
    nominal = np.array([[1.0, 0.5], [-4.0, -2.0], [3.0, 4.0], [0.0, 1.0]])
    pose = Correction(-0.04, 0.07, -0.015)
    fitted = correction_eq18(nominal, pose.apply(nominal), np.ones(4, bool))
    assert fitted.pins == (1, 2)
    assert [fitted.offset_x_mm, fitted.offset_z_mm, fitted.rotation_rad] == pytest.approx(
        [-0.04, 0.07, -0.015], abs=1e-12
    )


def test_raster_cells_are_centred_in_the_box():
    # a 1 x 0.5 mm box at 0.25 mm: 4 x 2 cells, centres a half cell in from the box's corner
    mask, xs, zs = raster_mask([], (0.0, 1.0, 2.0, 2.5), 0.25)
    assert xs == pytest.approx([0.125, 0.375, 0.625, 0.875])
    assert zs == pytest.approx([2.125, 2.375])
    assert mask.shape == (2, 4) and mask.all()
