"""Diffraction in the renderer: rendered edges against the Airy edge-spread function computed here.

The expected profiles are computed independently of :mod:`rig.sim._optics`: the Airy pattern
[2 J1(x)/x]^2 normalised by numerical integration, the energy beyond a straight edge at distance
d integrated over the half-plane in polar coordinates (2 r arccos(d / r) per radius), and the
pixel's box by Simpson's rule.  Truth is the cylinder's silhouette from its radius and distance.
"""

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad, simpson
from scipy.special import j1

from rig.core import ComponentSpec, OpticsSpec, load_rig
from rig.sim import GripPose, part_to_axis

pytestmark = pytest.mark.render

ROOT = Path(__file__).parents[3]

F_NUMBER = 8.0
WAVELENGTH_MM = 0.00055
OUTER_PX = 600.0  # the half-plane integrals run to here; the Airy tail beyond is added in closed form


def _rig(focus_mm: float, optics=None):
    rig = load_rig("default")
    camera = rig.camera.model_copy(update={"f_number": F_NUMBER, "focus_distance_mm": focus_mm})
    return rig.model_copy(update={"camera": camera, "optics": optics or OpticsSpec(diffraction=True)})


def _part(pins) -> ComponentSpec:
    body = {"center_mm": [0.0, 0.0], "size_mm": [19.0, 19.0], "height_mm": 1.0}
    return ComponentSpec.model_validate({"name": "edges", "pins": pins, "body": body})


def _silhouette_px(rig, x_mm: float, radius_mm: float) -> tuple[float, float]:
    """(left, right) image columns of a cylinder at (x, z = 0) parallel to the image's columns:
    the tangent planes through the optical centre, Lz in front of the axis."""
    lz, f_px = rig.camera.distance_to_axis_mm, rig.camera.focal_length_mm / (rig.camera.pixel_pitch_um * 1e-3)
    centre = math.atan2(x_mm, lz)
    half = math.asin(radius_mm / math.hypot(x_mm, lz))
    return tuple(rig.camera.principal_point[0] + f_px * math.tan(centre + s * half) for s in (-1, 1))


def _lambda_n_px(rig) -> float:
    """lambda N_w in px, N_w = F / D: the camera constant over the pupil of the lens focused at s_f."""
    cam = rig.camera
    focal = cam.focal_length_mm * cam.focus_distance_mm / (cam.focal_length_mm + cam.focus_distance_mm)
    return WAVELENGTH_MM * cam.focal_length_mm / (focal / cam.f_number) / (cam.pixel_pitch_um * 1e-3)


@functools.cache
def _beyond_edge(lam_n_px: float):
    """d (px) -> the Airy pattern's energy beyond a straight edge at distance d >= 0 from its centre."""

    def airy(r):
        x = math.pi * r / lam_n_px
        return (2 * j1(x) / x) ** 2 if x > 1e-9 else 1.0

    def integral(f, start):
        steps = np.arange(start, OUTER_PX, 4 * lam_n_px)
        return sum(quad(f, a, min(a + 4 * lam_n_px, OUTER_PX), limit=200)[0] for a in steps)

    # beyond OUTER_PX the pattern averages 4 / (pi x^3) over its rings
    tail = 4 / math.pi * (lam_n_px / math.pi) ** 3
    norm = integral(lambda r: 2 * math.pi * r * airy(r), 0.0) + 2 * math.pi * tail / OUTER_PX
    distances = np.linspace(0.0, 14.0, 281)
    beyond = [
        (integral(lambda r, d=d: 2 * r * math.acos(min(1.0, d / r)) * airy(r), d) + math.pi * tail / OUTER_PX) / norm
        for d in distances
    ]
    return distances, np.array(beyond)


def _pixel_values(lam_n_px: float, edges_px, centres_px) -> np.ndarray:
    """Expected values of pixels centred at ``centres_px`` of a profile that is bright between
    consecutive pairs of ``edges_px`` (ideal step image, backlight 1), convolved with the Airy
    pattern and the pixel's box."""
    distances, beyond = _beyond_edge(lam_n_px)

    def bright_side(d):  # the energy of a point at signed distance d on the bright side of one edge
        return np.where(
            d >= 0, 1 - np.interp(d, distances, beyond, right=0.0), np.interp(-d, distances, beyond, right=0.0)
        )

    t = np.linspace(-0.5, 0.5, 41)
    x = np.asarray(centres_px, float)[:, None] + t
    value = np.zeros_like(x)
    for rise, fall in zip(edges_px[::2], edges_px[1::2]):
        value += bright_side(x - rise) - bright_side(x - fall)
    return simpson(value, x=t, axis=1)


def _render(component, rig, window, spp=64, sampling="full", seed=7):
    from rig.render import MitsubaRenderer, RenderSettings
    from rig.sim import describe_scene

    renderer = MitsubaRenderer(describe_scene(component, rig), RenderSettings(spp, sampling=sampling), verbose=False)
    renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), 0.0))
    return renderer, renderer.render(window, seed)


@pytest.fixture(scope="module")
def isolated_edges():
    """Both edges of a 6 mm pin, 20 mm long, focused on its silhouette: each edge is far from
    everything else.  (the rig, the edges' columns, the windows' first columns, the renders)"""
    radius = 3.0
    lz = 121.0
    rig = _rig(focus_mm=lz - radius**2 / lz)  # the tangent points' depth: in focus
    component = _part([{"name": "E", "x_mm": 0.0, "z_mm": 0.0, "diameter_mm": 2 * radius, "length_mm": 20.0}])
    edges = _silhouette_px(rig, 0.0, radius)
    starts = [int(e) - 24 for e in edges]
    images = [_render(component, rig, (x0, 100, 48, 500))[1] for x0 in starts]
    return rig, edges, starts, images


def test_an_isolated_edge_has_the_airy_edge_spread_function(isolated_edges):
    rig, (_, edge), (_, x0), (_, image) = isolated_edges
    centres = x0 + np.arange(image.shape[1]) + 0.5
    # bright right of the edge: the pin covers the left
    expected = _pixel_values(_lambda_n_px(rig), [edge, 1e9], centres)
    rendered = image.mean(axis=0)
    assert np.max(np.abs(rendered - expected)) <= 0.01
    # the blur is there: the pixels next to the edge are far from the pinhole's 0 and 1
    near = np.abs(centres - edge) < 1.5
    assert np.max(np.abs(rendered[near] - np.clip(centres[near] - edge + 0.5, 0, 1))) > 0.05


def test_a_horizontal_edge_has_the_airy_edge_spread_function_too():
    """The body's far bottom edge (a 19 mm box, its bottom face 3 mm above plane A seen from below):
    the kernel's y is sampled from the quantiles at x, not the marginal; it holds within 1 % too."""
    depth = 121.0 + 9.5  # the far bottom edge: the silhouette's lower boundary
    rig = _rig(focus_mm=depth)
    component = _part([{"name": "P", "x_mm": 8.0, "z_mm": 8.0, "diameter_mm": 0.6, "length_mm": 8.0}])
    f_px = rig.camera.focal_length_mm / (rig.camera.pixel_pitch_um * 1e-3)
    edge = rig.camera.principal_point[1] - f_px * (rig.grip.tip_y_mm + 8.0) / depth
    y0 = int(edge) - 24
    _, image = _render(component, rig, (600, y0, 80, 48))
    centres = y0 + np.arange(48) + 0.5
    expected = _pixel_values(_lambda_n_px(rig), [edge, 1e9], centres)  # the backlight below the edge
    assert np.max(np.abs(image.mean(axis=1) - expected)) <= 0.01


def test_an_isolated_edge_keeps_its_position(isolated_edges):
    """The dark area of each row of the 48 px windows (levels 0 and 1): over the 1000 rows of both
    edges the mean is the silhouette to 0.005 px (the Monte Carlo spread of a row is about 0.04 px
    at 64 spp, from the core's samples, so the mean's standard error is about 0.001 px)."""
    _, (left, right), (x_left, x_right), (image_left, image_right) = isolated_edges
    dark_left = (1.0 - image_left.astype(np.float64)).sum(axis=1)  # the pin fills the window's right
    dark_right = (1.0 - image_right.astype(np.float64)).sum(axis=1)  # ... and its left
    errors = np.concatenate((x_left + 48 - dark_left - left, x_right + dark_right - right))
    assert np.std(errors) / math.sqrt(len(errors)) < 0.0025
    assert abs(float(np.mean(errors))) <= 0.005


def test_the_tail_adds_no_render_noise():
    """Two seeds of an isolated edge's window: beyond the core's reach (the first dark ring, about
    1.3 px) a pixel's value varies only by the edge pixels' first-pass spread that the tail carries
    there (up to about 1.5e-3 at 64 spp); sampled by rays, as the core is, the tail gave about 1e-2
    at 2.5 to 10 px from the edge."""
    radius, lz = 3.0, 121.0
    rig = _rig(focus_mm=lz - radius**2 / lz)
    component = _part([{"name": "E", "x_mm": 0.0, "z_mm": 0.0, "diameter_mm": 2 * radius, "length_mm": 20.0}])
    edge = _silhouette_px(rig, 0.0, radius)[1]
    x0 = int(edge) - 4
    renderer, first = _render(component, rig, (x0, 300, 24, 200), seed=1)
    second = renderer.render((x0, 300, 24, 200), 2)
    distance = x0 + np.arange(24) + 0.5 - edge
    spread = (second.astype(np.float64) - first).std(axis=0) / math.sqrt(2)
    near = np.abs(distance) < 1.0
    assert np.all(spread[near] > 0.005)  # the edge's pixels: the core's Monte Carlo spread
    assert np.all(spread[(distance > 2.5) & (distance < 10)] < 0.002)


def test_two_edges_a_few_pixels_apart_are_biased_as_the_convolution_predicts():
    """A 3 px gap between two pins, 20 mm long: the blurred slit is dimmer than the backlight, so the
    half-level crossings of its profile (the mean of 500 rows) move inwards; the render's move is
    the independently convolved profile's."""
    radius, lz = 1.0, 121.0
    rig = _rig(focus_mm=lz - radius**2 / lz)
    gap_mm = 3 * 0.0048 * lz / 16.0  # 3 px at the axis
    left_x, right_x = -(radius + gap_mm / 2), radius + gap_mm / 2
    component = _part(
        [
            {"name": "L", "x_mm": left_x, "z_mm": 0.0, "diameter_mm": 2 * radius, "length_mm": 20.0},
            {"name": "R", "x_mm": right_x, "z_mm": 0.0, "diameter_mm": 2 * radius, "length_mm": 20.0},
        ]
    )
    rise = _silhouette_px(rig, left_x, radius)[1]
    fall = _silhouette_px(rig, right_x, radius)[0]
    x0 = int(rise) - 10
    window = (x0, 100, 24, 500)
    _, image = _render(component, rig, window)
    centres = x0 + np.arange(window[2]) + 0.5
    expected = _pixel_values(_lambda_n_px(rig), [rise, fall], centres)
    rendered = image.mean(axis=0)
    assert np.max(np.abs(rendered - expected)) <= 0.01

    def crossings(profile):  # the level-0.5 crossings, linear between pixel centres: (rising, falling)
        above = profile >= 0.5
        out = []
        for i in (np.flatnonzero(~above[:-1] & above[1:])[0], np.flatnonzero(above[:-1] & ~above[1:])[-1]):
            out.append(centres[i] + (0.5 - profile[i]) / (profile[i + 1] - profile[i]))
        return np.array(out)

    predicted = crossings(expected) - [rise, fall]
    measured = crossings(rendered.astype(np.float64)) - [rise, fall]
    assert predicted[0] > 0.03 and predicted[1] < -0.03  # the crossings move inwards, by 0.05 px
    assert np.max(np.abs(measured - predicted)) <= 0.01


def test_adaptive_sampling_gives_the_full_image_with_diffraction():
    radius = 1.0
    rig = _rig(focus_mm=121.0)
    component = _part([{"name": "A", "x_mm": 0.0, "z_mm": 0.0, "diameter_mm": 2 * radius, "length_mm": 8.0}])
    window = (560, 590, 160, 40)  # the tip's end and its shaft
    adaptive, image = _render(component, rig, window, spp=16, sampling="adaptive")
    full, reference = _render(component, rig, window, spp=16, sampling="full")
    assert np.array_equal(image, reference)
    # a crop of the window is the same pixels; so is the same render again
    assert np.array_equal(adaptive.render((600, 600, 30, 20), 7), image[10:30, 40:70])
    assert np.array_equal(adaptive.render(window, 7), image)


def test_a_crop_with_diffraction_is_the_full_frame_on_the_crop():
    """The tail reaches about 38 px: a window's pixels are still the full frame's, at the sensor's
    corner (where the tail's source repeats the outermost pixels) and cutting through the part."""
    rig = _rig(focus_mm=121.0)
    component = _part(
        [
            {"name": "A", "x_mm": 0.0, "z_mm": 0.0, "diameter_mm": 2.0, "length_mm": 8.0},
            {"name": "B", "x_mm": -21.0, "z_mm": 0.0, "diameter_mm": 2.0, "length_mm": 30.0},
        ]
    )
    renderer, frame = _render(component, rig, None, spp=16, sampling="adaptive", seed=3)
    assert np.any(frame[:30, :40] < 0.5)  # pin B reaches the sensor's top left corner
    for x0, y0, w, h in ((0, 0, 40, 30), (20, 0, 100, 20), (600, 560, 101, 53), (1230, 930, 50, 30)):
        assert np.array_equal(renderer.render((x0, y0, w, h), 3), frame[y0 : y0 + h, x0 : x0 + w])


def test_diffraction_changes_nothing_when_off_and_needs_the_ray_method():
    from rig.core import UsageError
    from rig.render import MitsubaRenderer, RenderSettings
    from rig.sim import describe_scene

    component = _part([{"name": "A", "x_mm": 0.0, "z_mm": 0.0, "diameter_mm": 2.0, "length_mm": 8.0}])
    window = (650, 520, 24, 8)
    _, plain = _render(component, _rig(121.0, OpticsSpec()), window, spp=16)
    _, blurred = _render(component, _rig(121.0), window, spp=16)
    assert not np.array_equal(plain, blurred)
    with pytest.raises(UsageError, match="diffraction needs the ray render method"):
        MitsubaRenderer(describe_scene(component, _rig(121.0)), RenderSettings(16, method="native", sampling="full"))


def test_a_dataset_records_the_backlight_and_its_images_carry_it(tmp_path):
    """``rig render``'s path with a stand-in renderer that sees only the backlight: the manifest
    records ``[backlight]``, truth.json does not change, and the PNGs hold field x background + glare."""
    from rig.core import BacklightSpec, load_component
    from rig.data import image_path, read_json, read_png
    from rig.render import render_dataset
    from rig.sim import background_dn, crop_window, illumination_field, veiling_glare

    class Backlight:
        def set_pose(self, part_to_axis_m):
            pass

        def render(self, window, seed):
            return np.ones((window[3], window[2]), np.float32)

    quiet = load_rig(ROOT / "tests/data/regress-4pin.rig.toml")
    lit = quiet.model_copy(update={"backlight": BacklightSpec(falloff_at_corner=0.2, veiling_glare_fraction=0.02)})
    component = load_component("table1-2pin")
    for name, rig in (("plain", quiet), ("lit", lit)):
        render_dataset(
            component,
            rig,
            tmp_path / name,
            trials=1,
            commanded_deg=[0.0, 45.0],
            progress=False,
            renderer_factory=lambda scene, settings, variant: Backlight(),
        )
    manifest = read_json(tmp_path / "lit" / "manifest.json")
    assert manifest["settings"]["rig"]["backlight"]["falloff_at_corner"] == 0.2
    assert read_json(tmp_path / "lit" / "truth.json") == read_json(tmp_path / "plain" / "truth.json")
    window = crop_window(component, lit)
    expected = (illumination_field(lit, window) + veiling_glare(lit)) * background_dn(lit.sensor)
    dn = read_png(tmp_path / "lit" / image_path(0, 1)).astype(np.float64)
    assert np.max(np.abs(dn - expected)) <= 0.5 + 1e-9  # the noise-free sensor rounds
    assert np.all(read_png(tmp_path / "plain" / image_path(0, 1)) == round(background_dn(quiet.sensor)))
