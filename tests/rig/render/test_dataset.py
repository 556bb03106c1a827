"""Regression image sets: manifest, truth, checksums, resume, failures, the CLI."""

import json
import os

import numpy as np
import pytest

from rig.core import DatasetError, load_component
from rig.data import image_path, read_exr, read_png, sha256_file, verify_dataset
from rig.render import render_dataset

pytestmark = pytest.mark.render

ANGLES = [0.0, 90.0, 200.0]


@pytest.fixture(scope="module")
def small_rig():
    from rig.core import RenderSpec, load_rig

    return load_rig("default").model_copy(update={"render": RenderSpec(spp=4)})


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, small_rig):
    out = tmp_path_factory.mktemp("ds") / "set"
    render_dataset(
        load_component("table1-2pin"), small_rig, out, trials=2, commanded_deg=ANGLES, seed=11, exr=True, progress=False
    )
    return out


class Counting:
    """Wraps the real renderer; counts renders and fails on the views it is told to."""

    def __init__(self, fail_on=(), failures=1):
        self.renders, self.fail_on, self.failures = 0, set(fail_on), failures

    def __call__(self, scene, settings, variant):
        from rig.render import MitsubaRenderer

        real = MitsubaRenderer(scene, settings, variant, verbose=False)
        outer = self

        class Renderer:
            def set_pose(self, pose):
                real.set_pose(pose)

            def render(self, window, seed):
                outer.renders += 1
                if outer.renders in outer.fail_on and outer.failures > 0:
                    outer.failures -= 1
                    raise RuntimeError("simulated render failure")
                return real.render(window, seed)

        return Renderer()


def _render_one_trial(out, rig, counter) -> None:
    """One 2-view trial of the 2-pin part through a counting renderer."""
    render_dataset(
        load_component("table1-2pin"),
        rig,
        out,
        trials=1,
        commanded_deg=ANGLES[:2],
        seed=1,
        progress=False,
        renderer_factory=counter,
    )


def test_manifest_and_truth(dataset):
    manifest = json.loads((dataset / "manifest.json").read_text())
    truth = json.loads((dataset / "truth.json").read_text())
    assert manifest["complete"] and manifest["commanded_deg"] == ANGLES
    assert len(manifest["checksums"]) == 2 * 3 * 2  # PNG and EXR per view
    assert verify_dataset(dataset) == []
    for forbidden in ("offset_x_mm", "true_angle", "runout_mm", "tips_mm", "edges_L_uv"):
        assert forbidden not in json.dumps(manifest)
    assert len(truth["trials"]) == 2 and len(truth["trials"][0]["views"]) == 3


def test_truth_is_the_analytic_trial_of_the_same_seed(dataset, small_rig):
    from rig.sim import Scenario, simulate_trial, trial_rng

    truth = json.loads((dataset / "truth.json").read_text())
    scenario = Scenario.from_specs(
        load_component("table1-2pin"),
        small_rig.model_copy(update={"shooting": small_rig.shooting.model_copy(update={"angles_deg": ANGLES})}),
    )
    for t in range(2):
        trial = simulate_trial(scenario, trial_rng(11, t))
        stored = truth["trials"][t]
        assert np.allclose(stored["true_angles_rad"], trial.true_view_angles_rad, atol=0, rtol=0)
        assert np.allclose(stored["runout_mm"], trial.runout_mm, atol=0, rtol=0)
        assert np.allclose(stored["tips_mm"], trial.tips_mm, atol=0, rtol=0)
        for k, view in enumerate(stored["views"]):
            centres = [p["tip_center_uv"] for p in view["pins"]]
            assert np.allclose(centres, trial.exact_uv[k], atol=1e-9)


def test_png_decodes_to_the_intended_numbers(dataset, small_rig):
    from rig.render import MitsubaRenderer, RenderSettings
    from rig.sim import GripPose, describe_scene, part_to_axis, to_digital

    manifest = json.loads((dataset / "manifest.json").read_text())
    truth = json.loads((dataset / "truth.json").read_text())
    component = load_component("table1-2pin")
    renderer = MitsubaRenderer(describe_scene(component, small_rig), RenderSettings(spp=4), verbose=False)
    t, k = 1, 2
    trial = truth["trials"][t]
    renderer.set_pose(part_to_axis(GripPose(**trial["grip"]), trial["shaft_angles_rad"][k], trial["runout_mm"][k]))
    # the view's own streams, as the module documents them: spawn keys (t, 1, k) and (t, 2, k) of the seed
    noise_rng = np.random.default_rng(np.random.SeedSequence(11, spawn_key=(t, 1, k)))
    render_seed = int(np.random.SeedSequence(11, spawn_key=(t, 2, k)).generate_state(1)[0])
    linear = renderer.render(tuple(manifest["image"]["window_px"]), render_seed)
    intended = to_digital(linear, small_rig.sensor, noise_rng)
    stored = read_png(dataset / image_path(t, k))
    assert stored.dtype == np.uint16 and np.array_equal(stored, intended)
    assert np.array_equal(read_exr(dataset / image_path(t, k, ".exr")), linear)
    assert stored.max() <= 2**small_rig.sensor.bit_depth - 1


def test_resume_keeps_finished_views_and_renders_the_rest(tmp_path, dataset, small_rig):
    import shutil

    copy = tmp_path / "set"
    shutil.copytree(dataset, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    lost = image_path(1, 1)
    original = (copy / lost).read_bytes()
    (copy / lost).unlink()  # as if the run stopped before this view
    del manifest["checksums"][lost]
    manifest["complete"] = False
    (copy / "manifest.json").write_text(json.dumps(manifest))
    counter = Counting()
    render_dataset(
        load_component("table1-2pin"),
        small_rig,
        copy,
        trials=2,
        commanded_deg=ANGLES,
        seed=11,
        exr=True,
        progress=False,
        renderer_factory=counter,
    )
    assert counter.renders == 1
    assert (copy / lost).read_bytes() == original  # bit-identical rerun
    assert verify_dataset(copy) == [] and json.loads((copy / "manifest.json").read_text())["complete"]


def test_modified_image_is_detected_and_never_overwritten(tmp_path, dataset, small_rig):
    import shutil

    copy = tmp_path / "set"
    shutil.copytree(dataset, copy)
    path = copy / image_path(0, 1)
    image = read_png(path)
    image[3, 3] += 1
    import cv2

    cv2.imwrite(str(path), image)
    assert verify_dataset(copy) == [f"{image_path(0, 1)}: checksum mismatch"]
    tampered = sha256_file(path)
    with pytest.raises(DatasetError, match="checksum"):
        render_dataset(
            load_component("table1-2pin"),
            small_rig,
            copy,
            trials=2,
            commanded_deg=ANGLES,
            seed=11,
            exr=True,
            progress=False,
        )
    assert sha256_file(path) == tampered


def test_other_settings_are_refused(dataset, small_rig):
    with pytest.raises(DatasetError, match="seed"):
        render_dataset(
            load_component("table1-2pin"),
            small_rig,
            dataset,
            trials=2,
            commanded_deg=ANGLES,
            seed=12,
            exr=True,
            progress=False,
        )


def test_failed_render_is_retried_once(tmp_path, small_rig):
    counter = Counting(fail_on={2}, failures=1)
    out = tmp_path / "set"
    _render_one_trial(out, small_rig, counter)
    assert counter.renders == 3 and verify_dataset(out) == []


def test_a_view_that_keeps_failing_stops_without_half_written_files(tmp_path, small_rig):
    counter = Counting(fail_on={2, 3}, failures=2)
    out = tmp_path / "set"
    with pytest.raises(DatasetError, match="trial 0 view 1 failed to render after 2 attempts"):
        _render_one_trial(out, small_rig, counter)
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert files == ["images/trial_0000/view_00.png", "manifest.json", "truth.json"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert list(manifest["checksums"]) == [image_path(0, 0)] and not manifest["complete"]
    # a rerun completes it, keeping view 0
    counter = Counting()
    _render_one_trial(out, small_rig, counter)
    assert counter.renders == 1 and verify_dataset(out) == []


def test_cli_errors_are_one_line(tmp_path, capsys):
    from rig.cli import main

    assert main(["render", "--component", "table1-2pin", "--angles", "0,x", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rig: error: ") and "angles" in err[0] and "'0,x'" in err[0]
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "notes.txt").write_text("keep me")
    assert (
        main(["render", "--component", "table1-2pin", "--angles", "0,90", "--spp", "4", "--out", str(tmp_path / "b")])
        == 2
    )
    assert "holds no manifest.json" in capsys.readouterr().err
    assert os.listdir(tmp_path / "b") == ["notes.txt"]


def test_truth_frame_is_the_first_views_pose_when_it_is_not_at_zero(default_rig):
    # with planned angles the first view may stand at, say, 30 deg: the tips of truth.json are the
    # tips as that view shows them, and every view turns the part by its absolute shaft angle
    from rig.data import truth_payload
    from rig.sim import GripPose, tips_in_axis_frame

    component = load_component("table1-2pin")
    commanded = np.deg2rad([30.0, 75.0, 120.0, 210.0])
    trial = truth_payload(component, default_rig, commanded, 3, 1)["trials"][0]
    first_pins = trial["views"][0]["pins"]
    runout = np.array(trial["runout_mm"][0])
    tips = np.array(trial["tips_mm"])
    assert np.array([p["tip_mm"] for p in first_pins]) == pytest.approx(tips + [runout[0], 0.0, runout[1]], abs=1e-12)
    gripped = tips_in_axis_frame(component, GripPose(**trial["grip"]), default_rig.grip.tip_y_mm)
    c, s = np.cos(commanded[0]), np.sin(commanded[0])
    assert tips[:, 0] == pytest.approx(gripped[:, 0] * c + gripped[:, 2] * s, abs=1e-12)
    assert np.array(trial["shaft_angles_rad"]) == pytest.approx(commanded[0] + np.array(trial["true_angles_rad"]))


def test_rig_render_records_its_sampling_and_adaptive_gives_the_full_sets_images(tmp_path, capsys):
    from rig.cli import main

    common = ["render", "--component", "table1-2pin", "--angles", "0,130", "--spp", "16", "--seed", "3"]
    assert main([*common, "--out", str(tmp_path / "adaptive")]) == 0
    assert main([*common, "--sampling", "full", "--out", str(tmp_path / "full")]) == 0
    manifests = {m: json.loads((tmp_path / m / "manifest.json").read_text()) for m in ("adaptive", "full")}
    for mode, manifest in manifests.items():
        assert manifest["settings"]["render"]["sampling"] == mode
    assert manifests["adaptive"]["checksums"] == manifests["full"]["checksums"]  # the same PNGs, noise and all
    capsys.readouterr()
    # the other sampling is another dataset: not resumed into the same folder
    assert main([*common, "--sampling", "full", "--out", str(tmp_path / "adaptive")]) == 2
    assert "render differ" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:  # argparse refuses it, naming the choices
        main([*common, "--sampling", "most", "--out", str(tmp_path / "x")])
    assert stop.value.code == 2 and "choose from 'adaptive', 'full'" in capsys.readouterr().err
