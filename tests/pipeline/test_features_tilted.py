"""Tip features of pins on a tilted axis, from exact area-coverage images of the pin cylinders.

With the axis leaned in the image (beta), a pin's silhouette slants; the tip's u comes from the
mid-line of a band of rows above the tip, carried down along the axis's image to the tip row
(:func:`pipeline.features.axis_lean`).  Each image here is ray-cast from the pin solids (finite
cylinders along the axis), so the expected tip is the projection of the end face's centre and
nothing of the feature code is reused.
"""

import numpy as np
import pytest

from pipeline.camera import Calibration, project
from pipeline.features import PartModel, extract_view

F_MM, PITCH_MM, LZ_MM = 16.0, 0.0048, 121.0
CENTRE_PX = (640.0, 480.0)
RADIUS_MM, TIP_Y_MM, TOP_Y_MM = 0.3, -5.0, 4.0
ORIGIN_PX, SHAPE_PX = (540, 440), (240, 200)  # crop (x0, y0) and (H, W)
SUB_ROWS = 24  # midpoint rule over each pixel's height; exact coverage along each sub-row


def _tilt(alpha, beta):
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    return np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]]) @ np.array([[cb, -sb, 0], [sb, cb, 0], [0, 0, 1]])


def _project(t, points_mm):
    f = F_MM / PITCH_MM
    p_c = (points_mm + [0.0, 0.0, LZ_MM]) @ t.T
    return np.stack((CENTRE_PX[0] + f * p_c[:, 0] / p_c[:, 2], CENTRE_PX[1] - f * p_c[:, 1] / p_c[:, 2]), -1)


def _hits(t, u, v, centre_xz):
    """Whether the ray through (u, v) px meets the pin: the solid cylinder of RADIUS_MM about the line
    x, z = centre_xz along frame R's Y, from TIP_Y_MM up to TOP_Y_MM."""
    f = F_MM / PITCH_MM
    u, v = np.broadcast_arrays(u, v)
    d_c = np.stack(((u - CENTRE_PX[0]) / f, -(v - CENTRE_PX[1]) / f, np.ones(u.shape)), -1)
    d = d_c @ t  # frame R direction, T^T d_C
    ox, oz = -centre_xz[0], -LZ_MM - centre_xz[1]  # the optical centre relative to the pin axis, in xz
    a = d[..., 0] ** 2 + d[..., 2] ** 2
    b = ox * d[..., 0] + oz * d[..., 2]
    disc = b**2 - a * (ox**2 + oz**2 - RADIUS_MM**2)
    root = np.sqrt(np.maximum(disc, 0.0))
    y1, y2 = (-b - root) / a * d[..., 1], (-b + root) / a * d[..., 1]  # y where the ray enters / leaves
    return (disc >= 0) & (np.maximum(y1, y2) >= TIP_Y_MM) & (np.minimum(y1, y2) <= TOP_Y_MM)


def _render(t, pins_xz):
    """Normalised image (background 1, pin 0) of the crop: per sub-row the exact u-interval of each
    pin's silhouette (a convex solid meets each plane through the optical centre in one interval), by
    bisection from a 1/8 px grid."""
    h, w = SHAPE_PX
    x0, y0 = ORIGIN_PX
    v = y0 + (np.arange(h * SUB_ROWS) + 0.5) / SUB_ROWS
    dark = np.zeros((h * SUB_ROWS, w))
    cols = x0 + np.arange(w)
    for xz in pins_xz:
        # the silhouette lies within a few px of the image of the pin's axis
        ends = _project(t, np.array([[xz[0], TIP_Y_MM, xz[1]], [xz[0], TOP_Y_MM, xz[1]]]))[:, 0]
        grid = np.arange(np.floor(ends.min()) - 8, np.ceil(ends.max()) + 8, 0.125)
        hit = _hits(t, grid[None, :], v[:, None], xz)
        rows = np.nonzero(hit.any(axis=1))[0]
        first = np.argmax(hit[rows], axis=1)
        last = hit.shape[1] - 1 - np.argmax(hit[rows, ::-1], axis=1)
        edges = []
        for inside, outside in ((grid[first], grid[first] - 0.125), (grid[last], grid[last] + 0.125)):
            for _ in range(24):
                mid = (inside + outside) / 2
                is_hit = _hits(t, mid, v[rows], xz)
                inside, outside = np.where(is_hit, mid, inside), np.where(is_hit, outside, mid)
            edges.append((inside + outside) / 2)
        lo, hi = edges
        dark[rows] += np.clip(np.minimum(hi[:, None], cols + 1) - np.maximum(lo[:, None], cols), 0.0, 1.0)
    return 1.0 - np.clip(dark, 0.0, 1.0).reshape(h, SUB_ROWS, w).mean(axis=1)


def _features(tilt_deg, grip_offset_mm=(0.0, 0.0)):
    cal = Calibration(F_MM, PITCH_MM, CENTRE_PX, LZ_MM, tuple(np.deg2rad(tilt_deg)))
    nominal_xz = np.array([[3.0, 8.0], [-3.0, 8.0]])
    model = PartModel(nominal_xz, np.full(2, 2 * RADIUS_MM), TIP_Y_MM, ("P1", "P2"))
    pins_xz = nominal_xz + grip_offset_mm  # where the gripped part's pins are
    features = extract_view(_render(cal.rotation, pins_xz), cal, model, 0.0, origin_px=ORIGIN_PX)
    assert features.valid.all()
    tips = np.stack((pins_xz[:, 0], np.full(2, TIP_Y_MM), pins_xz[:, 1]), axis=1)
    return features.tips_uv - project(cal, tips)


@pytest.mark.parametrize("tilt_deg", [(0.0, 0.0), (0.3, -0.2), (-0.5, 0.5)])
def test_tip_features_on_a_slightly_tilted_axis_are_the_end_face_centres(tilt_deg):
    assert np.abs(_features(tilt_deg)).max() < 0.01


@pytest.mark.parametrize("tilt_deg", [(0.5, 3.0), (-0.4, -4.0)])
def test_tip_u_on_a_leaning_axis_is_carried_down_to_the_tip_row(tilt_deg):
    # the mid-line band sits ~10 rows above the tip, where a 3-4 deg lean moves it ~0.6 px sideways;
    # (v's rim correction is derived for a small tilt and is left out here)
    assert np.abs(_features(tilt_deg)[:, 0]).max() < 0.01


@pytest.mark.parametrize("grip_offset_mm", [(0.25, -0.4), (-0.3, 0.5)])
def test_tips_of_a_part_gripped_off_its_nominal_place_are_found(grip_offset_mm):
    # an offset of 0.25-0.3 mm moves the tips 6-8 px, about a pin's image width: the common shift
    # of the found tips from the prediction must be applied before the pins are assigned (u is
    # checked; v's rim correction uses the nominal depth and is off by up to 0.02 px here)
    assert np.abs(_features((0.3, -0.2), grip_offset_mm)[:, 0]).max() < 0.01
