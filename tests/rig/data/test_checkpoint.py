"""Per-trial checkpoints: records survive a new process (a reload), a run of another key never reads
them, clear removes only the checkpoint's own files, and records() computes only what is missing."""

import json

import numpy as np
import pytest

from rig.core import FolderBusyError
from rig.data import Checkpoint, code_digest, read_png, sha256_file

SETTINGS = {"outer_iterations": 3, "feature_options": {"operator": "sobel", "half_window_px": 4}}


def test_saved_records_survive_a_reload(dataset):
    run = Checkpoint(dataset, "estimates-joint", SETTINGS)
    saved = run.save(1, {"tips_mm": np.array([[1.5, -5.0, 8.0]]), "converged": np.bool_(True)})
    assert saved == {"trial": 1, "tips_mm": [[1.5, -5.0, 8.0]], "converged": True}  # as it reads back
    run.save(0, {"tips_mm": None, "reason": "hidden"})

    again = Checkpoint(dataset, "estimates-joint", json.loads(json.dumps(SETTINGS)))  # a rerun, settings from JSON
    assert again.path == run.path
    assert again.load() == {0: {"trial": 0, "tips_mm": None, "reason": "hidden"}, 1: saved}


def test_the_key_records_what_the_run_depends_on(dataset):
    run = Checkpoint(dataset, "estimates-joint", SETTINGS)
    assert run.key == {
        "name": "estimates-joint",
        "manifest_sha256": sha256_file(dataset / "manifest.json"),
        "settings": SETTINGS,
        "code_sha256": code_digest(),
    }
    assert run.path.parent == dataset and run.path.name.startswith(".estimates-joint-")
    assert run.path.name.endswith(".partial")
    run.save(0, {"x": 1})
    assert json.loads((run.path / "key.json").read_text()) == run.key


@pytest.mark.parametrize(
    ("name", "settings"),
    [
        ("estimates-map", SETTINGS),
        ("estimates-joint", {**SETTINGS, "outer_iterations": 4}),
        ("estimates-joint", {**SETTINGS, "feature_options": {"operator": "sobel", "half_window_px": 5}}),
        ("estimates-joint", {}),
    ],
    ids=["another run", "another option", "a nested option", "no options"],
)
def test_a_different_key_is_a_different_checkpoint(dataset, name, settings):
    Checkpoint(dataset, "estimates-joint", SETTINGS).save(0, {"x": 1})
    other = Checkpoint(dataset, name, settings)
    assert other.path != Checkpoint(dataset, "estimates-joint", SETTINGS).path
    assert other.load() == {}


def test_another_dataset_in_the_same_folder_is_a_different_checkpoint(dataset):
    run = Checkpoint(dataset, "estimates-joint", SETTINGS)
    run.save(0, {"x": 1})
    manifest = json.loads((dataset / "manifest.json").read_text())
    manifest["commanded_deg"][1] = 121.0  # replaced by a dataset of other angles
    (dataset / "manifest.json").write_text(json.dumps(manifest))
    replaced = Checkpoint(dataset, "estimates-joint", SETTINGS)
    assert replaced.path != run.path
    assert replaced.load() == {}


def test_a_checkpoint_whose_key_file_differs_is_not_read(dataset):
    run = Checkpoint(dataset, "estimates-joint", SETTINGS)
    run.save(0, {"x": 1})
    (run.path / "key.json").write_text(json.dumps({**run.key, "code_sha256": "0" * 64}))
    assert Checkpoint(dataset, "estimates-joint", SETTINGS).load() == {}


def test_unfinished_and_unreadable_records_are_computed_again(dataset):
    run = Checkpoint(dataset, "estimates-joint", SETTINGS)
    run.save(0, {"x": 0})
    run.save(1, {"x": 1})
    (run.path / "trial_0001.json").write_text('{"trial": 1, "x"')  # a disk error
    (run.path / ".trial_0002.json.abcd1234.tmp.json").write_text("{")  # a kill mid-write
    (run.path / "trial_0003.json").write_text(json.dumps({"trial": 4, "x": 3}))  # not the trial it is named for
    assert run.load() == {0: {"trial": 0, "x": 0}}
    assert not list(run.path.glob(".*.tmp.json"))


def test_clear_removes_the_checkpoint_and_only_its_own_files(dataset):
    run = Checkpoint(dataset, "estimates-joint", SETTINGS)
    run.save(0, {"x": 0})
    run.clear()
    assert not run.path.exists()
    assert Checkpoint(dataset, "estimates-joint", SETTINGS).load() == {}
    assert (dataset / "manifest.json").is_file()

    run.save(0, {"x": 0})
    (run.path / "notes.txt").write_text("the user's")
    run.clear()
    assert sorted(p.name for p in run.path.iterdir()) == ["notes.txt"]


def test_records_computes_only_the_trials_not_finished(dataset):
    manifest = json.loads((dataset / "manifest.json").read_text())
    run = Checkpoint(dataset, "estimates-joint", SETTINGS)
    run.save(0, {"mean_dn": -1.0})  # finished before a kill
    computed = []

    def compute(images):
        computed.append(images)
        return {"mean_dn": float(np.mean(images))}

    with run.lock():
        records = run.records(manifest["views"], compute)
    assert len(computed) == 1  # trial 1 only
    expected = [read_png(dataset / name) for name in manifest["views"][1]["files"]]
    assert all(np.array_equal(a, b) for a, b in zip(computed[0], expected, strict=True))
    assert records == {0: {"trial": 0, "mean_dn": -1.0}, 1: {"trial": 1, "mean_dn": float(np.mean(expected))}}
    assert Checkpoint(dataset, "estimates-joint", SETTINGS).load() == records


def test_a_second_run_of_the_same_key_is_refused_while_the_first_holds_the_lock(dataset):
    run = Checkpoint(dataset, "estimates-joint", SETTINGS)
    with run.lock():
        with pytest.raises(FolderBusyError, match="rig estimate estimates-joint"):
            with Checkpoint(dataset, "estimates-joint", SETTINGS).lock():
                pass
    with Checkpoint(dataset, "estimates-joint", SETTINGS).lock():  # released with the first run
        pass
