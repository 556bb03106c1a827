"""Meshes, scene, Mitsuba renders, sensor effects and the analytic image truth."""

import math

import numpy as np
import pytest
import trimesh

from rig.core import PinSpec, SensorSpec, load_component
from rig.sim import (
    PIN_SECTIONS,
    Camera,
    GripPose,
    background_dn,
    component_meshes,
    crop_window,
    describe_scene,
    distort_points,
    export_ply,
    part_to_axis,
    pin_mesh,
    points_at_views,
    tangent_points,
    tips_in_axis_frame,
    to_digital,
    undistort_points,
    view_truth,
)

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def renderer_2pin():
    from rig.core import load_rig
    from rig.render import MitsubaRenderer, RenderSettings

    rig = load_rig("default")
    component = load_component("table1-2pin")
    return component, rig, MitsubaRenderer(describe_scene(component, rig), RenderSettings(spp=4), verbose=False)


@pytest.mark.parametrize("tip,size", [("flat", 0.0), ("chamfered", 0.1), ("rounded", 0.2)])
def test_pin_mesh_is_closed_with_its_tip_at_the_spec(tip, size):
    pin = PinSpec(name="P", x_mm=2.0, z_mm=-3.0, diameter_mm=0.6, length_mm=8.0, tip=tip, tip_size_mm=size)
    mesh = pin_mesh(pin, tip_y_mm=-5.0)
    assert mesh.is_watertight and mesh.volume > 0
    lo, hi = mesh.bounds
    assert lo[1] == pytest.approx(-5.0) and hi[1] == pytest.approx(3.0)
    # the silhouette half-width brackets the true radius to within r (1 - cos(pi/n)) / 2
    radial = np.hypot(mesh.vertices[:, 0] - 2.0, mesh.vertices[:, 2] + 3.0)
    rho = radial.max()
    assert rho * math.cos(math.pi / PIN_SECTIONS) < 0.3 < rho
    bottom = radial[np.isclose(mesh.vertices[:, 1], -5.0)].max()
    assert bottom == pytest.approx((0.3 if tip == "flat" else 0.3 - size) * rho / 0.3)


def test_meshes_export_to_ply(tmp_path):
    meshes = component_meshes(load_component("table1-2pin"), -5.0, sections=32)
    paths = export_ply(meshes, tmp_path)
    assert sorted(p.name for p in paths) == ["body.ply", "pin_P1.ply", "pin_P2.ply"]
    back = trimesh.load(paths[1], process=False)
    assert np.allclose(back.vertices, meshes[paths[1].stem].vertices, atol=1e-5)


def test_part_transform_is_the_motion_model():
    component = load_component("table1-2pin")
    grip = GripPose(0.4, -0.7, 0.012)
    tips = tips_in_axis_frame(component, grip, -5.0)
    m = part_to_axis(grip, 1.1, (0.003, -0.002))
    local = np.c_[component.layout_xz_mm[:, 0], np.full(2, -5.0), component.layout_xz_mm[:, 1], np.ones(2)]
    expected = points_at_views(tips, np.array([1.1]), np.array([[0.003, -0.002]]))[0]
    assert np.allclose((local @ m.T)[:, :3], expected, atol=1e-12)


def test_crop_render_equals_full_render_on_the_crop(renderer_2pin):
    component, rig, renderer = renderer_2pin
    renderer.set_pose(part_to_axis(GripPose(0.2, -0.3, 0.01), math.radians(37.0), (0.002, 0.001)))
    full = renderer.render(None, seed=5)
    x0, y0, w, h = crop_window(component, rig)
    crop = renderer.render((x0, y0, w, h), seed=5)
    assert np.array_equal(crop, full[y0 : y0 + h, x0 : x0 + w])
    assert 0.0 < crop.mean() < 1.0  # the pins are in the crop
    # the pins and body rise above line L out of the crop; below it and beside it is backlight only
    assert full[:y0].min() == 0.0
    assert full[y0 + h :].min() == 1.0
    assert full[y0 : y0 + h, :x0].min() == 1.0 and full[y0 : y0 + h, x0 + w :].min() == 1.0
    renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), 0.0))


def test_render_is_deterministic_per_seed(renderer_2pin):
    component, rig, renderer = renderer_2pin
    window = crop_window(component, rig)
    renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), 0.5))
    a, b, c = renderer.render(window, 7), renderer.render(window, 7), renderer.render(window, 8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_silhouettes_put_the_pins_where_the_projection_does(default_rig):
    from rig.render import render_silhouettes

    component = load_component("table1-2pin")
    images = render_silhouettes(component, default_rig, [0.0, 90.0], spp=4)
    x0, y0, w, h = crop_window(component, default_rig)
    camera = Camera.from_spec(default_rig)
    for angle, image in zip([0.0, 90.0], images):
        assert image.shape == (h, w) and image.dtype == np.float32
        assert image.max() == 1.0 and image.min() == 0.0
        tips = points_at_views(
            tips_in_axis_frame(component, GripPose(0, 0, 0), -5.0), np.radians([angle]), np.zeros((1, 2))
        )[0]
        for tip in tips:
            u, v = camera.project(tip + (0.0, 1.0, 0.0))  # on the pin's axis, 1 mm above the tip
            assert image[int(v) - y0, int(u) - x0] == 0.0
            u, v = camera.project(tip + (0.0, -0.2, 0.0))  # below the tip: backlight
            assert image[int(v) - y0, int(u) - x0] == 1.0


def test_rendered_edges_agree_with_the_analytic_projection(default_rig):
    from rig.harness import measure
    from rig.render import RenderSettings

    result = measure(default_rig, RenderSettings(spp=64), rows=8, angles_deg=(0.0, 61.0))
    assert result["edges"] >= 12
    assert result["max_abs_bias_px"] <= 0.005
    assert result["std_px"] <= 0.015


def test_a_grey_offset_would_be_seen_by_the_edge_check():
    """The estimator the check relies on is exact on an ideal box-filtered edge, so a real
    silhouette shift cannot hide behind it."""
    from rig.harness import area_sum_edge

    u = np.arange(100) + 0.5
    for edge in (40.25, 40.9, 41.0):
        row = np.clip(edge - (u - 0.5), 0.0, 1.0)  # background left of the edge
        assert area_sum_edge(row, 0, edge, background_left=True) == pytest.approx(edge, abs=1e-12)
        assert area_sum_edge(1.0 - row, 0, edge, background_left=False) == pytest.approx(edge, abs=1e-12)


def test_sensor_scale_noise_and_clipping():
    sensor = SensorSpec(bit_depth=12, exposure=0.5, full_well_e=20000.0, read_noise_e=3.0)
    rng = np.random.default_rng(0)
    dn = to_digital(np.ones((200, 200)), sensor, rng)
    assert dn.dtype == np.uint16
    expected = background_dn(sensor)
    assert abs(dn.mean() - expected) < 0.5
    # shot noise: variance of the electrons is their mean
    sigma_e = math.sqrt(0.5 * 20000 + 9.0)
    assert dn.std() == pytest.approx(sigma_e * sensor.gain_dn_per_e, rel=0.03)
    assert to_digital(np.full((4, 4), 5.0), sensor, rng).max() == 4095
    quiet = SensorSpec(shot_noise=False, read_noise_e=0.0, bit_depth=8)
    assert np.array_equal(to_digital(np.array([[0.0, 1.0]]), quiet, rng), [[0, round(0.8 * 255)]])


def test_distortion_round_trip(default_rig):
    camera = Camera.from_spec(default_rig)
    coeffs = (-0.05, 0.01, 1e-4, -2e-4, 0.0)
    uv = np.array([[10.0, 20.0], [640.0, 480.0], [1200.0, 900.0]])
    distorted = distort_points(camera, coeffs, uv)
    assert not np.allclose(distorted[[0, 2]], uv[[0, 2]])
    assert np.allclose(undistort_points(camera, coeffs, distorted), uv, atol=1e-6)


def test_truth_tangents_and_tips_follow_the_geometry(quiet_rig):
    camera = Camera.from_spec(quiet_rig)
    component = load_component("table1-2pin")
    grip = GripPose(0.3, -0.2, 0.005)
    view = view_truth(camera, component, grip, -5.0, 0.7, (0.004, -0.001))
    tips = points_at_views(tips_in_axis_frame(component, grip, -5.0), np.array([0.7]), np.array([[0.004, -0.001]]))[0]
    centre_c = np.array([0.0, -camera.distance_to_axis_mm])
    for pin, tip, spec in zip(view, tips, component.pins):
        assert np.allclose(pin["tip_mm"], tip)
        assert np.allclose(pin["tip_center_uv"], camera.project(tip))
        assert pin["edges_L_uv"][0][0] < pin["tip_center_uv"][0] < pin["edges_L_uv"][1][0]
        for t in tangent_points(camera, tip[[0, 2]], spec.diameter_mm / 2):
            radius = t - tip[[0, 2]]
            assert np.linalg.norm(radius) == pytest.approx(spec.diameter_mm / 2, abs=1e-12)
            assert abs(np.dot(radius, t - centre_c)) < 1e-9  # tangent: radius _|_ ray
        # the lowest silhouette point is below the tip centre's image (the near rim)
        assert pin["tip_bottom_uv"][1] > pin["tip_center_uv"][1]


def test_rig_mesh_writes_watertight_ply(tmp_path, capsys):
    import trimesh

    from rig.cli import main

    assert main(["mesh", "--component", "table1-2pin", "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.glob("*.ply"))
    assert names == ["body.ply", "pin_P1.ply", "pin_P2.ply"]
    pin = trimesh.load(tmp_path / "pin_P1.ply")
    assert pin.is_watertight
    assert pin.bounds[0][1] == pytest.approx(-5.0)  # the tip at the rig's grip.tip_y_mm
    assert "watertight True" in capsys.readouterr().out
