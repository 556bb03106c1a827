"""Bodies from mesh files: the spec's checks, the meshes, the renders and the occlusion planner."""

import numpy as np
import pytest
import trimesh

from rig.core import SpecError, load_component, pin_hits_body
from rig.sim import (
    Camera,
    GripPose,
    body_occluders_xz,
    component_meshes,
    describe_scene,
    free_intervals,
    view_truth,
    views_truth,
)

# the box of table1-2pin in its root frame (y = 0 on the roots): x 0.75 +- 6.75, z 8 +- 1.5, 5 high
BOX_EXTENTS, BOX_CENTRE = (13.5, 5.0, 3.0), (0.75, 2.5, 8.0)

PINS = """
[pin_defaults]
diameter_mm = 0.6
length_mm = 8.0
tip = "flat"

[[pins]]
x_mm = 6.0
z_mm = 8.0

[[pins]]
x_mm = -4.5
z_mm = 8.0
"""


def _box(extents, centre) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=extents)
    box.apply_translation(centre)
    return box


def _part(folder, mesh: trimesh.Trimesh | None, body: str = 'mesh = "body.stl"', name: str = "mesh-2pin"):
    """A table1-2pin whose body is ``mesh`` (written as folder/body.stl) or the ``body`` lines."""
    if mesh is not None:
        mesh.export(folder / "body.stl")
    path = folder / f"{name}.toml"
    path.write_text(f'name = "{name}"\n{PINS}\n[body]\n{body}\n')
    return path


def _leg(centre_xz, bottom_y_mm: float) -> trimesh.Trimesh:
    """A 1 mm square leg from ``bottom_y_mm`` up into the box (root frame)."""
    height = 0.5 - bottom_y_mm
    return _box((1.0, height, 1.0), (centre_xz[0], bottom_y_mm + height / 2, centre_xz[1]))


def test_a_box_from_a_file_is_the_box_from_fields(tmp_path):
    fields = load_component("table1-2pin")
    meshed = load_component(_part(tmp_path, _box(BOX_EXTENTS, BOX_CENTRE)))
    assert meshed.body.is_mesh and meshed.body.mesh == str((tmp_path / "body.stl").resolve())
    a = component_meshes(fields, -5.0, sections=16)["body"]
    b = component_meshes(meshed, -5.0, sections=16)["body"]
    # the same corners (float32 in the STL holds these exactly) and the same solid
    assert np.array_equal(np.unique(a.vertices, axis=0), np.unique(b.vertices, axis=0))
    assert b.is_watertight and b.volume == pytest.approx(13.5 * 5.0 * 3.0, rel=1e-12)


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_every_format_gives_the_same_box(tmp_path, suffix):
    _box(BOX_EXTENTS, BOX_CENTRE).export(tmp_path / f"body{suffix}")
    part = load_component(_part(tmp_path, None, f'mesh = "body{suffix}"'))
    body = component_meshes(part, -5.0, sections=16)["body"]
    assert np.allclose(body.bounds, [[-6.0, 3.0, 6.5], [7.5, 8.0, 9.5]], atol=1e-6)
    assert body.volume == pytest.approx(13.5 * 5.0 * 3.0, rel=1e-6)


def test_the_manifest_spec_holds_the_files_sha256_and_refuses_a_changed_file(tmp_path):
    import hashlib

    from rig.core import ComponentSpec

    part = load_component(_part(tmp_path, _box(BOX_EXTENTS, BOX_CENTRE)))
    assert part.body.mesh_sha256 == hashlib.sha256((tmp_path / "body.stl").read_bytes()).hexdigest()
    recorded = part.model_dump(mode="json")
    assert ComponentSpec.model_validate(recorded) == part  # a manifest's spec reloads
    _box((13.0, 5.0, 3.0), BOX_CENTRE).export(tmp_path / "body.stl")
    with pytest.raises(ValueError, match="the file changed"):
        ComponentSpec.model_validate(recorded)


def test_an_open_mesh_is_refused_in_one_line(tmp_path):
    box = _box(BOX_EXTENTS, BOX_CENTRE)
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)  # one triangle gone: 3 edges open
    with pytest.raises(SpecError) as caught:
        load_component(_part(tmp_path, open_box))
    message = str(caught.value)
    assert "\n" not in message
    assert "body.stl is not watertight (3 open edges)" in message and "body.mesh" in message


def test_a_body_through_a_pin_is_refused_in_one_line(tmp_path):
    through = trimesh.util.concatenate([_box(BOX_EXTENTS, BOX_CENTRE), _leg((6.0, 8.0), -3.0)])  # leg down P1
    with pytest.raises(SpecError) as caught:
        load_component(_part(tmp_path, through))
    message = str(caught.value)
    assert "\n" not in message
    assert "pins[0]: pin P1" in message and "crosses the body 3 mm below its root" in message


def test_box_and_mesh_fields_exclude_each_other(tmp_path):
    stl = 'mesh = "body.stl"\nheight_mm = 5.0'
    with pytest.raises(SpecError, match="body.height_mm: a body is a box or a mesh"):
        load_component(_part(tmp_path, _box(BOX_EXTENTS, BOX_CENTRE), stl))
    placed = "center_mm = [0.75, 8.0]\nsize_mm = [13.5, 3.0]\nheight_mm = 5.0\nmesh_scale = 2.0"
    with pytest.raises(SpecError, match="body.mesh_scale: places a mesh"):
        load_component(_part(tmp_path, None, placed))


def test_the_placement_scales_rotates_and_shifts(tmp_path):
    # the box in cm, turned 90 deg about y (x -> -z) and shifted back: the same solid as in mm
    turned = _box((0.3, 0.5, 1.35), (0.0, 0.0, 0.0))
    body = "\n".join(
        [
            'mesh = "body.stl"',
            "mesh_scale = 10.0",
            "mesh_rotation_deg = [0.0, 90.0, 0.0]",
            "mesh_offset_mm = [0.75, 2.5, 8.0]",
        ]
    )
    placed = load_component(_part(tmp_path, turned, body))
    bounds = component_meshes(placed, -5.0, sections=16)["body"].bounds
    assert np.allclose(bounds, [[-6.0, 3.0, 6.5], [7.5, 8.0, 9.5]], atol=1e-6)


def test_a_tip_inside_the_body_is_found():
    block = _box((4.0, 20.0, 4.0), (0.0, 0.0, 0.0))  # y from -10 to 10: swallows the whole pin
    assert pin_hits_body(block.vertices, block.faces, 0.0, 0.0, 0.3, -8.0) == "has its tip inside the body"


def test_a_body_above_plane_a_is_no_occluder(tmp_path, default_rig):
    part = load_component(_part(tmp_path, _box(BOX_EXTENTS, BOX_CENTRE)))
    assert body_occluders_xz(part, default_rig) == []
    same = free_intervals(load_component("table1-2pin"), default_rig).free_deg
    assert np.array_equal(free_intervals(part, default_rig).free_deg, same)


def _leg_part(folder):
    # a leg at (5.6, 2) hanging 4 mm below the roots (y = 3 mm in frame R): 1 mm below plane A,
    # between the camera and P1 at 0 deg
    body = trimesh.util.concatenate([_box(BOX_EXTENTS, BOX_CENTRE), _leg((5.6, 2.0), -4.0)])
    return load_component(_part(folder, body))


def test_a_leg_below_plane_a_takes_its_angles_out_of_the_plan(tmp_path, default_rig):
    leg = _leg_part(tmp_path)
    (points,) = body_occluders_xz(leg, default_rig)  # the leg only: the box is above line L
    assert np.allclose(points.min(axis=0), [5.1, 1.5]) and np.allclose(points.max(axis=0), [6.1, 2.5])
    box_plan = free_intervals(load_component("table1-2pin"), default_rig)
    leg_plan = free_intervals(leg, default_rig)

    def inside(plan, angle):
        return any(lo <= a <= hi for lo, hi in plan.free_deg for a in (angle, angle + 360.0))

    assert inside(box_plan, 0.0) and not inside(leg_plan, 0.0)
    # the leg only takes angles away: every free angle of its plan is free for the box
    for angle in np.arange(0.0, 360.0, 0.5):
        assert not inside(leg_plan, angle) or inside(box_plan, angle)


def _pixel_ray_hits(camera: Camera, mesh: trimesh.Trimesh, uv) -> bool:
    """Whether the camera ray through pixel ``uv`` meets ``mesh`` (frame R) in front of the camera:
    the pinhole's inverse and a plain ray-triangle test, nothing of the truth's section."""
    to_axis = camera.camera_to_axis
    pitch_over_f = camera.pixel_pitch_mm / camera.focal_length_mm
    (u, v), (cx, cy) = uv, camera.principal_point_px
    origin = to_axis[:3, 3]
    direction = to_axis[:3, :3] @ [(u - cx) * pitch_over_f, -(v - cy) * pitch_over_f, 1.0]
    tri = mesh.triangles
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    normal = np.cross(e1, e2)
    denom = normal @ direction
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.einsum("ij,ij->i", normal, tri[:, 0] - origin) / denom
        hit = origin + t[:, None] * direction
        # inside the triangle: the hit on the inner side of its three edges
        inside = np.ones(len(tri), bool)
        for a, b in ((0, 1), (1, 2), (2, 0)):
            inside &= np.einsum("ij,ij->i", np.cross(tri[:, b] - tri[:, a], hit - tri[:, a]), normal) >= 0
    return bool(np.any(inside & (t > 0) & (np.abs(denom) > 0)))


@pytest.mark.parametrize("rig_tilt_deg", [(0.0, 0.0), (0.3, -0.2)])
def test_the_truth_marks_edges_the_leg_covers_on_line_l(tmp_path, default_rig, rig_tilt_deg):
    """An edge on L is free in the truth exactly when a pixel ray just outside it misses the posed body
    (and the box-bodied part's truth has it free: the pins alone)."""
    from rig.core import AxisSpec
    from rig.sim import part_to_axis

    rig = default_rig.model_copy(update={"axis": AxisSpec(tilt_deg=rig_tilt_deg)})
    camera, box, leg = Camera.from_spec(rig), load_component("table1-2pin"), _leg_part(tmp_path)
    grip, angles = GripPose(0.2, -0.1, 0.02), np.deg2rad(np.arange(0.0, 360.0, 7.5))
    runout = np.random.default_rng(5).normal(0.0, 0.005, (len(angles), 2))
    truths = [views_truth(camera, part, grip, rig.grip.tip_y_mm, angles, runout) for part in (box, leg)]
    body = component_meshes(leg, rig.grip.tip_y_mm, sections=16)["body"]
    counts = {"covered": 0, "free": 0}
    for k, angle in enumerate(angles):
        posed = body.copy()
        posed.apply_transform(part_to_axis(grip, angle, runout[k]))
        for i in range(2):
            for side, outward in enumerate((-1e-3, 1e-3)):  # px beyond the left, the right edge
                u, v = truths[1][k][i]["edges_L_uv"][side]
                covered = _pixel_ray_hits(camera, posed, (u + outward, v))
                want = truths[0][k][i]["edges_L_free"][side] and not covered
                assert truths[1][k][i]["edges_L_free"][side] == want, (np.rad2deg(angle), i, side)
                counts["covered" if covered else "free"] += 1
    assert counts["covered"] >= 4 and counts["free"] >= 100  # the leg hides a few edges, not most


def test_no_free_interval_of_the_plan_holds_a_view_with_an_edge_hidden_in_the_truth(tmp_path, default_rig):
    camera, angles = Camera.from_spec(default_rig), np.arange(0.0, 360.0, 1.0)
    for part in (load_component("table1-2pin"), _leg_part(tmp_path)):
        free = free_intervals(part, default_rig).free_deg
        views = views_truth(
            camera, part, GripPose(0.0, 0.0, 0.0), default_rig.grip.tip_y_mm, np.deg2rad(angles), np.zeros((360, 2))
        )
        hidden = [a for a, view in zip(angles, views) if not all(f for p in view for f in p["edges_L_free"])]
        assert hidden  # both have views with an edge hidden (by a pin, by the leg)
        assert not [a for a in hidden if any(lo <= b <= hi for lo, hi in free for b in (a, a + 360.0))]


def test_a_box_body_below_plane_a_covers_every_edge_under_it(default_rig):
    # table1-2pin's pins stand under its box: with the roots 0.5 mm below plane A every ray to a
    # pin's edge on L passes through the box; with them in plane A the box only touches L
    camera, part = Camera.from_spec(default_rig), load_component("table1-2pin")
    angles = np.deg2rad(np.arange(0.0, 360.0, 30.0))
    for tip_y_mm, free in ((-8.5, False), (-8.0, True)):
        views = views_truth(camera, part, GripPose(0.0, 0.0, 0.0), tip_y_mm, angles, np.zeros((len(angles), 2)))
        assert {f for view in views for p in view for f in p["edges_L_free"]} == {free}


@pytest.mark.render
def test_a_box_from_a_file_renders_as_the_box_from_fields(tmp_path, default_rig):
    from rig.render import MitsubaRenderer, RenderSettings
    from rig.sim import part_to_axis

    images = []
    for part in (load_component("table1-2pin"), load_component(_part(tmp_path, _box(BOX_EXTENTS, BOX_CENTRE)))):
        renderer = MitsubaRenderer(describe_scene(part, default_rig, sections=64), RenderSettings(spp=4), verbose=False)
        renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), np.radians(30.0)))
        images.append(renderer.render((380, 380, 520, 110), seed=3))  # the body's bottom edge, pins, line L
    assert (images[0][0] < 0.5).sum() > 200  # the body's bottom rows are in the window, wider than any pin
    assert (images[0][-1] < 0.5).sum() < 40  # below it the pins only
    assert np.array_equal(images[0], images[1])


@pytest.mark.render
def test_a_leg_below_plane_a_hides_a_pins_edges_on_line_l(tmp_path, default_rig):
    from rig.render import MitsubaRenderer, RenderSettings
    from rig.sim import part_to_axis

    camera = Camera.from_spec(default_rig)
    box, leg = load_component("table1-2pin"), _leg_part(tmp_path)
    truths = [view_truth(camera, part, GripPose(0.0, 0.0, 0.0), -5.0, 0.0, (0.0, 0.0))[0] for part in (box, leg)]
    left, right = truths[0]["edges_L_uv"]
    row = int(left[1])  # line L's row (no tilt: both edges on it)
    x0 = int(left[0]) - 40
    rows = []
    for part in (box, leg):
        renderer = MitsubaRenderer(describe_scene(part, default_rig, sections=64), RenderSettings(spp=4), verbose=False)
        renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), 0.0))
        rows.append(renderer.render((x0, row, 100, 1), seed=1)[0])
    beside = [int(left[0]) - 3 - x0, int(right[0]) + 3 - x0]  # columns just outside P1's silhouette on L
    assert np.all(rows[0][beside] > 0.9)  # the box body: backlight beside the pin, both edges seen
    assert np.all(rows[1][beside] < 0.1)  # the leg in front: no edge of P1 on line L
    assert truths[0]["edges_L_free"] == [True, True] and truths[1]["edges_L_free"] == [False, False]


@pytest.mark.render
def test_renders_of_a_leg_below_plane_a_agree_with_the_plan(tmp_path, default_rig):
    from rig.harness import render_check

    touching = []
    for name, part in (("box", load_component("table1-2pin")), ("leg", _leg_part(tmp_path))):
        usable = free_intervals(part, default_rig).usable_deg
        check = render_check(part, default_rig, tmp_path / name, step_deg=30.0, spp=4, usable_deg=usable)
        assert check["agreement"]["disagree"] == 0
        touching.append(check["confusion"]["predicted_touch"]["observed_touch"])
    assert touching[1] > touching[0]  # the leg in the band takes views the pins alone leave free


@pytest.mark.render
def test_adaptive_sampling_marks_the_mesh_bodys_contours(tmp_path, default_rig):
    from rig.render import MitsubaRenderer, RenderSettings
    from rig.sim import crop_window, part_to_axis

    leg = _leg_part(tmp_path)
    scene = describe_scene(leg, default_rig, sections=64)
    window = crop_window(leg, default_rig)
    images = []
    for mode in ("adaptive", "full"):
        renderer = MitsubaRenderer(scene, RenderSettings(16, sampling=mode), verbose=False)
        renderer.set_pose(part_to_axis(GripPose(0.1, -0.2, 0.01), np.radians(20.0)))
        images.append(renderer.render(window, seed=4))
    assert np.array_equal(images[0], images[1])  # the leg's edges in the crop get the full count
