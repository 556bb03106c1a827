"""Thin-lens defocus: the principal point honoured, blur circles as the thin-lens formula says.

The expected blur circle is the thin-lens geometry (docs/specs.md, "Defocus"); the measured one
comes from the rendered edge-spread function by moments, which knows nothing of lenses: a
uniform disk of diameter c has a line-spread function of variance c^2 / 16, and the differences
of pixel-integrated edge values add 1/6 px^2 (two unit boxes).
"""

import math

import numpy as np
import pytest

from rig.cli import main
from rig.core import BodySpec, ComponentSpec, PinSpec, UsageError, load_rig
from rig.render import MitsubaRenderer, RenderSettings
from rig.sim import GripPose, describe_scene, part_to_axis

PIN_RADIUS_MM = 1.0
# (x, z) mm in the component frame: at shaft angle 0 the pins stand 109, 115 and 131 mm from the lens
PINS_XZ_MM = ((-8.0, -12.0), (0.0, -6.0), (8.0, 10.0))
PRINCIPAL_POINT_PX = (600.3, 470.77)  # off the centre and off the half-pixel grid


def _depths_part(pins_xz=PINS_XZ_MM) -> ComponentSpec:
    pins = [
        PinSpec(name=f"P{i + 1}", x_mm=x, z_mm=z, diameter_mm=2 * PIN_RADIUS_MM, length_mm=8.0)
        for i, (x, z) in enumerate(pins_xz)
    ]
    body = BodySpec(center_mm=(0.0, 0.0), size_mm=(20.0, 26.0), height_mm=3.0)
    return ComponentSpec(name="depths", pins=pins, body=body)


def _rig(f_number: float, principal_point=PRINCIPAL_POINT_PX):
    rig = load_rig("default")
    camera = rig.camera.model_copy(update={"f_number": f_number, "principal_point_px": principal_point})
    return rig.model_copy(update={"camera": camera})


def _left_tangent(rig, x_mm: float, z_mm: float) -> tuple[float, float]:
    """(u px, depth mm) of the point where the line of sight grazes the pin's left side."""
    cam = rig.camera
    depth = cam.distance_to_axis_mm + z_mm
    reach = math.hypot(x_mm, depth)
    tx, tz = x_mm - PIN_RADIUS_MM * depth / reach, depth + PIN_RADIUS_MM * x_mm / reach
    return cam.principal_point[0] + cam.focal_length_mm / (cam.pixel_pitch_um * 1e-3) * tx / tz, tz


def _edge_profile(renderer, rig, u: float, rows: int = 32) -> tuple[int, np.ndarray]:
    """(first column, the mean over 32 rows about line L of a 32-px window across the edge)."""
    x0, y0 = int(u) - 16, int(rig.camera.principal_point[1]) - rows // 2
    return x0, renderer.render((x0, y0, 32, rows), seed=1).mean(axis=0)


@pytest.fixture(scope="module")
def depths_f8():
    rig = _rig(8.0)
    scene = describe_scene(_depths_part(), rig, sections=512)
    renderer = MitsubaRenderer(scene, RenderSettings(spp=1024), verbose=False)
    renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), 0.0))
    return rig, renderer


@pytest.mark.render
def test_blur_circle_diameters_match_the_thin_lens_formula_at_three_depths(depths_f8):
    rig, renderer = depths_f8
    cam = rig.camera
    f_camera, s_f, pitch = cam.focal_length_mm, cam.distance_to_axis_mm, cam.pixel_pitch_um * 1e-3
    f_lens = 1.0 / (1.0 / f_camera + 1.0 / s_f)  # the thin lens that images s_f onto the sensor at F
    aperture = f_lens / cam.f_number
    measured, expected = [], []
    for x, z in PINS_XZ_MM:
        u, depth = _left_tangent(rig, x, z)
        _, profile = _edge_profile(renderer, rig, u)
        lsf = profile[:-1] - profile[1:]  # background left, pin right: the ESF falls
        assert lsf.sum() == pytest.approx(1.0, abs=1e-3)  # the whole edge is inside the window
        cols = np.arange(lsf.size)
        mean = (lsf * cols).sum() / lsf.sum()
        variance = (lsf * (cols - mean) ** 2).sum() / lsf.sum()
        measured.append(4.0 * math.sqrt(variance - 1.0 / 6.0))
        # image of the point at `depth` lies f_lens depth / (depth - f_lens) behind the lens
        image_dist = f_lens * depth / (depth - f_lens)
        expected.append(aperture * abs(f_camera - image_dist) / image_dist / pitch)
    assert min(expected) > 2.0  # blur of pixels, as at f/8 on this rig
    np.testing.assert_allclose(measured, expected, rtol=0.05)
    assert len({round(c, 1) for c in measured}) == 3  # different depths, different blur


@pytest.mark.render
def test_defocused_edges_stay_where_the_pinhole_projects_them(depths_f8):
    # a symmetric blur leaves the area-based position of an isolated straight edge where it was
    rig, renderer = depths_f8
    for x, z in PINS_XZ_MM:
        u, _ = _left_tangent(rig, x, z)
        x0, profile = _edge_profile(renderer, rig, u)
        assert x0 + profile.sum() == pytest.approx(u, abs=0.01)


@pytest.mark.render
@pytest.mark.parametrize("principal_point", [PRINCIPAL_POINT_PX, (640.0, 480.0), (655.5, 490.0)])
def test_an_in_focus_thin_lens_images_edges_where_the_pinhole_does(principal_point):
    part = _depths_part(((0.0, 0.0), (9.0, 12.0)))
    edges = {}
    for f_number in (0.0, 8.0):
        rig = _rig(f_number, principal_point)
        renderer = MitsubaRenderer(describe_scene(part, rig, sections=512), RenderSettings(spp=256), verbose=False)
        renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), 0.0))
        u, _ = _left_tangent(rig, 0.0, 0.0)
        x0, y0 = int(u) - 8, int(principal_point[1]) - 8
        image = renderer.render((x0, y0, 16, 16), seed=3)
        edges[f_number] = x0 + image.sum(axis=1, dtype=np.float64)  # per row, background on the left
        assert edges[f_number] == pytest.approx(u, abs=0.02)
    np.testing.assert_allclose(edges[8.0], edges[0.0], atol=0.01)


@pytest.mark.render
def test_native_thin_lens_matches_the_ray_method_on_the_half_pixel_grid():
    rig, part = _rig(8.0, (655.5, 490.0)), _depths_part()
    scene = describe_scene(part, rig, sections=512)
    u, _ = _left_tangent(rig, *PINS_XZ_MM[0])
    window = (int(u) - 16, 474, 32, 16)
    profiles = []
    for method in ("ray", "native"):
        renderer = MitsubaRenderer(scene, RenderSettings(spp=256, method=method, sampling="full"), verbose=False)
        renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), 0.0))
        profiles.append(renderer.render(window, seed=2).mean(axis=0))
    np.testing.assert_allclose(profiles[1], profiles[0], atol=0.02)


def test_native_thin_lens_refuses_a_principal_point_off_the_half_pixel_grid():
    scene = describe_scene(_depths_part(), _rig(8.0), sections=16)
    with pytest.raises(UsageError, match="half-pixel grid"):
        MitsubaRenderer(scene, RenderSettings(spp=4, method="native", sampling="full"), verbose=False)


@pytest.mark.render
def test_rig_validate_runs_on_the_default_rig_at_f8(tmp_path):
    text = (load_rig("default")._path).read_text()
    assert "\nf_number = 0.0 " in text
    rig_file = tmp_path / "f8.toml"
    rig_file.write_text(text.replace("\nf_number = 0.0 ", "\nf_number = 8.0 "))
    args = ["validate", "--component", "table1-2pin", "--rig", str(rig_file), "--trials", "2", "--spp", "4"]
    assert main([*args, "--out", str(tmp_path / "set")]) == 0
