"""Pin-tip features on constructed silhouettes: assignment, hidden and merged pins, line L."""

import numpy as np
import pytest

from pipeline.camera import Calibration, project, ray_directions, rotate_about_axis, to_camera
from pipeline.features import (
    FeatureOptions,
    NominalView,
    PartModel,
    axis_lean,
    edges_on_line_L,
    extract_view,
    line_L,
    rows_of_interest,
)

CAL = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
MODEL = PartModel(
    np.array([[6.0, 8.0], [-4.5, 8.0], [9.0, 4.0], [-10.0, 5.0]]), np.full(4, 0.6), -5.0, ("P1", "P2", "P3", "P4")
)
ORIGIN = (300, 470)  # crop origin in the sensor
SHAPE = (180, 700)
SHIFT = np.array([3.3, 0.7])  # the grip's common image shift, px


def _coverage(lo, hi, n):
    """Share of each pixel [i, i + 1) covered by [lo, hi) (box-filtered, exact)."""
    i = np.arange(n)
    return np.clip(np.minimum(hi, i + 1) - np.maximum(lo, i), 0.0, 1.0)


def _expected(angle, pins, model=MODEL):
    """Tip centres (sensor px) and per-pin silhouettes (u_left, u_right, v_bottom) of the model, shifted."""
    at_view = rotate_about_axis(model.nominal_tips_mm(), angle)
    z = to_camera(CAL, at_view)[:, 2]
    fx = CAL.focal_length_px
    centre = project(CAL, at_view) + SHIFT
    half = fx * 0.3 / z
    bottom = centre[:, 1] + fx * 5.0 * 0.3 / (z * (z - 0.3))
    return centre, [(centre[p, 0] - half[p], centre[p, 0] + half[p], bottom[p]) for p in pins]


def _image(silhouettes):
    """Backlit image (background 1) of vertical flat-ended pins from the top of the crop down."""
    h, w = SHAPE
    x0, y0 = ORIGIN
    covered = np.zeros(SHAPE)
    for u_l, u_r, v_b in silhouettes:
        cover = np.outer(_coverage(0.0, v_b - y0, h), _coverage(u_l - x0, u_r - x0, w))
        covered = np.maximum(covered, cover)  # overlapping pins: a pixel is as dark as its darker pin
    return 1.0 - covered


ANGLE = np.deg2rad(20.0)


def test_tip_features_of_separate_pins():
    centre, sil = _expected(ANGLE, range(4))
    f = extract_view(_image(sil), CAL, MODEL, ANGLE, ORIGIN)
    assert f.valid.all() and not f.hidden.any() and not f.merged.any()
    # area operator on box-filtered straight edges is exact; the bisector of the tangent directions
    # equals the centre's direction to < 0.003 px at these radii (and the flat bottom is exact)
    np.testing.assert_allclose(f.tips_uv, centre, atol=0.005)
    np.testing.assert_allclose(f.shift_px, SHIFT, atol=0.5)


def test_hidden_pin_is_named_and_the_rest_assigned():
    centre, sil = _expected(ANGLE, [0, 1, 3])
    f = extract_view(_image(sil), CAL, MODEL, ANGLE, ORIGIN)
    assert f.hidden.tolist() == [False, False, True, False]
    assert f.valid.tolist() == [True, True, False, True]
    assert np.isnan(f.tips_uv[2]).all()
    np.testing.assert_allclose(f.tips_uv[[0, 1, 3]], centre[[0, 1, 3]], atol=0.005)


def test_touching_silhouettes_are_withheld_not_averaged():
    centre, sil = _expected(ANGLE, range(4))
    # move P2's silhouette against P1's: they touch and form one dark region
    model = MODEL
    u_l, u_r, v_b = sil[0]
    width = sil[1][1] - sil[1][0]
    sil[1] = (u_r - 0.5, u_r - 0.5 + width, sil[1][2])
    shifted_layout = model.layout_xz_mm.copy()
    # the nominal model says P2 is there too (so the prediction sees two pins in one region)
    du = sil[1][0] + width / 2 - centre[1, 0]
    shifted_layout[1, 0] += du * 121.0 / CAL.focal_length_px / np.cos(ANGLE)
    model = PartModel(shifted_layout, model.diameters_mm, model.tip_y_mm, model.names)
    f = extract_view(_image(sil), CAL, model, ANGLE, ORIGIN)
    assert f.merged.tolist() == [True, True, False, False]
    assert f.valid.tolist() == [False, False, True, True]
    np.testing.assert_allclose(f.tips_uv[2:], centre[2:], atol=0.005)


def test_line_L_is_the_image_of_plane_A():
    cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (np.deg2rad(0.4), np.deg2rad(-0.3)))
    v0, slope = line_L(cal)
    u = np.array([100.0, 640.0, 1200.0])
    rays = ray_directions(cal, np.stack((u, v0 + slope * (u - 640.0)), axis=1))
    # rays from the optical centre (in plane A) stay in plane A: no component along the axis
    np.testing.assert_allclose(rays[:, 1], 0.0, atol=1e-12)
    assert abs(v0 - 480.0) > 1.0  # the tilt moves L off the centre row: the test can fail


def test_edges_on_line_L_are_the_silhouette_sides():
    _, sil = _expected(ANGLE, range(4))
    f = extract_view(_image(sil), CAL, MODEL, ANGLE, ORIGIN)
    sides = np.sort(np.concatenate([[u_l, u_r] for u_l, u_r, _ in sil]))
    assert f.edges_L_uv.shape == (2, 8)
    np.testing.assert_allclose(np.sort(f.edges_L_uv[0]), sides, atol=1e-6)
    np.testing.assert_allclose(f.edges_L_uv[1], 480.0)
    assert (f.edges_L_polarity[np.argsort(f.edges_L_uv[0])] == np.tile([-1, 1], 4)).all()


def test_no_pin_in_the_view():
    f = extract_view(np.ones(SHAPE), CAL, MODEL, ANGLE, ORIGIN)
    assert f.hidden.all() and not f.valid.any()


def test_line_L_outside_the_image_is_refused():
    _, sil = _expected(ANGLE, range(4))
    with pytest.raises(ValueError, match="line L"):
        extract_view(_image(sil), CAL, MODEL, ANGLE, (300, 500))


def test_line_L_edges_are_those_of_single_profiles(monkeypatch):
    """L's samples and the band's rows go through profile_edges as one stack: the edges are those
    found on each profile alone."""
    import pipeline.features as features
    from pipeline.edges import ProfileEdges, profile_edges

    _, silhouettes = _expected(0.0, range(4))
    image = _image(silhouettes)
    stacked = edges_on_line_L(image, CAL, ORIGIN)
    stacks = []

    def one_by_one(profiles, options):
        stacks.append(len(profiles))
        found = [profile_edges(p[None], options) for p in np.atleast_2d(profiles)]
        rest = (np.concatenate([getattr(f, n) for f in found]) for n in ("position_px", "polarity", "contrast"))
        return ProfileEdges(np.concatenate([f.profile + i for i, f in enumerate(found)]), *rest)

    monkeypatch.setattr(features, "profile_edges", one_by_one)
    single = edges_on_line_L(image, CAL, ORIGIN)
    assert len(stacks) == 1 and stacks[0] > 1  # one call: L's samples and the band's rows
    assert single[0].shape == (2, 8)
    assert np.array_equal(stacked[0], single[0]) and np.array_equal(stacked[1], single[1])


def test_rows_of_interest_follow_the_part_and_the_nominal_view_given():
    """The band ends two pin widths below the lowest nominal tip, computed here from the camera
    model, for each part and angle; a NominalView computed once gives the same rows and features."""
    window = (0, 0, 1280, 960)
    longer = PartModel(MODEL.layout_xz_mm, MODEL.diameters_mm, -9.0, MODEL.names)
    for model, angle in ((MODEL, 0.0), (longer, 0.0), (MODEL, 0.7), (longer, 0.7)):
        at_view = rotate_about_axis(model.nominal_tips_mm(), angle)
        width = CAL.focal_length_px * 0.6 / to_camera(CAL, at_view)[:, 2]
        v1 = int(np.ceil(project(CAL, at_view)[:, 1].max() + 2 * width.max())) + 2
        nominal = NominalView.at(CAL, model, angle)
        assert rows_of_interest(CAL, model, angle, window)[1] == v1
        assert rows_of_interest(CAL, model, angle, window, nominal=nominal)[1] == v1
    _, sil = _expected(ANGLE, range(4))
    image = _image(sil)
    given = extract_view(image, CAL, MODEL, ANGLE, ORIGIN, nominal=NominalView.at(CAL, MODEL, ANGLE))
    np.testing.assert_array_equal(given.tips_uv, extract_view(image, CAL, MODEL, ANGLE, ORIGIN).tips_uv)


@pytest.mark.parametrize("dv", [0.0, 2.3, 5.6])
def test_sparse_component_search_finds_the_same_tips(dv):
    """The search on every 8th row refines each lowest row to the pixel: same tips as every row."""
    centre, sil = _expected(ANGLE, range(4))
    sil = [(u_l, u_r, v_b + dv) for u_l, u_r, v_b in sil]
    image = _image(sil)
    dense = extract_view(image, CAL, MODEL, ANGLE, ORIGIN, FeatureOptions(search_step_rows=1))
    sparse = extract_view(image, CAL, MODEL, ANGLE, ORIGIN, FeatureOptions(search_step_rows=8))
    assert sparse.valid.all()
    np.testing.assert_allclose(sparse.tips_uv, dense.tips_uv, atol=1e-9)
    np.testing.assert_allclose(sparse.tips_uv, centre + [0.0, dv], atol=0.005)


@pytest.mark.parametrize(
    "tilt_deg, rows_above_l, max_ratio",
    [
        ((0.0, 0.0), 20, 0.55),  # L on a row boundary: one line averages 2 rows, the band 10 (ratio 0.45)
        (
            (2.0, -3.0),
            3,
            0.6,
        ),  # one-sided band, 3 rows above L (ratio 0.45), so carrying along the axis's image (not the columns) matters
    ],
)
def test_line_L_band_cuts_the_noise_of_a_slanted_edge_without_bias(tilt_deg, rows_above_l, max_ratio):
    """A pin side along the (tilted) axis's image crossing L: the band of rows carried along the
    axis's image to L has a fraction of the spread of the samples along L alone, and no bias."""
    cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, tuple(np.deg2rad(tilt_deg)))
    v0, slope = line_L(cal)
    h, w = 40, 80
    x0 = 600
    u_true = x0 + 37.3
    v_true = v0 + slope * (u_true - 640.0)
    y0 = int(np.floor(v_true)) - rows_above_l  # rows of the crop above L at the edge
    lean = axis_lean(cal, np.array([u_true, v_true]))
    ys = (np.arange(h * 400) + 0.5) / 400  # fine sampling of the rows: area coverage
    u_edge = u_true + lean * (ys + y0 - v_true) - x0
    clean = np.clip(u_edge[:, None] - np.arange(w)[None, :], 0.0, 1.0).reshape(h, 400, w).mean(axis=1)
    rng = np.random.default_rng(3)
    found = {0: [], 4: []}
    for _ in range(300):
        noisy = clean + rng.normal(0.0, 0.04, clean.shape)
        for band in found:
            points, polarity = edges_on_line_L(noisy, cal, (x0, y0), band_rows=band)
            assert points.shape == (2, 1) and polarity.tolist() == [-1]
            np.testing.assert_allclose(points[1], v0 + slope * (points[0] - 640.0))
            found[band].append(points[0, 0])
    single, band = np.array(found[0]), np.array(found[4])
    assert band.std() < max_ratio * single.std()
    assert abs(single.mean() - u_true) < 4 * single.std() / np.sqrt(single.size) + 0.002
    assert abs(band.mean() - u_true) < 4 * band.std() / np.sqrt(band.size) + 0.002


def test_a_speck_at_a_hidden_pins_place_is_not_taken_for_it():
    """Dirt smaller than min_area_px (4 x 4 px) right at the hidden pin's tip: the pin stays hidden."""
    centre, sil = _expected(ANGLE, [0, 1, 3])
    image = _image(sil)
    u, v = (np.round(centre[2]) - ORIGIN).astype(int)
    for dv in range(8):  # whatever rows the search samples
        speck = image.copy()
        speck[v - 3 + dv : v + 1 + dv, u - 2 : u + 2] = 0.0
        f = extract_view(speck, CAL, MODEL, ANGLE, ORIGIN)
        assert f.hidden.tolist() == [False, False, True, False]
        np.testing.assert_allclose(f.tips_uv[[0, 1, 3]], centre[[0, 1, 3]], atol=0.005)


def _model_with_p2_at(x_mm):
    layout = MODEL.layout_xz_mm.copy()
    layout[1, 0] = x_mm
    return PartModel(layout, MODEL.diameters_mm, MODEL.tip_y_mm, MODEL.names)


def _p2_x_where(image_u, of):
    """P2's layout x (mm) that puts ``of(centre, silhouettes)`` at image_u px (bisection)."""
    lo, hi = -12.0, 12.0
    for _ in range(60):
        mid = (lo + hi) / 2
        centre, sil = _expected(ANGLE, range(4), _model_with_p2_at(mid))
        lo, hi = (mid, hi) if of(centre, sil) < image_u else (lo, mid)
    return (lo + hi) / 2


def _p2_beside_p1(gap_px, predicted_off_px=0.0):
    """P2 placed so that its silhouette is ``gap_px`` right of P1's, and a model that predicts P2's
    tip ``predicted_off_px`` left of it (as a grip rotation leaves the nominal prediction of one pin
    off against the common shift).  Returns the image, the model, the true tip centres and the
    silhouettes."""
    p1_right = _expected(ANGLE, range(4))[1][0][1]
    x_true = _p2_x_where(p1_right + gap_px, lambda c, s: s[1][0])
    true, sil = _expected(ANGLE, range(4), _model_with_p2_at(x_true))
    x_model = _p2_x_where(true[1, 0] - predicted_off_px, lambda c, s: c[1, 0]) if predicted_off_px else x_true
    return _image(sil), _model_with_p2_at(x_model), true, sil


@pytest.mark.parametrize("gap_px", [2.6, 3.0, 3.7, 4.5, 5.2])
def test_a_close_neighbour_is_measured_without_its_samples(gap_px):
    """Silhouettes a few px apart (the planned angles of a dense part): both tips measured, exact,
    with edge windows that end before the neighbour's partly covered column."""
    image, model, true, sil = _p2_beside_p1(gap_px)
    assert all(sil[p][0] > sil[1][1] + 10 or sil[p][1] < sil[0][0] - 10 for p in (2, 3))  # none near the pair
    f = extract_view(image, CAL, model, ANGLE, ORIGIN)
    assert f.valid.all() and not f.merged.any() and not f.hidden.any()
    np.testing.assert_allclose(f.tips_uv, true, atol=0.005)


@pytest.mark.parametrize("gap_px", np.arange(0.2, 3.0, 0.15))
def test_a_neighbour_too_close_for_any_window_leaves_the_tip_unmeasured_not_biased(gap_px):
    """Below about 2.5 px no window of 1 px or more fits between the two: a tip is exact or not
    measured (and the pins stay unmerged: the silhouettes do not touch)."""
    image, model, true, _ = _p2_beside_p1(gap_px)
    f = extract_view(image, CAL, model, ANGLE, ORIGIN)
    measured = np.isfinite(f.tips_uv).all(axis=1)
    assert measured[[2, 3]].all()
    np.testing.assert_allclose(f.tips_uv[measured], true[measured], atol=0.005)
    assert (f.valid == measured).all()


@pytest.mark.parametrize("off_px", [3.0, 4.0, 5.0])
def test_a_neighbour_with_its_own_silhouette_is_not_merged_by_an_off_prediction(off_px):
    """The nominal prediction of P2 overlaps P1's silhouette (off by off_px, as the grip's rotation
    leaves it), but P2 has its own silhouette 3.5 px away: neither pin is merged, both measured."""
    image, model, true, sil = _p2_beside_p1(3.5, off_px)
    at_view = rotate_about_axis(model.nominal_tips_mm(), ANGLE)
    half = CAL.focal_length_px * 0.3 / to_camera(CAL, at_view)[1, 2]
    predicted_left = project(CAL, at_view)[1, 0] + SHIFT[0] - half
    assert predicted_left < np.ceil(sil[0][1]) + 1  # the prediction reaches into P1's columns
    f = extract_view(image, CAL, model, ANGLE, ORIGIN)
    assert not f.merged.any() and not f.hidden.any() and f.valid.all()
    np.testing.assert_allclose(f.tips_uv, true, atol=0.005)


def test_the_height_correction_uses_the_end_faces_rim_when_told_it():
    # chamfered tips: the lowest silhouette point is the end face's rim, 0.2 mm from the axis of a
    # 0.6 mm pin (a 0.1 mm leg); the images' bottoms lie where that rim images
    from pipeline.sections import PinSection

    at_view = rotate_about_axis(MODEL.nominal_tips_mm(), ANGLE)
    z = to_camera(CAL, at_view)[:, 2]
    fx = CAL.focal_length_px
    centre = project(CAL, at_view) + SHIFT
    half, bottom = fx * 0.3 / z, centre[:, 1] + fx * 5.0 * 0.2 / (z * (z - 0.2))
    image = _image([(c - h, c + h, b) for c, h, b in zip(centre[:, 0], half, bottom)])
    told = PartModel(MODEL.layout_xz_mm, MODEL.diameters_mm, MODEL.tip_y_mm, MODEL.names, (PinSection.round(0.4),) * 4)
    f_told, f_round = extract_view(image, CAL, told, ANGLE, ORIGIN), extract_view(image, CAL, MODEL, ANGLE, ORIGIN)
    assert f_told.valid.all() and f_round.valid.all()
    assert np.abs(f_told.tips_uv - centre).max() < 0.003
    # the round model moves the rim up by the full radius: f |y| 0.1 / z^2 ~ 0.1 px too far
    assert np.all(f_round.tips_uv[:, 1] - centre[:, 1] < -0.08)
    assert np.array_equal(f_told.tips_uv[:, 0], f_round.tips_uv[:, 0])  # u does not use the rim


def test_round_end_faces_of_the_pins_diameters_give_the_default_tips_bit_for_bit():
    from pipeline.sections import PinSection

    _, sil = _expected(ANGLE, range(4))
    told = PartModel(MODEL.layout_xz_mm, MODEL.diameters_mm, MODEL.tip_y_mm, MODEL.names, (PinSection.round(0.6),) * 4)
    image = _image(sil)
    assert np.array_equal(
        extract_view(image, CAL, told, ANGLE, ORIGIN).tips_uv, extract_view(image, CAL, MODEL, ANGLE, ORIGIN).tips_uv
    )


@pytest.mark.parametrize("angle_deg", [0.0, 25.0, 45.0, 130.0, 251.0])
def test_a_square_end_faces_rim_is_where_the_line_of_sight_leaves_it(angle_deg):
    from pipeline.sections import PinSection

    layout, side, t = np.array([[3.0, 8.0], [-5.0, -2.0]]), 0.44, 0.3
    model = PartModel(layout, np.full(2, 0.64), -5.0, ("A", "B"), (PinSection.rect(side, side, t),) * 2)
    angle = np.deg2rad(angle_deg)
    e1, e2 = np.array([np.cos(t), np.sin(t)]) * side / 2, np.array([-np.sin(t), np.cos(t)]) * side / 2
    corners = np.array([e1 + e2, -e1 + e2, -e1 - e2, e1 - e2])
    camera = np.array([0.0, -CAL.axis_distance_mm])
    expected = []
    for centre in layout:  # in the view's frame: the ray from the optical centre through the face's centre
        c = rotate_about_axis(np.array([centre[0], 0.0, centre[1]]), angle)[[0, 2]]
        rim = np.column_stack((corners[:, 0] + centre[0], np.zeros(4), corners[:, 1] + centre[1]))
        face = rotate_about_axis(rim, angle)[:, [0, 2]]
        d = (c - camera) / np.linalg.norm(c - camera)
        hits = []
        for p, q in zip(face, np.roll(face, -1, axis=0)):  # camera + s d = p + w (q - p)
            s, w = np.linalg.solve(np.column_stack((d, p - q)), p - camera)
            if 0 <= w <= 1:
                hits.append(s)
        expected.append(np.linalg.norm(c - camera) - min(hits))  # the near crossing's distance from the centre
    assert np.allclose(model.rim_distances_mm(CAL, angle), expected, rtol=0, atol=1e-12)
