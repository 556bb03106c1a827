"""Bent, toleranced and out-of-round pins: draws, truth (tips, plane-A crossings, silhouettes) and meshes.

Expected values come from hand-written geometry (a root, a lean and a length; a mesh's own
vertices), never from the functions under test.
"""

import math

import numpy as np
import pytest
import trimesh

from rig.core import load_component, load_rig
from rig.data import truth_payload
from rig.sim import (
    Camera,
    component_meshes,
    describe_scene,
    draw_grip,
    draw_runout,
    draw_trial,
    edge_u_at_row,
    part_to_axis,
    shaft_angle_errors,
    trial_rng,
    views_truth,
)

TILT_BOUND_DEG = 3.0


def _with_pins(part, **fields):
    return part.model_copy(update={"pins": [p.model_copy(update=fields) for p in part.pins]})


@pytest.fixture
def rig():
    return load_rig("default")


@pytest.fixture
def bent():
    return _with_pins(load_component("table1-2pin"), tilt_bound_deg=TILT_BOUND_DEG)


def _turn_xz(x, z, angle):
    """The shaft's turn about +Y: +Z toward +X (x' = x cos + z sin, z' = -x sin + z cos)."""
    return x * math.cos(angle) + z * math.sin(angle), -x * math.sin(angle) + z * math.cos(angle)


def _hand_tip_and_crossing(pin, draw, grip, first_angle, tip_y):
    """A straight pin of length L leaning by (tilt, azimuth) from its root, gripped and turned to the
    first view: its end-face centre and where its axis crosses y = 0."""
    t, a = math.radians(draw["tilt_deg"]), math.radians(draw["azimuth_deg"])
    root = (pin.x_mm, tip_y + pin.length_mm, pin.z_mm)
    lean = (math.sin(t) * math.sin(a), -math.cos(t), math.sin(t) * math.cos(a))  # root -> tip, unit
    tip = [root[i] + pin.length_mm * lean[i] for i in range(3)]
    # y = 0 on the line root + s lean
    s = -root[1] / lean[1]
    cross = [root[0] + s * lean[0], 0.0, root[2] + s * lean[2]]
    out = []
    for p in (tip, cross):
        x, z = _turn_xz(p[0], p[2], grip["rotation_rad"])
        x, z = x + grip["offset_x_mm"], z + grip["offset_z_mm"]
        x, z = _turn_xz(x, z, first_angle)
        out.append([x, p[1], z])
    return np.array(out[0]), np.array(out[1])


def test_truth_tips_and_crossings_equal_the_hand_computed_tilted_pin(bent, rig):
    commanded = np.deg2rad(rig.shooting.angles_deg)
    truth = truth_payload(bent, rig, commanded, seed=5, trials=4)
    tilts = []
    for trial in truth["trials"]:
        for i, pin in enumerate(bent.pins):
            draw = trial["pin_draws"][i]
            assert draw["pin"] == pin.name and 0.0 <= draw["tilt_deg"] <= TILT_BOUND_DEG
            tip, cross = _hand_tip_and_crossing(pin, draw, trial["grip"], commanded[0], rig.grip.tip_y_mm)
            assert np.abs(trial["tips_mm"][i] - tip).max() < 1e-9
            assert np.abs(trial["plane_a_crossings_mm"][i] - cross).max() < 1e-9
            # the crossing is |tip y| tan(tilt) from the tip, horizontally
            horizontal = np.hypot(*(trial["tips_mm"][i] - trial["plane_a_crossings_mm"][i])[[0, 2]])
            assert horizontal == pytest.approx(-tip[1] * math.tan(math.radians(draw["tilt_deg"])), abs=1e-12)
            tilts.append(draw["tilt_deg"])
            # every view's tip is the first view's one, turned with the part
            for view in trial["views"]:
                x, z = _turn_xz(*trial["tips_mm"][i][[0, 2]], view["true_angle_rad"])
                moved = np.array([x + view["runout_mm"][0], trial["tips_mm"][i][1], z + view["runout_mm"][1]])
                assert np.abs(view["pins"][i]["tip_mm"] - moved).max() < 1e-9
    assert max(tilts) > 0.5  # the bound is used, not a degenerate draw


def test_one_degree_lean_moves_the_tip_87_um_from_below_its_crossing(rig):
    part = _with_pins(load_component("table1-2pin"), tilt_bound_deg=1.0)
    d = draw_trial(part, rig, np.deg2rad([0.0, 90.0]), trial_rng(0, 0))
    tilt = d.pins.tilt_rad
    # the tip rises by L (1 - cos tilt) as the pin leans about its root
    depth = -rig.grip.tip_y_mm - 8.0 * (1.0 - np.cos(tilt))
    assert np.allclose(-d.tips_mm[:, 1], depth, rtol=0, atol=1e-12)
    horizontal = np.hypot(*(d.tips_mm - d.plane_a_crossings_mm)[:, [0, 2]].T)
    np.testing.assert_allclose(horizontal, depth * np.tan(tilt), rtol=1e-12)
    assert 5.0 * math.tan(math.radians(1.0)) == pytest.approx(0.0873, abs=1e-4)  # the 87 um at 1 deg


def test_draws_are_unchanged_when_the_pins_are_nominal_and_when_they_deviate(bent, rig):
    part = load_component("table1-2pin")
    commanded = np.deg2rad(rig.shooting.angles_deg)
    for trial in range(3):
        rng = trial_rng(11, trial)
        grip = draw_grip(rig.grip, rng)
        errors = shaft_angle_errors(rig.shaft, commanded, rng)
        runout = draw_runout(rig.runout, len(commanded), rng)
        after = rng.random(4)
        for spec in (part, bent, _with_pins(part, diameter_tolerance_mm=0.02, out_of_round_ratio=1.1)):
            rng = trial_rng(11, trial)
            d = draw_trial(spec, rig, commanded, rng)
            assert d.grip == grip
            assert np.array_equal(d.angle_errors_rad, errors) and np.array_equal(d.runout_mm, runout)
            assert np.array_equal(rng.random(4), after)  # analytic mode's image errors draw on from here
        nominal = draw_trial(part, rig, commanded, trial_rng(11, trial))
        assert nominal.pins is None
        assert np.array_equal(nominal.axes, np.tile([0.0, 1.0, 0.0], (2, 1)))


def test_diameter_and_ellipse_draws_stay_within_their_bounds(rig):
    part = _with_pins(load_component("table1-8pin"), diameter_tolerance_mm=0.02, out_of_round_ratio=1.2)
    d = [draw_trial(part, rig, np.deg2rad([0.0, 90.0]), trial_rng(0, t)).pins for t in range(20)]
    diameters = np.concatenate([p.diameters_mm for p in d])
    assert np.all(np.abs(diameters - 0.6) <= 0.02) and np.ptp(diameters) > 0.02
    assert all(np.all(p.tilt_rad == 0.0) for p in d)


def _section_tangents_uv(camera, mesh):
    """Left and right silhouette edges on line L of a posed mesh: its section by plane A, seen from C."""
    path = mesh.section(plane_origin=[0.0, 0.0, 0.0], plane_normal=[0.0, 1.0, 0.0])
    points = np.asarray(path.vertices)
    angle = np.arctan2(points[:, 0], points[:, 2] + camera.distance_to_axis_mm)
    return camera.project(points[[np.argmin(angle), np.argmax(angle)]] * [1.0, 0.0, 1.0])


@pytest.mark.parametrize("tip", ["flat", "chamfered", "rounded"])
def test_truth_edges_and_lowest_point_match_the_posed_mesh(rig, tip, monkeypatch):
    from rig.sim import _mesh

    # a fine fillet: 16 segments sag c (1 - cos(pi / 64)) = 0.12 um, 0.003 px, below the truth's own
    monkeypatch.setattr(_mesh, "ROUNDED_STEPS", 512)
    part = _with_pins(
        load_component("table1-2pin"),
        tilt_bound_deg=4.0,
        diameter_tolerance_mm=0.03,
        out_of_round_ratio=1.3,
        tip=tip,
        tip_size_mm=0.0 if tip == "flat" else 0.1,
    )
    camera = Camera.from_spec(rig)
    commanded = np.deg2rad([0.0, 70.0, 200.0])
    d = draw_trial(part, rig, commanded, trial_rng(3, 0))
    meshes = component_meshes(part, rig.grip.tip_y_mm, sections=4096, pins=d.pins)
    truth = views_truth(camera, part, d.grip, rig.grip.tip_y_mm, d.shaft_angles_rad, d.runout_mm, pins=d.pins)
    for k, angle in enumerate(d.shaft_angles_rad):
        pose = part_to_axis(d.grip, angle, d.runout_mm[k])
        for i, pin in enumerate(part.pins):
            mesh = meshes[f"pin_{pin.name}"].copy()
            mesh.apply_transform(pose)
            # 4096 sections: the polygon is within r (1 - cos(pi/n)) / 2 ~ 1e-7 mm of the surface
            np.testing.assert_allclose(truth[k][i]["edges_L_uv"], _section_tangents_uv(camera, mesh), atol=2e-3)
            uv = camera.project(np.asarray(mesh.vertices))
            assert truth[k][i]["tip_bottom_uv"][1] == pytest.approx(uv[:, 1].max(), abs=2e-3)
            # the silhouette sides pass through the edges on L
            for side in range(2):
                line = truth[k][i]["silhouette_lines_uv"][side]
                row = truth[k][i]["edges_L_uv"][side][1]
                assert edge_u_at_row(line, row) == pytest.approx(truth[k][i]["edges_L_uv"][side][0], abs=1e-9)


def test_bent_mesh_keeps_its_root_and_length(bent, rig):
    d = draw_trial(bent, rig, np.deg2rad([0.0, 90.0]), trial_rng(1, 0))
    straight = component_meshes(bent, rig.grip.tip_y_mm, sections=64)
    leaning = component_meshes(bent, rig.grip.tip_y_mm, sections=64, pins=d.pins)
    for pin in bent.pins:
        a, b = np.asarray(straight[f"pin_{pin.name}"].vertices), np.asarray(leaning[f"pin_{pin.name}"].vertices)
        centre_of_root = np.isclose(a[:, 1], rig.grip.tip_y_mm + pin.length_mm) & np.isclose(
            np.hypot(a[:, 0] - pin.x_mm, a[:, 2] - pin.z_mm), 0.0
        )
        assert centre_of_root.any()
        np.testing.assert_allclose(b[centre_of_root], a[centre_of_root], atol=1e-12)  # the lean turns about it
        assert leaning[f"pin_{pin.name}"].is_watertight and leaning[f"pin_{pin.name}"].volume > 0
        # rigid: every vertex keeps its distance from the root centre
        centre = np.array([pin.x_mm, rig.grip.tip_y_mm + pin.length_mm, pin.z_mm])
        np.testing.assert_allclose(np.linalg.norm(b - centre, axis=1), np.linalg.norm(a - centre, axis=1), atol=1e-12)
    assert np.array_equal(straight["body"].vertices, leaning["body"].vertices)
    assert isinstance(straight["body"], trimesh.Trimesh)


@pytest.mark.render
def test_rendered_edges_of_a_tilted_pin_match_the_truth(rig):
    from rig.harness import area_sum_edge
    from rig.render import MitsubaRenderer, RenderSettings

    part = _with_pins(load_component("table1-2pin"), tilt_bound_deg=TILT_BOUND_DEG)
    camera = Camera.from_spec(rig)
    d = draw_trial(part, rig, np.deg2rad([30.0, 120.0]), trial_rng(2, 0))
    assert np.rad2deg(d.pins.tilt_rad).max() > 1.0
    renderer = MitsubaRenderer(describe_scene(part, rig, pins=d.pins), RenderSettings(64), verbose=False)
    truth = views_truth(camera, part, d.grip, rig.grip.tip_y_mm, d.shaft_angles_rad, d.runout_mm, pins=d.pins)
    rows, y0 = 6, int(round(camera.principal_point_px[1])) + 20  # below L: the lean moves the edges along the pin
    residuals = []
    for k, angle in enumerate(d.shaft_angles_rad):
        renderer.set_pose(part_to_axis(d.grip, angle, d.runout_mm[k]))
        for pin in truth[k]:
            for side in range(2):
                us = [edge_u_at_row(pin["silhouette_lines_uv"][side], y0 + j + 0.5) for j in range(rows)]
                x0 = int(min(us)) - 8
                image = renderer.render((x0, y0, int(max(us)) + 10 - x0, rows), seed=k)
                for j in range(rows):
                    residuals.append(area_sum_edge(image[j], x0, us[j], background_left=side == 0) - us[j])
    residuals = np.array(residuals)
    assert len(residuals) == 2 * 2 * 2 * rows
    assert np.abs(residuals.mean()) < 0.01 and np.abs(residuals).max() < 0.05


def test_analytic_mode_projects_the_bent_tips(bent, rig):
    from rig.sim import Scenario, simulate_trial

    scenario = Scenario.from_specs(bent, rig, noise_um=0.0, quantisation_px=0.0)
    trial = simulate_trial(scenario, trial_rng(5, 2))
    truth = truth_payload(bent, rig, scenario.commanded_rad, seed=5, trials=3)["trials"][2]
    camera = Camera.from_spec(rig)
    for i, pin in enumerate(bent.pins):
        draw, first = truth["pin_draws"][i], scenario.commanded_rad[0]
        tip, _ = _hand_tip_and_crossing(pin, draw, truth["grip"], first, rig.grip.tip_y_mm)
        assert np.abs(trial.tips_mm[i] - tip).max() < 1e-9
        for k, view in enumerate(truth["views"]):
            assert np.abs(trial.exact_uv[k, i] - camera.project(np.asarray(view["pins"][i]["tip_mm"]))).max() < 1e-9
    assert np.array_equal(trial.observations_uv, trial.exact_uv)


def test_envelope_study_refuses_pins_it_does_not_image(bent, rig):
    from rig.core import UsageError
    from rig.harness import run_study

    with pytest.raises(UsageError, match="bent, toleranced, out-of-round or square pins"):
        run_study(bent, rig, trials=2)
