"""Occlusion-free shooting intervals (paper 001, section 1), angle choice and the silhouette test."""

import json

import numpy as np
import pytest

from pipeline import occlusion as occ
from pipeline.silhouettes import silhouettes_touch
from rig.core import load_component, load_rig
from rig.sim import focal_length_px, free_intervals, plan_angles

LZ = 121.0
FX = 16.0 / 4.8e-3
PARTS = ["dp15"] + [f"table1-{n}pin" for n in range(2, 9)]


def _two_pins(a=3.0, d=0.6):
    return np.array([[-a, 0.0], [a, 0.0]]), np.array([d, d])


def test_two_pins_by_hand():
    # pins at (+-a, 0): the inner tangents cross at the origin at +-alpha from the x axis,
    # sin alpha = d / 2a; the camera at angle t sits at (Lz sin t, -Lz cos t), so it is on the
    # x axis (looking along the pair) at t = 90 and 270 deg
    a, d = 3.0, 0.6
    alpha = np.degrees(np.arcsin(d / (2 * a)))
    layout, diam = _two_pins(a, d)
    none = occ.GripBounds(0.0, 0.0)
    expected = np.array([[90 + alpha, 270 - alpha], [270 + alpha, 450 - alpha]])
    tangent = np.degrees(occ.free_complement(occ.tangent_occluded_arcs(layout, diam, LZ, none, "nominal")))
    exact = np.degrees(occ.exact_free_intervals(layout, diam, LZ, FX, none, 0.0, "nominal"))
    assert tangent == pytest.approx(expected, abs=1e-9)
    assert exact == pytest.approx(expected, abs=1e-6)


def test_two_pins_by_hand_with_grip_box():
    # over the box the tangent through the origin at alpha is pushed out by the support of the
    # offset square along its normal n = (-sin alpha, cos alpha): h = e (sin alpha + cos alpha);
    # it then meets the circle asin(h / Lz) further round, and the rotation adds rho
    a, d, e, rho = 3.0, 0.6, 1.0, np.radians(1.0)
    alpha = np.arcsin(d / (2 * a))
    layout, diam = _two_pins(a, d)
    # the rotation also turns the square by rho, which changes h by e * O(rho): bound it exactly
    h = max(e * (abs(np.sin(alpha + s)) + abs(np.cos(alpha + s))) for s in (-rho, rho))
    widen = np.degrees(alpha + np.arcsin(h / LZ) + rho)
    expected = np.array([[90 + widen, 270 - widen], [270 + widen, 450 - widen]])
    got = np.degrees(occ.free_complement(occ.tangent_occluded_arcs(layout, diam, LZ, occ.GripBounds(e, rho), "box")))
    assert got == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("name", ["dp15", "table1-2pin"])
def test_mirror_symmetric_layout_gives_mirror_symmetric_intervals(name):
    # x -> -x of the layout maps the camera at t to the camera at -t, so every free interval
    # (a, b) has a partner (-b, -a)
    layout = load_component(name).layout_xz_mm
    if name != "dp15":  # a mirror-symmetric pair from the first pin
        layout = np.array([layout[0], layout[0] * [-1, 1]])
    assert np.allclose(np.sort(layout[:, 0]), np.sort(-layout[:, 0]))
    diam = np.full(len(layout), 0.6)
    free = occ.free_complement(occ.tangent_occluded_arcs(layout, diam, LZ, occ.GripBounds(1.0, np.radians(1.0)), "box"))
    start = np.mod(-free[:, 1], 2 * np.pi)
    mirrored = np.stack((start, start + free[:, 1] - free[:, 0]), -1)
    assert len(free) >= 2
    assert np.degrees(mirrored[np.argsort(mirrored[:, 0])]) == pytest.approx(np.degrees(free), abs=1e-9)


def test_four_fold_layout_repeats_every_90_deg():
    layout = np.array(
        [[5.0, 0.0], [0.0, 5.0], [-5.0, 0.0], [0.0, -5.0], [3.0, 3.0], [-3.0, 3.0], [-3.0, -3.0], [3.0, -3.0]]
    )
    diam = np.full(8, 0.8)
    free = np.degrees(
        occ.free_complement(occ.tangent_occluded_arcs(layout, diam, LZ, occ.GripBounds(0.5, 0.01), "box"))
    )
    shifted = free + 90.0
    shifted[:, 1] -= np.floor(shifted[:, 0] / 360) * 360
    shifted[:, 0] = np.mod(shifted[:, 0], 360)
    assert len(free) % 4 == 0 and len(free) > 0
    assert np.sort(shifted, axis=0) == pytest.approx(np.sort(free, axis=0), abs=1e-9)


@pytest.mark.parametrize("name", PARTS)
@pytest.mark.parametrize("grip", ["nominal", "paper", "box"])
def test_tangent_construction_and_exact_test_agree(name, grip):
    part = load_component(name)
    bounds = occ.GripBounds(1.0, np.radians(1.0))
    tangent = occ.free_complement(occ.tangent_occluded_arcs(part.layout_xz_mm, part.diameters_mm, LZ, bounds, grip))
    angles = np.linspace(0, 2 * np.pi, 10000, endpoint=False)
    away = occ.distance_to_boundary(angles, tangent) > 1e-7
    gaps = occ.silhouette_gap_px(
        part.layout_xz_mm, part.diameters_mm, LZ, FX, angles[away], occ.grip_poses(bounds, grip)
    )
    exact_free = gaps.min(axis=1) > 0
    assert np.array_equal(occ.in_intervals(angles[away], tangent), exact_free)
    assert away.mean() > 0.99


def test_box_bound_covers_every_grip_pose_and_is_tight():
    part = load_component("dp15")
    bounds = occ.GripBounds(1.0, np.radians(1.0))
    free = occ.free_complement(occ.tangent_occluded_arcs(part.layout_xz_mm, part.diameters_mm, LZ, bounds, "box"))
    rng = np.random.default_rng(3)
    poses = np.column_stack((rng.uniform(-1, 1, (200, 2)), rng.uniform(-bounds.rotation_rad, bounds.rotation_rad, 200)))
    inside = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    inside = inside[occ.in_intervals(inside, free)]
    gaps = occ.silhouette_gap_px(part.layout_xz_mm, part.diameters_mm, LZ, FX, inside, poses)
    assert gaps.min() > 0
    # tight: at each end of an interval one corner of the box makes two silhouettes touch
    ends = free.ravel()
    corner = occ.silhouette_gap_px(part.layout_xz_mm, part.diameters_mm, LZ, FX, ends, occ.grip_poses(bounds, "box"))
    assert np.abs(corner.min(axis=1)).max() < 1e-6
    # and the paper's six one-at-a-time extremes miss poses of the box: their intervals are wider
    six = occ.free_complement(occ.tangent_occluded_arcs(part.layout_xz_mm, part.diameters_mm, LZ, bounds, "paper"))
    extra = np.linspace(0, 2 * np.pi, 36000, endpoint=False)
    extra = extra[occ.in_intervals(extra, six) & ~occ.in_intervals(extra, free)]
    assert len(extra) > 0
    worst = occ.silhouette_gap_px(part.layout_xz_mm, part.diameters_mm, LZ, FX, extra, occ.grip_poses(bounds, "box"))
    assert (worst.min(axis=1) < 0).all()


def test_exact_margin_narrows_the_intervals_by_the_pixel_gap():
    part = load_component("table1-4pin")
    bounds = occ.GripBounds(0.0, 0.0)
    free = occ.exact_free_intervals(part.layout_xz_mm, part.diameters_mm, LZ, FX, bounds, 2.0, "nominal")
    gaps = occ.silhouette_gap_px(part.layout_xz_mm, part.diameters_mm, LZ, FX, free.ravel(), np.zeros((1, 3)))
    assert gaps.ravel() == pytest.approx(2.0, abs=1e-5)
    zero = occ.exact_free_intervals(part.layout_xz_mm, part.diameters_mm, LZ, FX, bounds, 0.0, "nominal")
    assert occ.in_intervals(np.mean(free, axis=1), zero).all()


def test_shrink_and_boundaries():
    iv = np.radians([[10.0, 20.0], [350.0, 365.0], [100.0, 100.8]])
    shrunk = np.degrees(occ.shrink_intervals(iv, np.radians(0.5)))
    assert shrunk == pytest.approx(np.array([[10.5, 19.5], [350.5, 364.5]]))
    assert occ.in_intervals(np.radians([2.0, 355.0, 30.0]), iv).tolist() == [True, True, False]
    assert np.degrees(occ.distance_to_boundary(np.radians([12.0, 1.0]), iv)) == pytest.approx([2.0, 4.0])


def test_choose_angles_even_on_the_whole_circle_and_largest_k():
    whole = np.array([[0.0, 2 * np.pi]])
    angles = np.degrees(occ.choose_angles(whole, 8, np.radians(5)))
    gaps = np.diff(np.concatenate((angles, [angles[0] + 360])))
    assert gaps == pytest.approx(np.full(8, 45.0), abs=1e-6)
    two = np.radians([[0.0, 10.0], [180.0, 190.0]])  # 0, 5, 10 in each at 5 deg apart: 6 in all
    assert occ.max_count(two, np.radians(5)) == 6
    with pytest.raises(ValueError, match="largest feasible K is 6"):
        occ.choose_angles(two, 7, np.radians(5))
    six = np.degrees(occ.choose_angles(two, 6, np.radians(5)))
    assert six == pytest.approx([0, 5, 10, 180, 185, 190], abs=1e-6)
    # two angles in two far-apart intervals go to the ends that spread them most
    assert np.degrees(occ.choose_angles(np.radians([[0.0, 10.0], [170.0, 175.0]]), 2, np.radians(5))) == pytest.approx(
        [0.0, 175.0], abs=1e-6
    )


def test_dp15_plan_stays_free_under_belt_error(default_rig):
    part = load_component("dp15")
    angles = plan_angles(part, default_rig, 8)
    assert len(angles) == 8 and np.all(np.diff(angles) >= 5.0 - 1e-9)
    belt = default_rig.shaft.amplitude_deg
    jitter = np.linspace(-belt, belt, 21)
    true = np.radians(angles[:, None] + jitter[None]).ravel()
    bounds = occ.GripBounds(default_rig.grip.offset_mm, np.radians(default_rig.grip.rotation_deg))
    gaps = occ.silhouette_gap_px(
        part.layout_xz_mm,
        part.diameters_mm,
        default_rig.camera.distance_to_axis_mm,
        focal_length_px(default_rig),
        true,
        occ.grip_poses(bounds, "box"),
    )
    assert gaps.min() >= 1.0 - 1e-6  # the default 1 px margin holds at every true angle and grip corner
    with pytest.raises(ValueError, match=r"dp15 on default: no 40 .*largest feasible K is \d+"):
        plan_angles(part, default_rig, 40)


def test_tangent_and_exact_plans_match_at_zero_margin(default_rig):
    part = load_component("table1-8pin")
    t = free_intervals(part, default_rig, method="tangent", margin_px=0.0)
    e = free_intervals(part, default_rig, method="exact", margin_px=0.0)
    wide = (t.free_deg[:, 1] - t.free_deg[:, 0]) > 0.1  # the exact scan steps 0.05 deg
    assert e.free_deg == pytest.approx(t.free_deg[wide], abs=1e-5)


# --------------------------------------------------------------------------- silhouette detector


def _bars(edges_px, width=80, height=30, rows_full=None):
    """Box-filtered image of vertical dark bars [(lo, hi), ...] in px (exact area coverage)."""
    cols = np.arange(width)
    img = np.ones((height, width))
    for k, (lo, hi) in enumerate(edges_px):
        cover = np.clip(np.minimum(cols + 1, hi) - np.maximum(cols, lo), 0, 1)
        stop = height if rows_full is None else rows_full[k]
        img[:stop] -= cover
    return np.clip(img, 0, 1)


@pytest.mark.parametrize(
    "gap, touching", [(3.0, False), (0.3, False), (0.12, False), (0.0, True), (-0.4, True), (-8.0, True)]
)
def test_detector_on_constructed_silhouettes(gap, touching):
    img = _bars([(10.2, 26.7), (26.7 + gap, 43.2 + gap), (60.0, 70.5)])
    assert silhouettes_touch(img, 3) is touching


def test_detector_uses_rows_where_every_pin_is_full():
    # the middle pin ends early (its tip is higher); below it the two others overlap nothing
    img = _bars([(10.0, 26.0), (26.4, 42.0), (50.0, 66.0)], rows_full=[30, 8, 30])
    assert silhouettes_touch(img, 3) is False
    img = _bars([(10.0, 26.0), (25.6, 42.0), (50.0, 66.0)], rows_full=[30, 8, 30])
    assert silhouettes_touch(img, 3) is True


# --------------------------------------------------------------------------- command line


def test_cli_occlusion_json_and_plot(tmp_path, capsys):
    from rig.cli import main

    out, png = tmp_path / "occ.json", tmp_path / "occ.png"
    assert (
        main(["occlusion", "--component", "table1-3pin", "--rig", "default", "--json", str(out), "--plot", str(png)])
        == 0
    )
    payload = json.loads(out.read_text())
    for key in ("free_intervals_deg", "chosen_angles_deg", "method", "elapsed_ms"):
        assert key in payload
    assert payload["method"] == "exact" and len(payload["chosen_angles_deg"]) == 8
    assert all(0 <= a <= b <= 360 for a, b in payload["free_intervals_deg"])
    chosen = np.radians(payload["chosen_angles_deg"])
    assert occ.in_intervals(chosen, np.radians(payload["free_intervals_deg"])).all()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["occlusion", "--component", "dp15", "--json", str(out), "--k", "0"]) == 2
    assert "--k must be at least 1" in capsys.readouterr().err
    assert (
        main(["occlusion", "--component", "dp15", "--json", str(out), "--method", "tangent", "--margin-px", "1"]) == 2
    )


@pytest.mark.render
def test_renders_agree_with_the_prediction(tmp_path):
    from rig.render import render_silhouettes

    part, rig = load_component("table1-3pin"), load_rig("default")
    nominal = occ.exact_free_intervals(
        part.layout_xz_mm,
        part.diameters_mm,
        rig.camera.distance_to_axis_mm,
        focal_length_px(rig),
        occ.GripBounds(0.0, 0.0),
        0.0,
        "nominal",
    )
    # an angle 0.6 deg inside and one 0.6 deg outside two predicted boundaries, and two far ones
    ends = np.degrees(nominal[:2, 0])
    angles = np.concatenate((ends - 0.6, ends + 0.6, [0.0, 60.0]))
    predicted = occ.in_intervals(np.radians(angles), nominal)
    assert predicted.tolist() == [False, False, True, True, True, True]
    images = render_silhouettes(part, rig, angles, spp=16)
    observed = np.array([not silhouettes_touch(img, 3) for img in images])
    assert observed.tolist() == predicted.tolist()


def test_refine_angles_keeps_the_constraints_and_lowers_the_objective():
    intervals = np.deg2rad([[10.0, 80.0], [150.0, 200.0], [260.0, 300.0]])
    start = occ.choose_angles(intervals, 5, np.deg2rad(5.0))
    target = np.deg2rad(175.0)
    # a toy objective: pull every angle toward 175 deg
    objective = lambda a: float(np.sum(np.abs(np.mod(a - target + np.pi, 2 * np.pi) - np.pi)))  # noqa: E731
    refined = occ.refine_angles(start, intervals, np.deg2rad(5.0), objective)
    assert objective(refined) < objective(start)
    assert occ.in_intervals(refined, intervals).all()
    gaps = np.diff(np.r_[refined, refined[0] + 2 * np.pi])
    assert gaps.min() >= np.deg2rad(5.0) - 1e-9


def test_crb_selection_lowers_the_predicted_error(default_rig):
    from rig.sim import free_intervals, plan_angles, predicted_error_mm

    component = load_component("table1-3pin")
    objective = predicted_error_mm(component, default_rig)
    even = np.deg2rad(plan_angles(component, default_rig, 6))
    crb = np.deg2rad(plan_angles(component, default_rig, 6, selection="crb"))
    assert objective(crb) < objective(even)
    usable = np.deg2rad(free_intervals(component, default_rig).usable_deg)
    assert occ.in_intervals(crb, usable).all()
