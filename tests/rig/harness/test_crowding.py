"""The features stage under crowding, on rendered views at the occlusion-free angles.

DP15 (``rig validate --component dp15 --angles auto``, seed 0): three views the planner keeps
free, where the old crowding rule flagged a pin pair merged because the nominal prediction of one
pin (off by a few px against the common shift: the grip's offset and rotation move the pins
differently) reached into its neighbour's silhouette.  The 2x5 header: neighbouring silhouettes
2-6 px apart, closer than the default edge window, measured all the same.
"""

import dataclasses
import json

import numpy as np
import pytest

from pipeline.occlusion import GripBounds, grip_poses, silhouette_gap_px
from rig.cli import main
from rig.core import load_component, load_rig, round_trip
from rig.data import pipeline_entries, truth_payload
from rig.evaluate import manifest_calibration, part_model, view_features
from rig.harness import run_cell
from rig.sim import Camera, Scenario, commanded_angles, crop_window, describe_scene, focal_length_px


def _pin_edges_u(view_truth: dict) -> np.ndarray:
    """(N, 2) true left and right silhouette edges of every pin on line L, px."""
    return np.array([p["edges_L_uv"] for p in view_truth["pins"]])[:, :, 0]


def _gap_px(edges_u: np.ndarray, i: int, j: int) -> float:
    """The bright gap between pins i and j on line L, px (negative: overlap)."""
    (a_lo, a_hi), (b_lo, b_hi) = edges_u[i], edges_u[j]
    return float(max(b_lo - a_hi, a_lo - b_hi))


class Views:
    """Renders single views of seed 0 at ``--angles auto`` (as rig render would, bit for bit) and
    runs the features stage on them as rig estimate does."""

    def __init__(self, component_name: str, trials: int):
        from rig.render import MitsubaRenderer, RenderSettings  # Mitsuba loads here, on first render

        self.component, self.rig = load_component(component_name), load_rig("default")
        self.commanded = commanded_angles("auto", self.component, self.rig)
        self.truth = round_trip(truth_payload(self.component, self.rig, np.deg2rad(self.commanded), 0, trials))
        self.window = crop_window(self.component, self.rig)
        self.manifest = round_trip(pipeline_entries(self.component, self.rig, self.commanded, self.window))
        self.calibration = manifest_calibration(self.manifest)
        self.model = part_model(self.component, self.rig)
        settings = RenderSettings(spp=self.rig.render.spp, sampler=self.rig.render.sampler)
        self.renderer = MitsubaRenderer(describe_scene(self.component, self.rig), settings, verbose=False)

    def features(self, trial: int, view: int):
        from rig.render import render_view  # Mitsuba is loaded by the renderer

        camera, truth = Camera.from_spec(self.rig), self.truth["trials"][trial]
        dn, _ = render_view(self.renderer, self.rig, camera, truth, self.window, 0, trial, view)
        one_view = {**self.manifest, "commanded_deg": [self.commanded[view]]}
        return view_features([dn], one_view, self.calibration, self.model)[0]

    def index(self, name: str) -> int:
        return self.model.names.index(name)


@pytest.fixture(scope="module")
def dp15():
    return Views("dp15", 30)


@pytest.fixture(scope="module")
def header():
    return Views("header-2x5", 6)


# (trial, view, the pair the old rule merged): trial 1's grip rotation (1.17 deg) is outside the
# rig's 1 deg bound, trials 6 and 26 are inside it
FALSE_MERGES = [(1, 1, "A7", "B7"), (6, 2, "A8", "B7"), (26, 5, "A1", "B1")]


@pytest.mark.render
@pytest.mark.parametrize("trial, view, a, b", FALSE_MERGES)
def test_dp15_planned_views_merge_no_pin_and_measure_the_close_pair(dp15, trial, view, a, b):
    tt = dp15.truth["trials"][trial]
    vt = tt["views"][view]
    edges = _pin_edges_u(vt)
    i, j = dp15.index(a), dp15.index(b)
    gap = _gap_px(edges, i, j)
    # the planner was right: its gap at the true pose (true angle, true grip; runout aside) is the
    # truth's smallest gap, and the pair's silhouettes are > 3 px apart
    grip = tt["grip"]
    pose = np.array([[grip["offset_x_mm"], grip["offset_z_mm"], grip["rotation_rad"]]])
    c = dp15.component
    planned = silhouette_gap_px(
        c.layout_xz_mm,
        c.diameters_mm,
        dp15.rig.camera.distance_to_axis_mm,
        focal_length_px(dp15.rig),
        [vt["shaft_angle_rad"]],
        pose,
    )[0, 0]
    order = np.argsort(edges[:, 0])
    smallest = np.min(edges[order[1:], 0] - np.maximum.accumulate(edges[order, 1])[:-1])
    assert planned == pytest.approx(smallest, abs=0.1)  # runout moves the pins by 5 um (0.14 px) at most
    assert gap > 3.0
    features = dp15.features(trial, view)
    assert not features.merged.any() and not features.hidden.any()
    exact = np.array([p["tip_center_uv"] for p in vt["pins"]])
    assert features.valid[[i, j]].all()
    # the features' u noise on renders is about 0.009 px; an edge window holding a sample of the
    # neighbour would move the mid-line by tenths of a px
    np.testing.assert_allclose(features.tips_uv[[i, j], 0], exact[[i, j], 0], atol=0.05)


@pytest.mark.render
@pytest.mark.parametrize("trial, view", [(0, 3), (2, 5), (5, 4)])
def test_header_pins_a_few_px_apart_are_all_measured(header, trial, view):
    """Views whose closest silhouettes are 2.7-2.9 px apart (below the 5 px the default window
    needs): every pin measured, none merged, u within 0.05 px of the truth."""
    vt = header.truth["trials"][trial]["views"][view]
    edges = _pin_edges_u(vt)
    order = np.argsort(edges[:, 0])
    smallest = np.min(edges[order[1:], 0] - edges[order[:-1], 1])
    assert 2.5 < smallest < 3.0
    features = header.features(trial, view)
    exact = np.array([p["tip_center_uv"] for p in vt["pins"]])
    assert features.valid.all() and not features.merged.any()
    np.testing.assert_allclose(features.tips_uv[:, 0], exact[:, 0], atol=0.05)


def test_header_is_dense_at_its_planned_angles():
    """The shipped 2x5 header: 10 round pins of 0.64 mm at 2.54 mm; at the planned angles its
    neighbouring silhouettes keep the planner's 1 px over the whole grip box, and come closer than
    the 5 px that the default edge window needs."""
    part, rig = load_component("header-2x5"), load_rig("default")
    assert len(part.pins) == 10 and set(part.diameters_mm) == {0.64}
    xz = part.layout_xz_mm
    assert sorted(set(np.round(xz[:, 0], 6))) == pytest.approx(2.54 * np.arange(-2, 3))
    assert sorted(set(np.round(xz[:, 1], 6))) == pytest.approx([-1.27, 1.27])
    angles = np.deg2rad(commanded_angles("auto", part, rig))
    poses = grip_poses(GripBounds(rig.grip.offset_mm, np.deg2rad(rig.grip.rotation_deg)), "box")
    gaps = silhouette_gap_px(xz, part.diameters_mm, rig.camera.distance_to_axis_mm, focal_length_px(rig), angles, poses)
    assert gaps.min() > 1.0
    assert gaps.min(axis=1).max() < 5.0


@pytest.mark.render
def test_validate_compares_with_analytic_mode_at_the_rendered_angles(tmp_path):
    """rig validate --angles auto: its analytic figures are analytic mode's at the planned angles,
    not at the rig's k x 45 deg."""
    out = tmp_path / "v.json"
    args = ["validate", "--component", "header-2x5", "--trials", "2", "--spp", "4", "--angles", "auto"]
    assert main([*args, "--out", str(tmp_path / "set"), "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    part, rig = load_component("header-2x5"), load_rig("default")
    names = [p.name for p in part.pins]
    planned = tuple(commanded_angles("auto", part, rig))
    assert tuple(payload["commanded_deg"]) == pytest.approx(planned)
    matched = Scenario.from_specs(part, rig, noise_um=payload["matched_noise_um"], quantisation_px=0.0)
    for label, scenario in (("analytic", matched), ("analytic_rig_noise", Scenario.from_specs(part, rig))):
        at_planned = dataclasses.replace(scenario, commanded_deg=planned)
        for method, figures in payload[label].items():
            expected = run_cell(at_planned, method, 2, 0).summary(names)["max_error_mm"]
            at_rig_angles = run_cell(scenario, method, 2, 0).summary(names)["max_error_mm"]
            assert figures["max_error_mm"] == pytest.approx(expected, rel=1e-12)
            assert expected != pytest.approx(at_rig_angles, rel=1e-3)
