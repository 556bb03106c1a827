"""Envelope method (paper 001, sections 3-4): rays, exact and raster envelopes, eq. 18, assignment."""

import numpy as np
import pytest

from pipeline.camera import Calibration, rotate_about_axis, rotate_xz
from pipeline.envelope import (
    Correction,
    Layout,
    LineEdges,
    back_projection_rays,
    chebyshev_centres,
    correction_eq18,
    estimate_envelope,
    exact_regions,
    rigid_fit,
    view_wedges,
)
from rig.core import load_component
from rig.evaluate import layout_of
from rig.harness import line_edges_from_truth
from rig.sim import Camera, GripPose, points_at_views, rig_calibration, tangent_points, tips_in_axis_frame


def _edges_of_circles(camera, centres_xz, radius, angles_rad):
    """Exact line-L edges of circles (pins) at each view, overlapping silhouettes merged."""

    class _Pin:  # the two fields line_edges_from_truth reads
        diameter_mm = 2 * radius

    class _Part:
        pins = [_Pin()] * len(centres_xz)

    pts = np.column_stack((centres_xz[:, 0], np.zeros(len(centres_xz)), centres_xz[:, 1]))
    return line_edges_from_truth(camera, _Part(), points_at_views(pts, angles_rad, np.zeros((len(angles_rad), 2))))


def _tilted(default_rig):
    from rig.core import AxisSpec

    rig = default_rig.model_copy(update={"axis": AxisSpec(tilt_deg=(0.3, -0.2))})
    return Camera.from_spec(rig), rig_calibration(rig)


def test_rays_pass_through_the_tangent_points(default_rig):
    camera, calibration = _tilted(default_rig)
    centre, radius, theta = np.array([1.2, -2.0]), 0.3, np.deg2rad(37.0)
    turned = rotate_about_axis([centre[0], 0.0, centre[1]], theta)[[0, 2]]
    touch = tangent_points(camera, turned, radius)  # as the fixed camera sees the turned part
    uv = camera.project(np.column_stack((touch[:, 0], [0.0, 0.0], touch[:, 1]))).T
    origin, directions, slopes = back_projection_rays(calibration, uv, theta)
    assert origin == pytest.approx(rotate_about_axis([0.0, 0.0, -121.0], -theta)[[0, 2]], abs=1e-12)
    # in frame R (the part at the first view) each ray passes through its tangent point, unturned
    touch_r = rotate_about_axis(np.column_stack((touch[:, 0], [0.0, 0.0], touch[:, 1])), -theta)[:, [0, 2]]
    for p, d in zip(touch_r, directions):
        v = p - origin
        assert abs(v[0] * d[1] - v[1] * d[0]) < 1e-9  # on the line
        # and the line is tangent to the circle: its distance from the centre is the radius
        w = centre - origin
        assert abs(abs(w[0] * d[1] - w[1] * d[0]) - radius) < 1e-9
    assert slopes[0] < slopes[1]  # left edge first, as along L
    # the wedge's normals point into it: the centre is on the inner side of both rays
    wedges = view_wedges(calibration, LineEdges(uv, np.array([-1, 1])), theta)
    for n in (wedges.normal_left[0], wedges.normal_right[0]):
        assert n @ (centre - origin) == pytest.approx(radius, abs=1e-9)
    assert wedges.wedge_of(centre) == 0 and wedges.wedge_of(centre + [2.0, 0.0]) == -1


@pytest.mark.parametrize("k", [5, 8])
def test_exact_and_raster_envelopes_find_a_known_circle(default_rig, k):
    camera, calibration = _tilted(default_rig)
    centre, radius = np.array([[0.4, -0.7]]), 0.3
    angles = np.deg2rad(np.arange(k) * 360.0 / k + 11.0)
    edges = _edges_of_circles(camera, centre, radius, angles)
    layout = Layout(np.zeros((1, 2)), np.array([2 * radius]))
    exact = estimate_envelope(calibration, edges, angles, layout, method="exact")
    # every ray touches the circle, so it is the circumscribed polygon's inscribed circle
    assert exact.status[0] == "ok"
    assert exact.centres_xz[0] == pytest.approx(centre[0], abs=1e-9)
    assert exact.radii[0] == pytest.approx(radius, abs=1e-9)
    assert exact.fit_centres_xz[0] == pytest.approx(centre[0], abs=1e-9)
    assert exact.fit_radii[0] == pytest.approx(radius, abs=1e-9)
    for h in (0.01, 0.004):
        raster = estimate_envelope(calibration, edges, angles, layout, method="raster", resolution_mm=h)
        # the peak cells lie within a cell of the true centre; the transform's distance is to the
        # nearest outside cell centre, 0 to h/sqrt(2) beyond the boundary, from a peak up to
        # h/sqrt(2) off the centre, less the h/2 the estimator subtracts: |error| <= (1 + sqrt 2) h / 2
        assert np.linalg.norm(raster.centres_xz[0] - centre[0]) <= h
        assert abs(raster.radii[0] - radius) <= (1 + np.sqrt(2)) / 2 * h


def test_exact_inscribed_circle_matches_a_linear_program_on_random_wedges():
    """Random wedges around a point in K views: the exact region's inscribed circle is the optimum
    of the linear program over the wedges' rays (built from the views' own normals and origins)."""
    from scipy.optimize import linprog

    calibration = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    fx, (cx, cy) = calibration.focal_length_px, calibration.principal_point_px
    rng = np.random.default_rng(3)
    for _ in range(20):
        k = int(rng.integers(3, 9))
        point = rng.uniform(-8.0, 8.0, 2)
        angles = 2 * np.pi * np.arange(k) / k + rng.uniform(-0.3, 0.3, k)
        angles -= angles[0]
        views = []
        for theta in angles:
            seen = rotate_xz(point, theta)  # the point as the fixed camera sees it
            u = cx + fx * seen[0] / (seen[1] + calibration.axis_distance_mm)
            uv = np.array([[u - rng.uniform(3.0, 80.0), u + rng.uniform(3.0, 80.0)], [cy, cy]])
            views.append(view_wedges(calibration, LineEdges(uv, np.array([-1, 1])), theta))
        assert all(v.wedge_of(point) == 0 for v in views)
        regions = exact_regions(views, (point[0] - 30, point[0] + 30, point[1] - 30, point[1] + 30))
        assert len(regions) == 1 and regions[0].wedges.tolist() == [0] * k
        centre, r = chebyshev_centres(views, regions)
        # the oracle: max r subject to n . (c - o) >= r for every ray's unit normal n into its wedge
        normals = np.concatenate([np.stack((v.normal_left[0], v.normal_right[0])) for v in views])
        origins = np.repeat([v.origin_xz for v in views], 2, axis=0)
        lp = linprog(
            [0.0, 0.0, -1.0],
            A_ub=np.column_stack((-normals, np.ones(len(normals)))),
            b_ub=-np.einsum("ij,ij->i", normals, origins),
            bounds=[(None, None)] * 2 + [(0, None)],
        )
        assert lp.status == 0
        assert r[0] == pytest.approx(lp.x[2], abs=1e-9)
        # and the circle found is inside every wedge
        assert np.all(np.einsum("ij,ij->i", normals, centre[0] - origins) >= r[0] - 1e-9)


def test_circle_fit_rejects_a_faulty_edge_the_inscribed_circle_follows(default_rig):
    camera, calibration = _tilted(default_rig)
    centre, radius = np.array([[0.4, -0.7]]), 0.3
    angles = np.deg2rad(np.arange(8) * 45.0 + 11.0)
    edges = _edges_of_circles(camera, centre, radius, angles)
    # one edge point one pixel inside the silhouette (a faulty edge): its ray cuts into the pin
    uv = edges[3].points_uv.copy()
    uv[0, 0] += 1.0
    edges[3] = LineEdges(uv, edges[3].polarity)
    res = estimate_envelope(calibration, edges, angles, Layout(np.zeros((1, 2)), np.array([2 * radius])))
    assert np.linalg.norm(res.centres_xz[0] - centre[0]) > 1e-3  # the binding ray moves the inscribed circle
    assert res.fit_centres_xz[0] == pytest.approx(centre[0], abs=1e-9)  # the 15 exact rays alone
    assert res.fit_radii[0] == pytest.approx(radius, abs=1e-9)


def test_eq18_on_constructed_centres():
    nominal = np.array([[-5.0, 1.0], [0.0, -1.0], [5.0, 1.0]])
    measured = np.array([[-4.0, 2.0], [0.7, 0.1], [6.0, 3.0]])
    c = correction_eq18(nominal, measured, np.ones(3, bool))
    # pins 0 and 2 are farthest apart: x_bar = 1, z_bar = 2.5, theta = atan(1 / 10) from +x toward +z
    assert set(c.pins) == {0, 2}
    assert c.rotation_rad == pytest.approx(-np.arctan(0.1), abs=1e-12)  # Rot turns directions by -rho
    assert c.apply(np.array([[0.0, 1.0]]))[0] == pytest.approx([1.0, 2.5], abs=1e-12)  # nominal midpoint
    # a known rigid motion of a DP15-like layout is recovered by both
    layout = load_component("dp15").layout_xz_mm
    truth = Correction(0.31, -0.22, np.deg2rad(0.7))
    moved = truth.apply(layout)
    for est in (correction_eq18(layout, moved, np.ones(len(layout), bool)), rigid_fit(layout, moved)):
        assert (est.offset_x_mm, est.offset_z_mm, est.rotation_rad) == pytest.approx(
            (truth.offset_x_mm, truth.offset_z_mm, truth.rotation_rad), abs=1e-12
        )
    # eq. 18 uses only the two farthest usable pins: unusable ones are skipped
    usable = np.ones(len(layout), bool)
    usable[[0, 7]] = False
    assert set(correction_eq18(layout, moved, usable).pins) != {0, 7}


@pytest.mark.parametrize("method", ["exact", "raster"])
def test_dp15_with_ghosts_is_assigned_by_layout_not_size(default_rig, method):
    from rig.sim import plan_angles

    component = load_component("dp15")
    camera, calibration = Camera.from_spec(default_rig), rig_calibration(default_rig)
    grip = GripPose(0.8, -0.6, np.deg2rad(1.0))
    tips = tips_in_axis_frame(component, grip, 0.0)
    angles = np.deg2rad(plan_angles(component, default_rig, 8))
    edges = line_edges_from_truth(camera, component, points_at_views(tips, angles, np.zeros((8, 2))))
    res = estimate_envelope(calibration, edges, angles, layout_of(component), method=method, resolution_mm=0.004)
    assert len(res.regions) > len(component.pins)  # ghosts are there
    assert (res.status == "ok").all()
    tol = 1e-9 if method == "exact" else 0.004
    assert np.abs(res.centres_xz - tips[:, [0, 2]]).max() <= tol
    # the circle fit keeps only each pin's own rays (merged silhouettes' outer rays belong to others)
    assert np.abs(res.fit_centres_xz - tips[:, [0, 2]]).max() <= (1e-9 if method == "exact" else 1e-6)
    for corr in (res.correction_rigid, res.correction_eq18):
        assert (corr.offset_x_mm, corr.offset_z_mm) == pytest.approx((0.8, -0.6), abs=max(tol, 1e-9) * 2)
        assert corr.rotation_rad == pytest.approx(grip.rotation_rad, abs=max(tol, 1e-9) / 5)


@pytest.mark.parametrize("method", ["exact", "raster"])
def test_pins_too_close_are_reported_merged_not_misassigned(default_rig, method):
    camera, calibration = Camera.from_spec(default_rig), rig_calibration(default_rig)
    # two pins 0.01 mm apart along x overlap in every view not within ~11 deg of face-on; a third is clear
    centres = np.array([[-0.305, 0.0], [0.305, 0.0], [0.0, 3.0]])
    angles = np.deg2rad([30.0, 60.0, 90.0, 120.0, 150.0, 210.0, 240.0, 270.0, 300.0, 330.0])
    edges = _edges_of_circles(camera, centres, 0.3, angles)
    assert min(len(e.polarity) for e in edges) < 6  # the pair's silhouettes do merge
    res = estimate_envelope(
        calibration, edges, angles, Layout(centres, np.full(3, 0.6)), method=method, resolution_mm=0.004
    )
    assert list(res.status) == ["merged", "merged", "ok"]
    assert (res.region_of_pin[:2] == -1).all() and np.isnan(res.centres_xz[:2]).all()
    assert np.linalg.norm(res.centres_xz[2] - centres[2]) <= (1e-9 if method == "exact" else 0.004)


@pytest.mark.parametrize("method", ["exact", "raster"])
def test_a_split_region_is_reported(default_rig, method):
    camera, calibration = Camera.from_spec(default_rig), rig_calibration(default_rig)
    centres = np.array([[0.0, 0.0], [2.0, 1.0]])
    angles = np.deg2rad(np.arange(8) * 45.0 + 5.0)
    edges = _edges_of_circles(camera, centres, 0.3, angles)
    # a false bright gap in the middle of the first pin's silhouette in one view cuts its wedge in two
    view = edges[2]
    u = view.points_uv
    seen = rotate_about_axis(np.array([[centres[0, 0], 0.0, centres[0, 1]]]), angles[2])
    first = int(np.argmin(np.abs((u[0, 0::2] + u[0, 1::2]) / 2 - camera.project(seen)[0, 0])))
    mid = (u[:, 2 * first] + u[:, 2 * first + 1]) / 2
    gap = np.column_stack((mid - [0.3, 0.0], mid + [0.3, 0.0]))
    edges[2] = LineEdges(np.column_stack((u, gap)), np.concatenate((view.polarity, [1, -1])))
    res = estimate_envelope(
        calibration, edges, angles, Layout(centres, np.full(2, 0.6)), method=method, resolution_mm=0.004
    )
    assert list(res.status) == ["split", "ok"]
    assert np.isnan(res.centres_xz[0]).all()


def _clip_one(polygon, a, b):
    """Sutherland-Hodgman of one polygon by {p : a . p <= b}, one vertex at a time (the reference)."""
    out = []
    for i, p in enumerate(polygon):
        q = polygon[(i + 1) % len(polygon)]
        gp, gq = a @ p - b, a @ q - b
        if gp <= 0:
            out.append(p)
        if (gp < 0 < gq) or (gq < 0 < gp):
            out.append(p + gp / (gp - gq) * (q - p))
    return np.array(out).reshape(-1, 2)


def test_batched_clipping_matches_one_polygon_at_a_time():
    from pipeline.envelope import _clip, _pad

    rng = np.random.default_rng(3)
    polygons = []
    for _ in range(40):  # random convex polygons of 3 to 9 vertices
        t = np.sort(rng.uniform(0, 2 * np.pi, rng.integers(3, 10)))
        polygons.append(rng.normal(0, 1, 2) + rng.uniform(0.5, 2) * np.column_stack((np.cos(t), np.sin(t))))
    normal = rng.normal(size=(40, 2))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    offset = rng.normal(0, 1, 40)
    padded, counts = _pad(polygons)
    clipped, new_counts = _clip(padded, counts, normal, offset)
    for k, polygon in enumerate(polygons):
        expected = _clip_one(polygon, normal[k], offset[k])
        assert new_counts[k] == len(expected)
        np.testing.assert_allclose(clipped[k, : new_counts[k]], expected, rtol=0, atol=1e-12)
        if new_counts[k]:  # padding repeats the first vertex
            assert (clipped[k, new_counts[k] :] == clipped[k, 0]).all()


def test_pruned_polygon_distances_agree_with_all_pairs_within_reach():
    from pipeline.envelope import _pad, _polygon_distances

    rng = np.random.default_rng(4)
    polygons = []
    for _ in range(30):
        t = np.sort(rng.uniform(0, 2 * np.pi, 6))
        polygons.append(rng.uniform(-5, 5, 2) + 0.3 * np.column_stack((np.cos(t), np.sin(t))))
    points = rng.uniform(-5, 5, (25, 2))
    reach = np.full(25, 0.8)
    got = _polygon_distances(points, _pad(polygons)[0], reach)
    for i, p in enumerate(points):
        for j, poly in enumerate(polygons):
            # the distance to a convex polygon, computed here from its edges (0 inside)
            e0, e1 = poly, np.roll(poly, -1, axis=0)
            t = np.clip(np.sum((p - e0) * (e1 - e0), 1) / np.sum((e1 - e0) ** 2, 1), 0, 1)
            d = np.min(np.linalg.norm(p - (e0 + t[:, None] * (e1 - e0)), axis=1))
            cross = (e1 - e0)[:, 0] * (p - e0)[:, 1] - (e1 - e0)[:, 1] * (p - e0)[:, 0]
            d = 0.0 if (cross >= 0).all() or (cross <= 0).all() else d
            if d <= reach[i]:
                assert got[i, j] == pytest.approx(d, abs=1e-12)
            else:
                assert got[i, j] > reach[i]


def _edges_of_squares(cal, centres_xz, side_mm, part_rotation_rad, section_rotation_rad, angle_rad):
    """Exact line-L edges of square pins (an untilted camera's row 480) at one view, from the corners
    seen from the optical centre: the part turned by ``part_rotation_rad`` in frame R (the
    Correction convention), each square's side turned by ``section_rotation_rad`` from +X toward +Z."""
    t = section_rotation_rad
    side_a = np.array([np.cos(t), np.sin(t)]) * side_mm / 2
    side_b = np.array([-np.sin(t), np.cos(t)]) * side_mm / 2
    corners = np.array([side_a + side_b, -side_a + side_b, -side_a - side_b, side_a - side_b])
    spans = []
    for centre in centres_xz:
        seen = rotate_xz(rotate_xz(corners, part_rotation_rad) + centre, angle_rad)  # as the fixed camera sees it
        phi = np.arctan2(seen[:, 0], seen[:, 1] + cal.axis_distance_mm)
        spans.append(cal.principal_point_px[0] + cal.focal_length_px * np.tan([phi.min(), phi.max()]))
    spans = np.array(sorted(spans, key=lambda s: s[0]))
    assert (spans[1:, 0] > spans[:-1, 1]).all()  # apart: one wedge per pin
    u = spans.ravel()
    return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.tile([-1, 1], len(spans)))


@pytest.mark.parametrize("section_rotation_rad", [0.0, 0.3])
@pytest.mark.parametrize("part_rotation_rad", [0.0, 0.01, -0.017])
def test_known_radius_fit_of_square_pins_is_exact_with_their_sections_and_biased_without(
    section_rotation_rad, part_rotation_rad
):
    from pipeline.sections import PinSection

    cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    nominal = np.array([[3.0, 8.0], [-3.0, 8.0]])
    true_xz = Correction(0.05, -0.03, part_rotation_rad).apply(nominal)
    angles = np.deg2rad([0.0, 40.0, 130.0, 180.0, 220.0, 310.0])  # not symmetric about the squares' sides
    edges = [_edges_of_squares(cal, true_xz, 0.64, part_rotation_rad, section_rotation_rad, a) for a in angles]
    squares = tuple(PinSection.rect(0.64, 0.64, section_rotation_rad) for _ in nominal)
    told = estimate_envelope(cal, edges, angles, Layout(nominal, np.full(2, 0.64), (), squares))
    round_model = estimate_envelope(cal, edges, angles, Layout(nominal, np.full(2, 0.64)))
    assert told.status.tolist() == round_model.status.tolist() == ["ok", "ok"]
    # the rays are tangent to the squares: with each ray's support the fit is exact but for the
    # coarse pose's error in the part's rotation (mrad: supports off by well under 0.01 um);
    # with the inscribed radius every ray is up to 0.13 mm off and the centres move
    assert np.abs(told.fit_centres_xz - true_xz).max() < 1e-5
    assert np.abs(round_model.fit_centres_xz - true_xz).max() > 5e-5
    assert np.array_equal(told.centres_xz, round_model.centres_xz)  # the inscribed circles know no section


def test_round_sections_give_the_default_layouts_results_bit_for_bit():
    from pipeline.sections import PinSection

    cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    nominal = np.array([[3.0, 8.0], [-3.0, 8.0], [0.0, -6.0]])
    true_xz = Correction(0.05, -0.03, 0.01).apply(nominal)
    angles = np.deg2rad([0.0, 40.0, 130.0, 180.0, 220.0, 310.0])
    rng = np.random.default_rng(2)
    edges = []
    for a in angles:
        e = _edges_of_squares(cal, true_xz, 0.6, 0.01, 0.0, a)  # any edges: squares seen as round pins
        noise = rng.normal(0.0, 0.05, e.points_uv.shape[1])
        edges.append(LineEdges(e.points_uv + np.stack((noise, np.zeros_like(noise))), e.polarity))
    default = estimate_envelope(cal, edges, angles, Layout(nominal, np.full(3, 0.6)))
    told = estimate_envelope(cal, edges, angles, Layout(nominal, np.full(3, 0.6), (), (PinSection.round(0.6),) * 3))
    assert np.isfinite(default.fit_centres_xz).all()
    assert np.array_equal(default.fit_centres_xz, told.fit_centres_xz, equal_nan=True)
    assert np.array_equal(default.fit_radii, told.fit_radii, equal_nan=True)
