"""Square and rectangular pins: the spec, the prism mesh, the truth and the occlusion extents.

Expected values come from hand-written geometry (corners from the sides and the rotation by
trigonometry) and from the posed meshes' own vertices and plane-A sections, never from the
functions under test.
"""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from pipeline.occlusion import GripBounds, grip_poses, silhouette_gap_px
from rig.core import PinSpec, load_component, load_rig
from rig.sim import (
    Camera,
    GripPose,
    component_meshes,
    draw_trial,
    edge_u_at_row,
    focal_length_px,
    part_to_axis,
    rect_corners,
    trial_rng,
    views_truth,
)


def _rect(part, sides, rotations_deg, tip="flat", tip_size_mm=0.0):
    pins = []
    for i, p in enumerate(part.pins):
        fields = p.model_dump() | {"section": "rect", "side_mm": sides, "tip": tip, "tip_size_mm": tip_size_mm}
        fields["section_rotation_deg"] = rotations_deg[i % len(rotations_deg)]
        del fields["diameter_mm"]
        pins.append(PinSpec.model_validate(fields))
    return part.model_copy(update={"pins": pins})


@pytest.fixture
def rig():
    return load_rig("default")


def test_spec_sets_the_inscribed_diameter_and_refuses_what_does_not_fit():
    base = {"name": "S", "x_mm": 0.0, "z_mm": 0.0, "length_mm": 6.0}
    pin = PinSpec.model_validate(base | {"section": "rect", "side_mm": (0.8, 0.5)})
    assert pin.diameter_mm == 0.5 and pin.reach_mm == pytest.approx(math.hypot(0.4, 0.25))
    assert PinSpec.model_validate(pin.model_dump()) == pin  # a stored spec reloads
    round_pin = PinSpec.model_validate(base | {"diameter_mm": 0.6})
    assert round_pin.section == "round" and round_pin.reach_mm == 0.3
    refused = {
        "side_mm: a rect section needs": {"section": "rect"},
        "inscribed circle": {"section": "rect", "side_mm": (0.8, 0.5), "diameter_mm": 0.8},
        "only a rect section has sides": {"diameter_mm": 0.6, "side_mm": (0.6, 0.6)},
        "must be <= 90": {"section": "rect", "side_mm": (0.6, 0.6), "section_rotation_deg": 120.0},
        "must be <= 20": {"section": "rect", "side_mm": (0.6, 25.0)},
        "rounded one is not modelled": {"section": "rect", "side_mm": (0.6, 0.6), "tip": "rounded", "tip_size_mm": 0.1},
        "drawn nominal": {"section": "rect", "side_mm": (0.6, 0.6), "tilt_bound_deg": 1.0},
    }
    for message, fields in refused.items():
        with pytest.raises(ValidationError, match=message):
            PinSpec.model_validate(base | fields)


def test_header_square_is_the_round_header_with_square_pins():
    square, round_ = load_component("header-2x5-square"), load_component("header-2x5")
    np.testing.assert_array_equal(square.layout_xz_mm, round_.layout_xz_mm)
    assert all(p.section == "rect" and p.side_mm == (0.64, 0.64) and p.diameter_mm == 0.64 for p in square.pins)
    assert [p.tip_size_mm for p in square.pins] == [p.tip_size_mm for p in round_.pins]


@pytest.mark.parametrize("tip", ["flat", "chamfered"])
def test_prism_mesh_has_the_hand_computed_corners(rig, tip):
    part = _rect(load_component("table1-2pin"), (0.8, 0.5), [30.0, -65.0], tip, 0.0 if tip == "flat" else 0.1)
    meshes = component_meshes(part, rig.grip.tip_y_mm)
    for pin in part.pins:
        mesh = meshes[f"pin_{pin.name}"]
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
        t = math.radians(pin.section_rotation_deg)
        c = pin.tip_size_mm
        for height, (ha, hb) in ((pin.length_mm, (0.4, 0.25)), (0.0, (0.4 - c, 0.25 - c))):
            for sa in (-1, 1):
                for sb in (-1, 1):
                    x, z = sa * ha, sb * hb  # side a along x, then turned from x toward z
                    want = [pin.x_mm + x * math.cos(t) - z * math.sin(t), rig.grip.tip_y_mm + height]
                    want.append(pin.z_mm + x * math.sin(t) + z * math.cos(t))
                    assert np.min(np.linalg.norm(mesh.vertices - want, axis=1)) < 1e-12
        # the prism above the chamfer, and the chamfer by the prismatoid rule h / 6 (A0 + 4 A_mid + A1)
        ends = 0.8 * 0.5 + (0.8 - 2 * c) * (0.5 - 2 * c)
        exact = 0.8 * 0.5 * (pin.length_mm - c) + c / 6 * (ends + 4 * (0.8 - c) * (0.5 - c))
        assert mesh.volume == pytest.approx(exact, rel=1e-12)


def _section_extremes(camera, mesh):
    """Left and right silhouette points on line L of a posed mesh: its section by plane A, seen from C."""
    points = np.asarray(mesh.section(plane_origin=[0.0, 0.0, 0.0], plane_normal=[0.0, 1.0, 0.0]).vertices)
    angle = np.arctan2(points[:, 0], points[:, 2] + camera.distance_to_axis_mm)
    return points[[np.argmin(angle), np.argmax(angle)]] * [1.0, 0.0, 1.0]


@pytest.mark.parametrize("tip", ["flat", "chamfered"])
def test_truth_is_the_posed_prism_silhouette(rig, tip):
    size = 0.0 if tip == "flat" else 0.1
    part = _rect(load_component("table1-4pin"), (0.8, 0.5), [0.0, 30.0, 45.0, -80.0], tip, size)
    tilted = rig.model_copy(update={"axis": rig.axis.model_copy(update={"tilt_deg": (0.4, -0.3)})})
    for r in (rig, tilted):
        camera = Camera.from_spec(r)
        d = draw_trial(part, r, np.deg2rad([0.0, 37.0, 121.0, 250.0]), trial_rng(4, 1))
        meshes = component_meshes(part, r.grip.tip_y_mm, pins=d.pins)
        truth = views_truth(camera, part, d.grip, r.grip.tip_y_mm, d.shaft_angles_rad, d.runout_mm, pins=d.pins)
        for k, angle in enumerate(d.shaft_angles_rad):
            pose = part_to_axis(d.grip, angle, d.runout_mm[k])
            for i, pin in enumerate(part.pins):
                mesh = meshes[f"pin_{pin.name}"].copy()
                mesh.apply_transform(pose)
                np.testing.assert_allclose(
                    truth[k][i]["edges_L_uv"], camera.project(_section_extremes(camera, mesh)), atol=1e-9
                )
                uv = camera.project(np.asarray(mesh.vertices))
                assert truth[k][i]["tip_bottom_uv"][1] == pytest.approx(uv[:, 1].max(), abs=1e-9)
                # each side is a lateral edge: a supporting line with every vertex on the pin's side
                for side, inward in ((0, 1.0), (1, -1.0)):
                    line = truth[k][i]["silhouette_lines_uv"][side]
                    offsets = [uv[j, 0] - edge_u_at_row(line, uv[j, 1]) for j in range(len(uv))]
                    assert inward * min(offsets, key=lambda o: inward * o) > -1e-7
                    assert np.sort(np.abs(offsets))[1] < 1e-7  # through two vertices: the edge's ends


def test_prism_silhouette_is_wider_than_its_inscribed_circle_off_the_faces(rig):
    """Corner-on, a square of side a spans a sqrt(2) wider than its face-on view and its round twin."""
    square, round_ = load_component("header-2x5-square"), load_component("header-2x5")
    camera = Camera.from_spec(rig)
    grip = GripPose(0.0, 0.0, 0.0)
    widths = {}
    for name, part in (("square", square), ("round", round_)):
        truth = views_truth(camera, part, grip, rig.grip.tip_y_mm, np.deg2rad([0.0, 45.0]), np.zeros((2, 2)))
        widths[name] = [np.diff(truth[k][2]["edges_L_uv"][:, 0])[0] for k in range(2)]  # pin 3 at (0, 1.27)
    # up to perspective: the near corners are a / 2 closer than the axis, (a / 2) / Lz = 0.25 % wider
    near = 0.32 / rig.camera.distance_to_axis_mm
    assert widths["square"][0] / widths["round"][0] == pytest.approx(1.0 + near, abs=near / 5)  # face-on: a wide
    assert widths["square"][1] / widths["round"][1] == pytest.approx(math.sqrt(2), rel=near / 5)  # corner-on


def test_planner_gaps_are_the_prisms_silhouette_gaps(rig):
    """The exact test's gap with corners is the gap between the posed meshes' silhouettes on L."""
    part = load_component("header-2x5-square")
    camera = Camera.from_spec(rig)
    grip_pose = grip_poses(GripBounds(0.0, 0.0), "nominal")
    angles = np.deg2rad(np.arange(0.0, 180.0, 7.0))
    gaps = silhouette_gap_px(
        part.layout_xz_mm,
        part.diameters_mm,
        rig.camera.distance_to_axis_mm,
        focal_length_px(rig),
        angles,
        grip_pose,
        rect_corners(part.pins),
    )[:, 0]
    round_gaps = silhouette_gap_px(
        part.layout_xz_mm, part.diameters_mm, rig.camera.distance_to_axis_mm, focal_length_px(rig), angles, grip_pose
    )[:, 0]
    meshes = component_meshes(part, rig.grip.tip_y_mm)
    grip = GripPose(0.0, 0.0, 0.0)
    for k, angle in enumerate(angles):
        spans = []
        for pin in part.pins:
            mesh = meshes[f"pin_{pin.name}"].copy()
            mesh.apply_transform(part_to_axis(grip, angle))
            spans.append(camera.project(_section_extremes(camera, mesh))[:, 0])
        spans = np.array(sorted(spans, key=lambda s: s[0]))
        want = np.min(spans[1:, 0] - np.maximum.accumulate(spans[:, 1])[:-1])
        assert gaps[k] == pytest.approx(want, abs=1e-6)
        assert gaps[k] <= round_gaps[k] + 1e-9  # a square reaches past its inscribed circle
    assert np.any(gaps < round_gaps - 1.0)


def test_truth_marks_an_edge_hidden_by_a_corner(rig):
    """At 19 deg the header's squares overlap where round pins would not (at 25.5 deg neither does): the
    truth says so, as the posed meshes do."""
    camera = Camera.from_spec(rig)
    angles = np.deg2rad([19.0, 25.5])
    for name, hidden in (("header-2x5", [False, False]), ("header-2x5-square", [True, False])):
        part = load_component(name)
        truth = views_truth(camera, part, GripPose(0.0, 0.0, 0.0), rig.grip.tip_y_mm, angles, np.zeros((2, 2)))
        meshes = component_meshes(part, rig.grip.tip_y_mm)
        for k, angle in enumerate(angles):
            spans = []
            for pin in part.pins:
                mesh = meshes[f"pin_{pin.name}"].copy()
                mesh.apply_transform(part_to_axis(GripPose(0.0, 0.0, 0.0), angle))
                spans.append(camera.project(_section_extremes(camera, mesh))[:, 0])
            spans = np.array(spans)
            for i in range(len(spans)):
                for side in range(2):
                    u = spans[i, side]
                    covered = any(spans[j, 0] < u < spans[j, 1] for j in range(len(spans)) if j != i)
                    assert truth[k][i]["edges_L_free"][side] == (not covered)
            any_hidden = not all(all(p["edges_L_free"]) for p in truth[k])
            assert any_hidden == hidden[k], (name, k)


@pytest.mark.render
def test_rendered_square_edges_match_the_prism_truth(rig):
    from rig.harness import measure
    from rig.render import RenderSettings

    result = measure(rig, RenderSettings(64, "multijitter"), rows=8, angles_deg=(0.0, 61.0), section="square")
    assert result["section"] == "square" and result["edges"] >= 12
    assert result["max_abs_bias_px"] <= 0.005
