"""Degenerate physics: the pipeline reports it (a failure record with a reason, or a per-view or
per-pin note on a trial that keeps its estimate) and the other trials' statistics stay as they are.

Each case is a real dataset.  Most are crafted from one rendered base set (4 trials of the 2-pin
part): trial 1 is rendered again from something other than what the manifest states -- a part
without pin P2, shaft angles far off the commanded ones, a grip far off its bound -- with its
images' checksums and its truth updated, or one of its views replaced by a blank frame.  The
merged-pins case is a real render of a custom part whose two pins stand one behind the other at
the commanded angles.  Detection reads only what the pipeline may know (rig.evaluate's failure
checks, docs/reliability.md).
"""

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from rig.core import RenderSpec, load_component, load_rig, write_json_atomic
from rig.data import image_path, sha256_file
from rig.evaluate import estimate_dataset, score_estimates
from rig.render import render_dataset

pytestmark = pytest.mark.render

ANGLES = [0.0, 45.0, 135.0, 225.0, 315.0]
METHODS = ("noniterative", "iterative", "joint", "map")
BAD = 1  # the trial made degenerate


@pytest.fixture(scope="module")
def rig_spec():
    return load_rig("default").model_copy(update={"render": RenderSpec(spp=4)})


@pytest.fixture(scope="module")
def base(tmp_path_factory, rig_spec) -> Path:
    out = tmp_path_factory.mktemp("degenerate") / "base"
    render_dataset(load_component("table1-2pin"), rig_spec, out, trials=4, commanded_deg=ANGLES, seed=7, progress=False)
    return out


@pytest.fixture(scope="module")
def base_estimates(base) -> dict:
    return {m: estimate_dataset(base, m) for m in METHODS}


def rerender_trial(folder: Path, trial: int, *, component=None, grip=None, angle_offsets_deg=None) -> None:
    """Render trial ``trial`` of a dataset again with another part, grip or shaft angles than the
    manifest states; store its images, their checksums and the trial's truth (tips and angles)."""
    from rig.evaluate import manifest_specs
    from rig.render import MitsubaRenderer, RenderSettings, render_view
    from rig.sim import Camera, GripPose, describe_scene, points_at_views, tips_in_axis_frame

    manifest = json.loads((folder / "manifest.json").read_text())
    truth = json.loads((folder / "truth.json").read_text())
    nominal, rig = manifest_specs(manifest)
    tt = truth["trials"][trial]
    if grip is not None:
        tt["grip"] = {**tt["grip"], **grip}
    if angle_offsets_deg is not None:
        tt["true_angles_rad"] = (np.asarray(tt["true_angles_rad"]) + np.deg2rad(angle_offsets_deg)).tolist()
        tt["shaft_angles_rad"] = (np.asarray(tt["shaft_angles_rad"]) + np.deg2rad(angle_offsets_deg)).tolist()
    gripped = tips_in_axis_frame(nominal, GripPose(**tt["grip"]), rig.grip.tip_y_mm)
    tt["tips_mm"] = points_at_views(gripped, np.deg2rad(manifest["commanded_deg"][:1]), np.zeros((1, 2)))[0].tolist()
    render = manifest["settings"]["render"]
    renderer = MitsubaRenderer(
        describe_scene(component or nominal, rig),
        RenderSettings(spp=render["spp"], sampler=render["sampler"]),
        render["variant"],
        verbose=False,
    )
    seed = manifest["settings"]["seed"]
    for k in range(len(manifest["commanded_deg"])):
        dn, _ = render_view(renderer, rig, Camera.from_spec(rig), tt, manifest["image"]["window_px"], seed, trial, k)
        store_image(folder, manifest, image_path(trial, k), dn)
    write_json_atomic(folder / "truth.json", truth)


def store_image(folder: Path, manifest: dict, name: str, dn: np.ndarray) -> None:
    assert cv2.imwrite(str(folder / name), dn)
    manifest["checksums"][name] = sha256_file(folder / name)
    write_json_atomic(folder / "manifest.json", manifest)


def crafted(base: Path, tmp_path_factory, name: str) -> Path:
    out = tmp_path_factory.mktemp(name) / "set"
    shutil.copytree(base, out)
    return out


@pytest.fixture(scope="module")
def missing_pin_set(base, tmp_path_factory) -> Path:
    folder = crafted(base, tmp_path_factory, "missing")
    part = load_component("table1-2pin")
    rerender_trial(folder, BAD, component=part.model_copy(update={"pins": part.pins[:1]}))
    return folder


@pytest.fixture(scope="module")
def slipped_set(base, tmp_path_factory) -> Path:
    folder = crafted(base, tmp_path_factory, "slipped")
    rerender_trial(folder, BAD, angle_offsets_deg=[0.0, 3.0, -2.5, 3.5, 2.0])
    return folder


@pytest.fixture(scope="module")
def off_grip_set(base, tmp_path_factory) -> Path:
    folder = crafted(base, tmp_path_factory, "offgrip")
    rerender_trial(folder, BAD, grip={"offset_x_mm": -3.5, "offset_z_mm": -3.5})
    return folder


def blank_view(folder: Path, trial: int, view: int) -> None:
    """Replace a view by the backlight alone: the image a camera gives with no part in front of it."""
    manifest = json.loads((folder / "manifest.json").read_text())
    w, h = manifest["image"]["window_px"][2:]
    level = int(round(manifest["image"]["background_dn"]))
    store_image(folder, manifest, image_path(trial, view), np.full((h, w), level, np.uint16))


def truth_of(folder: Path) -> dict:
    return json.loads((folder / "truth.json").read_text())


def assert_not_poisoned(score: dict, estimates: dict, base_estimates: dict, base: Path, left_out: set[int]) -> None:
    """The statistic over the remaining trials is the statistic of those trials alone: the base set's
    estimates of the same trials (their images are the same), scored without the others."""
    kept = {t["trial"] for t in estimates["trials"]} - left_out
    alone = dict(base_estimates, trials=[t for t in base_estimates["trials"] if t["trial"] in kept])
    expected = score_estimates(alone, truth_of(base))
    assert score["max_error_mm"] == expected["max_error_mm"] and score["per_pin"] == expected["per_pin"]
    for t in estimates["trials"]:
        if t["trial"] in kept:
            b = next(b for b in base_estimates["trials"] if b["trial"] == t["trial"])
            assert np.array_equal(t["tips_mm"], b["tips_mm"])


@pytest.mark.parametrize("method", METHODS)
def test_a_pin_hidden_in_every_view_fails_its_trial_with_pin_not_seen(missing_pin_set, base, base_estimates, method):
    """Trial 1 rendered from the part without its pin P2 (a pin broken off: no silhouette where P2
    belongs in any view); the manifest states the nominal part."""
    folder = missing_pin_set
    est = estimate_dataset(folder, method)
    bad = est["trials"][BAD]
    assert bad["tips_mm"] is None and bad["reason"] == "pin_not_seen" and "P2" in bad["error"]
    assert np.asarray(bad["hidden"])[:, 1].all()
    score = score_estimates(est, truth_of(folder))
    assert score["failed"] == [{"trial": BAD, "reason": "pin_not_seen", "message": bad["error"], "error": bad["error"]}]
    assert score["failure_reasons"] == {"pin_not_seen": 1}
    assert_not_poisoned(score, est, base_estimates[method], base, {BAD})


def test_a_blank_later_view_is_left_out_and_a_blank_first_view_fails(base, tmp_path_factory):
    """A blank frame (the backlight alone, checksum updated) as view 2 of trial 1 and as view 0 of
    trial 2: the later view is left out of trial 1's fit, which keeps its estimate with a per-view
    note; without its first view, which fixes the frame, the joint fit of trial 2 fails."""
    folder = crafted(base, tmp_path_factory, "blank")
    blank_view(folder, BAD, 2)
    blank_view(folder, 2, 0)
    est = estimate_dataset(folder, "joint")
    t1, t2 = est["trials"][BAD], est["trials"][2]
    assert t1["tips_mm"] is not None and not t1["views_used"][2] and t1["views_used"].sum() == 4
    assert [(n["view"], n["reason"]) for n in t1["notes"]] == [(2, "no_pins_visible")]
    assert t2["tips_mm"] is None and t2["reason"] == "no_pins_visible"
    score = score_estimates(est, truth_of(folder))
    assert score["failure_reasons"] == {"no_pins_visible": 1} and [f["trial"] for f in score["failed"]] == [2]
    assert score["degraded"] == [{"trial": BAD, **t1["notes"][0]}]
    assert score["degraded_reasons"] == {"no_pins_visible": 1}
    # trial 1 is still in the statistic, from its four other views; trial 2 is not
    err = np.abs(np.asarray(t1["tips_mm"]) - np.asarray(truth_of(folder)["trials"][BAD]["tips_mm"])).max()
    assert err < 0.05
    kept = [t for t in est["trials"] if t["trial"] != 2]
    assert score["max_error_mm"] == score_estimates(dict(est, trials=kept), truth_of(folder))["max_error_mm"]


@pytest.mark.parametrize("method", METHODS)
def test_a_shaft_angle_error_far_beyond_the_model_is_reported(slipped_set, base, base_estimates, method):
    """Trial 1 rendered with its shaft 2 to 3.5 deg off the commanded angles (a slipped belt) while
    the manifest states the rig's uniform model of amplitude 0.5 deg: the fitted angles (for the
    non-iterative method, those of the check's joint fit) give it away."""
    folder = slipped_set
    est = estimate_dataset(folder, method)
    bad = est["trials"][BAD]
    assert bad["tips_mm"] is None and bad["reason"] == "angle_beyond_model", bad["error"]
    score = score_estimates(est, truth_of(folder))
    assert score["failure_reasons"] == {"angle_beyond_model": 1}
    assert_not_poisoned(score, est, base_estimates[method], base, {BAD})


@pytest.mark.parametrize("method", METHODS)
def test_a_part_gripped_outside_the_calibrated_volume_is_reported(off_grip_set, base, base_estimates, method):
    """Trial 1 rendered with the part gripped 3.5 mm off in x and z (the rig's grip bound is 1 mm),
    all tips still inside the image window."""
    folder = off_grip_set
    est = estimate_dataset(folder, method)
    bad = est["trials"][BAD]
    assert bad["tips_mm"] is None and bad["reason"] == "outside_calibrated_volume", bad["error"]
    # the fit itself found the part where it was: it is rejected, not mislocated
    err = np.asarray(bad["rejected_tips_mm"]) - np.asarray(truth_of(folder)["trials"][BAD]["tips_mm"])
    assert np.abs(err).max() < 0.5
    score = score_estimates(est, truth_of(folder))
    assert score["failure_reasons"] == {"outside_calibrated_volume": 1}
    assert_not_poisoned(score, est, base_estimates[method], base, {BAD})


def test_two_pins_merged_in_most_views_fail_with_pins_merged(tmp_path, rig_spec, capsys):
    """A real render of a custom part whose two pins stand 6 mm apart one behind the other along the
    camera's line of sight at 0 deg: at 0, 2, 4, 180 and 183 deg their silhouettes merge, at 90 deg
    they are apart; each pin is measured in one view only."""
    from rig.cli import main

    spec = tmp_path / "behind.toml"
    spec.write_text("""name = "behind"
[pin_defaults]
diameter_mm = 0.6
length_mm = 8.0
[[pins]]
x_mm = 1.0
z_mm = 3.0
[[pins]]
x_mm = 1.0
z_mm = 9.0
[body]
center_mm = [1.0, 6.0]
size_mm = [3.0, 9.0]
height_mm = 5.0
""")
    out = tmp_path / "set"
    render_dataset(
        load_component(spec),
        rig_spec,
        out,
        trials=2,
        commanded_deg=[0.0, 2.0, 4.0, 90.0, 180.0, 183.0],
        seed=3,
        progress=False,
    )
    est = estimate_dataset(out, "joint", out=out / "estimates-joint.json")
    for t in est["trials"]:
        assert t["tips_mm"] is None and t["reason"] == "pins_merged", t["error"]
        assert np.asarray(t["merged"]).sum(axis=0).min() >= 4
    assert main(["score", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "joint: 2 of 2 trials failed (pins_merged 2)" in printed
    assert "joint trial 0 failed [pins_merged]" in printed
    score = json.loads((out / "score.json").read_text())["methods"]["joint"]
    assert score["failure_reasons"] == {"pins_merged": 2} and score["max_error_mm"] is None


def test_normal_trials_raise_no_reason(base_estimates):
    # the checks must not fire on the rig's own trials (within its angle model and grip bound)
    for est in base_estimates.values():
        assert est["failures"] == 0
        assert all(t["reason"] is None and t["notes"] == [] for t in est["trials"])
