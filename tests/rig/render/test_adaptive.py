"""Adaptive pixel sampling: the image of full sampling, with far fewer rays."""

import math
from pathlib import Path

import numpy as np
import pytest

from rig.core import AxisSpec, ComponentSpec, UsageError, load_component, load_rig
from rig.data import check_manifest, image_path, read_png
from rig.sim import GripPose, crop_window, describe_scene, draw_trial, part_to_axis, trial_rng

pytestmark = pytest.mark.render

ROOT = Path(__file__).parents[3]


def _pair(component, rig, spp=16, sampler="multijitter"):
    from rig.render import MitsubaRenderer, RenderSettings

    scene = describe_scene(component, rig)
    return tuple(
        MitsubaRenderer(scene, RenderSettings(spp, sampler, sampling=mode), verbose=False)
        for mode in ("adaptive", "full")
    )


@pytest.fixture(scope="module")
def pair_2pin():
    rig = load_rig("default").model_copy(update={"axis": AxisSpec(tilt_deg=(0.3, -0.2))})
    component = load_component("table1-2pin")
    return component, rig, _pair(component, rig)


POSES = [(GripPose(0.2, -0.3, 0.01), 37.0, (0.002, 0.001)), (GripPose(0.0, 0.0, 0.0), 0.0, (0.0, 0.0))]


@pytest.mark.parametrize("pose", POSES)
def test_adaptive_gives_the_full_image_with_fewer_rays(pair_2pin, pose):
    component, rig, (adaptive, full) = pair_2pin
    window = crop_window(component, rig)
    for renderer in (adaptive, full):
        renderer.set_pose(part_to_axis(pose[0], math.radians(pose[1]), pose[2]))
        renderer.rays_traced = 0
    image = adaptive.render(window, seed=5)
    assert np.array_equal(image, full.render(window, seed=5))
    assert 0.0 < image.mean() < 1.0 and np.any((image > 0) & (image < 1))
    assert full.rays_traced == window[2] * window[3] * 16
    assert adaptive.rays_traced < full.rays_traced / 2.5  # 16 spp: the first pass is an eighth


def test_adaptive_crop_is_the_adaptive_full_frame_on_the_crop(pair_2pin):
    component, rig, (adaptive, full) = pair_2pin
    adaptive.set_pose(part_to_axis(GripPose(0.1, 0.2, -0.02), math.radians(128.0), (-0.001, 0.002)))
    frame = adaptive.render(None, seed=9)
    x0, y0, w, h = window = crop_window(component, rig)
    assert np.array_equal(adaptive.render(window, seed=9), frame[y0 : y0 + h, x0 : x0 + w])
    # a window at the sensor's corner and one cutting through the pins
    assert np.array_equal(adaptive.render((0, 0, 40, 30), seed=9), frame[:30, :40])
    cut = (x0 + 37, y0 - 25, 101, 53)
    assert np.array_equal(adaptive.render(cut, seed=9), frame[cut[1] : cut[1] + 53, cut[0] : cut[0] + 101])
    full.set_pose(part_to_axis(GripPose(0.1, 0.2, -0.02), math.radians(128.0), (-0.001, 0.002)))
    assert np.array_equal(frame, full.render(None, seed=9))


def test_the_geometry_catches_a_pin_thinner_than_the_first_pass_spacing():
    """A 2 um pin (0.05 px wide) slips between the first pass's samples in most rows: only the
    projected contour edges send those pixels to the full count."""
    pins = [{"name": "T", "x_mm": 0.7, "z_mm": 0.0, "diameter_mm": 0.002, "length_mm": 8.0}]
    body = {"center_mm": [0.0, 0.0], "size_mm": [2.0, 2.0], "height_mm": 1.0}
    component = ComponentSpec.model_validate({"name": "thin", "pins": pins, "body": body})
    rig = load_rig("default").model_copy(update={"axis": AxisSpec(tilt_deg=(0.3, -0.2))})
    adaptive, full = _pair(component, rig, spp=64)
    pose = part_to_axis(GripPose(0.0, 0.0, 0.0), math.radians(20.0))
    adaptive.set_pose(pose)
    full.set_pose(pose)
    window = (560, 380, 200, 100)  # the pin's lower shaft
    reference = full.render(window, seed=2)
    touched = reference < 1.0
    assert touched.sum() >= 100  # the pin crosses every row
    low, high = adaptive._trace_pixels(*_pixels(window), _first(adaptive), 2, reduce=("min", "max"))
    missed = touched.ravel() & (low == high)
    assert missed.sum() > touched.sum() / 2  # the first pass alone sees most of them as backlight
    assert np.array_equal(adaptive.render(window, seed=2), reference)


def _pixels(window):
    x0, y0, w, h = window
    v, u = np.mgrid[y0 : y0 + h, x0 : x0 + w]
    return u.ravel(), v.ravel()


def _first(renderer):
    from rig.render._mitsuba import first_pass_samples

    return first_pass_samples(renderer.settings)


@pytest.mark.parametrize("sampler,spp", [("stratified", 16), ("independent", 10)])
def test_every_ray_sampler_gives_the_full_image(pair_2pin, sampler, spp):
    component, rig, _ = pair_2pin
    adaptive, full = _pair(component, rig, spp=spp, sampler=sampler)
    window = crop_window(component, rig)
    for renderer in (adaptive, full):
        renderer.set_pose(part_to_axis(GripPose(0.0, 0.1, 0.0), math.radians(75.0)))
    assert np.array_equal(adaptive.render(window, seed=3), full.render(window, seed=3))


def test_a_thin_lens_blur_widens_the_full_count():
    rig = load_rig("default")
    camera = rig.camera.model_copy(update={"f_number": 2.0, "focus_distance_mm": 115.0})
    rig = rig.model_copy(update={"camera": camera})
    component = load_component("table1-2pin")
    try:
        adaptive, full = _pair(component, rig)
    except RuntimeError as exc:  # the thin-lens sensor is built with options it refuses (a separate fix)
        if "thinlens" not in str(exc):
            raise
        pytest.skip(f"the thin-lens sensor does not load: {str(exc).splitlines()[0]}")
    window = crop_window(component, rig)
    for renderer in (adaptive, full):
        renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), math.radians(15.0)))
        renderer.rays_traced = 0
    image = adaptive.render(window, seed=4)
    assert np.array_equal(image, full.render(window, seed=4))
    assert adaptive.rays_traced < full.rays_traced


def test_the_committed_regression_set_renders_to_its_pngs_adaptively():
    """tests/data/regress-4pin was rendered on main with every pixel at 64 spp (noise-free sensor):
    adaptive sampling gives the same digital numbers, view for view."""
    from rig.core import round_trip
    from rig.data import truth_payload
    from rig.render import MitsubaRenderer, RenderSettings, render_view
    from rig.sim import Camera

    folder = ROOT / "tests/data/regress-4pin"
    manifest = check_manifest(folder)
    settings = manifest["settings"]
    component = ComponentSpec.model_validate(settings["component"])
    rig = load_rig(ROOT / "tests/data/regress-4pin.rig.toml")
    assert type(rig).model_validate(settings["rig"]) == rig
    renderer = MitsubaRenderer(describe_scene(component, rig), RenderSettings(64), verbose=False)
    if renderer.variant != settings["render"]["variant"]:
        pytest.skip(f"rendered with {settings['render']['variant']}, this machine renders with {renderer.variant}")
    commanded = np.deg2rad(settings["commanded_deg"])
    truth = round_trip(truth_payload(component, rig, commanded, settings["seed"], settings["trials"]))
    camera, window, seed = Camera.from_spec(rig), tuple(settings["window_px"]), settings["seed"]
    for trial, view in ((0, 0), (1, 5)):
        dn, _ = render_view(renderer, rig, camera, truth["trials"][trial], window, seed, trial, view)
        assert np.array_equal(dn, read_png(folder / image_path(trial, view)))


def test_settings_refuse_an_unknown_sampling_and_adaptive_native():
    from rig.render import RenderSettings

    with pytest.raises(UsageError, match="sampling 'some' is not one of adaptive, full"):
        RenderSettings(sampling="some").check()
    with pytest.raises(UsageError, match="adaptive sampling needs the ray method"):
        RenderSettings(64, "multijitter", "native").check()
    RenderSettings(64, "multijitter", "native", "box", "full").check()


def test_a_dp15_view_at_the_default_settings_is_the_full_render_with_an_eighth_of_the_rays():
    component, rig = load_component("dp15"), load_rig("default")
    adaptive, full = _pair(component, rig, spp=64)
    d = draw_trial(component, rig, np.deg2rad(rig.shooting.angles_deg), trial_rng(0, 0))
    window = crop_window(component, rig)
    for renderer in (adaptive, full):
        renderer.set_pose(part_to_axis(d.grip, d.true_angles_rad[1], d.runout_mm[1]))
    assert np.array_equal(adaptive.render(window, seed=1), full.render(window, seed=1))
    assert adaptive.rays_traced * 8 <= full.rays_traced


def test_posing_moves_the_rays_and_gives_the_image_of_the_posed_meshes(pair_2pin):
    """The ray method poses the part by turning the rays into the component frame; a scene whose
    meshes are posed beforehand (in double, as loaded: float32), imaged at the identity pose, is the
    same image up to round-off: a pixel differs by at most one of its samples, and few do."""
    import dataclasses

    from rig.render import MitsubaRenderer, RenderSettings

    component, rig, (adaptive, full) = pair_2pin
    pose = part_to_axis(GripPose(0.2, -0.3, 0.01), math.radians(37.0), (0.002, 0.001))
    scene = describe_scene(component, rig)
    posed = {name: (v.astype(np.float32) @ pose[:3, :3].T + pose[:3, 3], f) for name, (v, f) in scene.meshes.items()}
    reference = MitsubaRenderer(dataclasses.replace(scene, meshes=posed), RenderSettings(16), verbose=False)
    reference.set_pose(np.eye(4))
    window = crop_window(component, rig)
    loaded = [np.array(shape.vertex_positions_buffer()) for shape in full.scene.shapes()]
    full.set_pose(pose)
    image, expected = full.render(window, seed=5), reference.render(window, seed=5)
    still = [np.array(shape.vertex_positions_buffer()) for shape in full.scene.shapes()]
    assert len(still) == len(component.pins) + 1 and all(map(np.array_equal, loaded, still))  # the meshes stay
    partial = np.count_nonzero((expected > 0) & (expected < 1))
    assert partial > 400
    differ = image != expected
    assert np.count_nonzero(differ) * 100 < partial
    assert np.all(np.abs(image - expected) <= 1 / 16 + 1e-6)
