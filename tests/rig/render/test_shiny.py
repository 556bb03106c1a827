"""Shiny leads: the tin finish's spec, its render's edge bias against an independent smooth-conductor
computation, and adaptive sampling on a shiny render."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from rig.cli import main
from rig.core import PinSpec, load_rig
from rig.harness import measure
from rig.harness._check_render import check_component, check_rig
from rig.render import TIN_ETA, TIN_K, MitsubaRenderer, RenderSettings
from rig.sim import PIN_SECTIONS, GripPose, describe_scene, part_to_axis
from rig.sim._scene import BACKLIGHT_BEHIND_MM

PIN = {"name": "P1", "x_mm": 0.0, "z_mm": 0.0, "diameter_mm": 1.0, "length_mm": 8.0}


def test_the_finish_is_black_by_default_and_roughness_belongs_to_tin():
    assert PinSpec(**PIN).finish == "black"
    assert PinSpec(**PIN, finish="tin", roughness_alpha=0.1).roughness_alpha == 0.1
    with pytest.raises(ValidationError, match="roughness_alpha: must be 0 for a black finish"):
        PinSpec(**PIN, roughness_alpha=0.1)
    with pytest.raises(ValidationError, match="roughness_alpha: a tin finish needs"):
        PinSpec(**PIN, finish="tin")
    with pytest.raises(ValidationError, match="GGX alpha 1 is already a matte surface"):
        PinSpec(**PIN, finish="tin", roughness_alpha=1.5)


def test_roughness_without_tin_is_refused(capsys):
    assert main(["check-render", "--roughness", "0.1"]) == 2
    assert "--roughness is the tin finish's" in capsys.readouterr().err


def _fresnel_conductor(cos_i: np.ndarray, n: complex) -> np.ndarray:
    """Unpolarised reflectance of a conductor of complex index n (Born & Wolf's Fresnel equations)."""
    cos_t = np.sqrt(1 - (1 - cos_i**2) / n**2)
    rs = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    rp = (n * cos_i - cos_t) / (n * cos_i + cos_t)
    return (abs(rs) ** 2 + abs(rp) ** 2) / 2


def _smooth_rim_px(rig, radius_mm: float) -> tuple[float, float]:
    """(the inward edge bias of a mirror-smooth tin cylinder of ``radius_mm`` on the axis, px; the
    projected width of one mesh facet where the reflection leaves the backlight, px), from the
    geometry in the horizontal plane: a camera ray through column offset u hits the circle, is
    mirrored and sees the backlight rectangle (60 mm behind, its half-width) or not; the rim's
    reflectance integrated over u is the area-sum estimator's shift."""
    cam = rig.camera
    focal_px = cam.focal_length_mm / (cam.pixel_pitch_um * 1e-3)
    lz = cam.distance_to_axis_mm
    half_w = 1.5 * (lz + BACKLIGHT_BEHIND_MM) * (cam.resolution_px[0] / 2) / focal_px
    us = np.linspace(0.0, 1.01 * radius_mm / lz * focal_px, 200_001)
    d = np.stack((us / focal_px, np.ones_like(us)), axis=1)
    d /= np.linalg.norm(d, axis=1)[:, None]
    c = np.array([0.0, -lz])
    b = d @ c
    disc = b**2 - (c @ c - radius_mm**2)
    hit = disc > 0
    p = c + (-b - np.sqrt(np.where(hit, disc, 0.0)))[:, None] * d
    normal = p / radius_mm
    cos_i = np.clip(-(d * normal).sum(axis=1), 0.0, 1.0)
    mirrored = d + 2 * cos_i[:, None] * normal
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at_light = p[:, 0] + (BACKLIGHT_BEHIND_MM - p[:, 1]) / mirrored[:, 1] * mirrored[:, 0]
    seen = hit & (mirrored[:, 1] > 0) & (np.abs(x_at_light) < half_w)
    bias = float(np.sum(np.where(seen, _fresnel_conductor(cos_i, complex(TIN_ETA, TIN_K)), 0.0)) * (us[1] - us[0]))
    cutoff = np.argmax(seen)  # the rim's inner end
    facet_px = radius_mm * (2 * math.pi / PIN_SECTIONS) * cos_i[cutoff] * focal_px / lz
    return bias, facet_px


@pytest.mark.render
def test_a_nearly_smooth_tin_pin_moves_its_edge_inward_by_the_fresnel_rim():
    rig = load_rig("default")
    expected, facet_px = _smooth_rim_px(rig, 0.5)
    settings = RenderSettings(64, "multijitter", sampling="full")
    kwargs = {"rows": 4, "angles_deg": (0.0,), "pins": ((0.0, 0.0, 1.0),)}
    tin = measure(rig, settings, finish="tin", roughness_alpha=0.001, **kwargs)
    black = measure(rig, settings, **kwargs)
    assert abs(black["inward_px"]) <= 0.005
    assert expected > 0.3  # the rim is a sizeable part of a pixel: the check can tell
    # the mesh's facets turn the mirrored rays in steps: the rim's inner end is known to half a facet
    assert tin["inward_px"] == pytest.approx(expected, abs=facet_px / 2)


@pytest.mark.render
def test_rough_tin_still_narrows_every_edge_while_black_pins_stay_unbiased():
    rig = load_rig("default")
    settings = RenderSettings(16, "multijitter")
    kwargs = {"rows": 4, "angles_deg": (23.0,)}
    black = measure(rig, settings, **kwargs)
    tin = measure(rig, settings, finish="tin", roughness_alpha=0.4, **kwargs)
    assert abs(black["inward_px"]) <= 0.005
    assert tin["inward_edge_range_px"][0] > 0.0  # every edge moved into its pin
    assert tin["inward_px"] > 5 * tin["inward_std_px"] / math.sqrt(tin["samples"])  # the sign is not noise


@pytest.mark.render
def test_the_rays_reflections_agree_with_mitsubas_own_path_tracer():
    # mi.render's path integrator (emitter sampling and MIS) is a computation independent of the ray
    # method's BSDF-sampled reflections; 256 spp: the two differ by under 0.005 px over seeds 0-3
    rig = load_rig("default")
    kwargs = {"rows": 8, "angles_deg": (23.0, 61.0), "finish": "tin", "roughness_alpha": 0.2}
    native = measure(rig, RenderSettings(256, "multijitter", "native", "box", "full"), **kwargs)
    ray = measure(rig, RenderSettings(256, "multijitter", "ray", "box", "full"), **kwargs)
    assert native["inward_px"] > 0.1
    assert ray["inward_px"] == pytest.approx(native["inward_px"], abs=0.015)


@pytest.mark.render
def test_adaptive_sampling_gives_the_full_image_of_a_shiny_part():
    rig = check_rig(load_rig("default"))
    scene = describe_scene(check_component("tin", 0.2), rig)
    pose = part_to_axis(GripPose(0.0, 0.0, 0.0), math.radians(61.0))
    window = (300, 470, 680, 12)
    images = []
    for sampling in ("adaptive", "full"):
        renderer = MitsubaRenderer(scene, RenderSettings(16, sampling=sampling), verbose=False)
        renderer.set_pose(pose)
        images.append(renderer.render(window, seed=5))
    shiny = (images[1] > 0.0) & (images[1] < 1.0)
    assert shiny.sum() > 100  # the tin shows grey reflections, not only edges
    np.testing.assert_array_equal(images[0], images[1])
