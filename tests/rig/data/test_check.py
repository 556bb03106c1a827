"""The dataset checks, called directly: what passes, and every refusal as a DatasetError naming the file and field.

rig.data's own tests of check_manifest, check_dataset (every image: checksum, size, bit depth),
check_truth and clear_dataset, on a dataset written by hand (conftest.py); the CLI's refusals are
tests/rig/cli/test_bad_input.py.
"""

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from rig.core import DatasetError
from rig.data import (
    SCHEMA_VERSION,
    check_dataset,
    check_manifest,
    check_truth,
    clear_dataset,
    image_path,
    read_png,
    sha256_file,
)

ROOT = Path(__file__).parents[3]


def _manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


def _write_manifest(folder: Path, manifest: dict) -> None:
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _edit(folder: Path, change) -> dict:
    manifest = _manifest(folder)
    change(manifest)
    _write_manifest(folder, manifest)
    return manifest


def _refused(check, folder: Path, *needles: str) -> str:
    """``check(folder)`` raises a one-line DatasetError holding every needle."""
    with pytest.raises(DatasetError) as info:
        check(folder)
    message = str(info.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, message
    return message


# --------------------------------------------------------------------------- check_manifest


def test_a_valid_manifest_passes_and_is_returned_as_read(dataset):
    assert check_manifest(dataset) == _manifest(dataset)
    assert check_dataset(dataset) == _manifest(dataset)


def test_the_shipped_rendered_dataset_passes_every_check():
    """A real render (tests/data/regress-4pin): the hand-written fixture is not all that passes."""
    folder = ROOT / "tests/data/regress-4pin"
    manifest = check_dataset(folder)
    assert len(check_truth(folder, manifest)["trials"]) == len(manifest["views"])


def test_a_manifest_given_is_checked_instead_of_the_file(dataset):
    manifest = _manifest(dataset)
    manifest["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(DatasetError, match="is newer than this rig reads"):
        check_manifest(dataset, manifest)


@pytest.mark.parametrize(
    ("version", "needle"),
    [
        (SCHEMA_VERSION + 1, f"schema_version {SCHEMA_VERSION + 1} is newer than this rig reads ({SCHEMA_VERSION})"),
        (0, "schema_version 0 is not a known version"),
        (True, "schema_version: missing or not a whole number (got True)"),
        ("1", "schema_version: missing or not a whole number (got '1')"),
        (None, "schema_version: missing or not a whole number"),
    ],
    ids=["newer", "zero", "a bool", "a string", "missing"],
)
def test_a_schema_this_rig_does_not_read_is_refused(dataset, version, needle):
    _edit(dataset, lambda m: m.update(schema_version=version) if version is not None else m.pop("schema_version"))
    _refused(check_manifest, dataset, "manifest.json: ", needle)


@pytest.mark.parametrize(
    ("leak", "where"),
    [
        (lambda m, t: m.update(truth=t), "truth"),
        (lambda m, t: m["views"][1].update(tips_mm=t["trials"][1]["tips_mm"]), "views[1].tips_mm"),
        (lambda m, t: m["settings"].update(grip=t["trials"][0]["grip"]), "settings.grip.offset_x_mm"),
        (
            lambda m, t: m["image"].update(edges_L_uv=t["trials"][0]["views"][0]["pins"][0]["edges_L_uv"]),
            "image.edges_L_uv",
        ),
        (
            lambda m, t: m["software"].update(notes=[{"runout_mm": t["trials"][0]["runout_mm"]}]),
            "software.notes[0].runout_mm",
        ),
        (lambda m, t: m.update(shaft_angles_rad=t["trials"][0]["shaft_angles_rad"]), "shaft_angles_rad"),
    ],
    ids=["truth.json whole", "tips in a view", "grip in the settings", "edges in image", "runout in a list", "angles"],
)
def test_ground_truth_anywhere_in_the_manifest_is_refused_naming_where(dataset, truth, leak, where):
    _edit(dataset, lambda m: leak(m, truth))
    _refused(check_manifest, dataset, "manifest.json: ", f"carries ground truth ({where})")


def _drop_last_file(m):
    m["views"][0]["files"].pop()


def _duplicate_trial(m):
    m["views"][1]["trial"] = m["views"][0]["trial"]


@pytest.mark.parametrize(
    ("change", "needles"),
    [
        (_drop_last_file, ["views[0]: trial 0 lists 2 images for 3 commanded angles"]),
        (lambda m: m["commanded_deg"].append(300.0), ["views[0]: trial 0 lists 3 images for 4 commanded angles"]),
        (lambda m: m["views"][1]["files"].append(image_path(1, 3)), ["views[1]: trial 1 lists 4 images"]),
        (_duplicate_trial, ["views[1]: trial 0 is listed twice"]),
        (lambda m: m["views"].pop(), ["views: 1 trials listed, settings.trials says 2"]),
        (
            lambda m: m["views"][0]["files"].__setitem__(1, "../outside.png"),
            ["views[0]: '../outside.png' is not a path"],
        ),
        (lambda m: m["views"][0].update(trial=True), ["views[0]: expected {trial, files}"]),
        (lambda m: m.update(views=[]), ["views: no trials"]),
        (lambda m: m.update(commanded_deg=[0.0]), ["commanded_deg: needs at least 2 finite angles"]),
    ],
    ids=[
        "a view short",
        "an angle more",
        "an image more",
        "a trial twice",
        "a trial missing",
        "outside the folder",
        "a bool trial",
        "no trials",
        "one angle",
    ],
)
def test_views_that_disagree_with_the_angles_are_refused_naming_the_field(dataset, change, needles):
    _edit(dataset, change)
    _refused(check_manifest, dataset, "manifest.json: ", *needles)


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda m: m.update(complete=False), "incomplete (an interrupted render?)"),
        (lambda m: m.pop("checksums"), "checksums: missing or not a table"),
        (lambda m: m.update(pins="P1"), "pins: missing or not a list"),
        (lambda m: m["calibration"].pop("focal_length_mm"), "calibration.focal_length_mm: expected a positive number"),
        (
            lambda m: m["calibration"].update(axis_tilt_rad=[0.0]),
            "calibration.axis_tilt_rad: expected 2 finite numbers",
        ),
        (lambda m: m["image"].update(window_px=[0, 0, 40.0, 24]), "image.window_px: expected [x0, y0, width, height]"),
        (lambda m: m["image"].update(bit_depth=10), "image.bit_depth: expected 8, 12 or 16"),
        (lambda m: m["image"].update(background_dn=0.0), "background above black"),
        (lambda m: m["pins"].pop(), "pins: 1 names for the component's 2 pins"),
        (
            lambda m: m["settings"]["component"]["pins"][0].update(diameter_mm=-0.6),
            "settings.component.pins[0].diameter_mm: must be positive",
        ),
        (lambda m: m["settings"]["rig"]["camera"].pop("focal_length_mm"), "settings.rig.camera.focal_length_mm"),
    ],
    ids=[
        "incomplete",
        "no checksums",
        "pins not a list",
        "no focal length",
        "one tilt angle",
        "fractional window",
        "10 bits",
        "background at black",
        "a pin name short",
        "bad part",
        "bad rig",
    ],
)
def test_an_unusable_manifest_is_refused_naming_the_field(dataset, change, needle):
    _edit(dataset, change)
    _refused(check_manifest, dataset, "manifest.json: ", needle)


def test_a_folder_that_is_not_a_dataset_is_refused(tmp_path):
    _refused(check_manifest, tmp_path / "nowhere", "no such folder")
    (tmp_path / "file").write_text("x")
    _refused(check_manifest, tmp_path / "file", "is a file, not a dataset folder")
    _refused(check_manifest, tmp_path, "manifest.json: not found: not a dataset folder")


# --------------------------------------------------------------------------- images (check_image)


def _replace(folder: Path, name: str, image: np.ndarray, *, update_checksum: bool = True) -> None:
    """Put another image under ``name``, as a real machine's set might hold it (with its checksum)."""
    ok, buf = cv2.imencode(".png", image)
    assert ok
    (folder / name).write_bytes(buf.tobytes())
    if update_checksum:
        _edit(folder, lambda m: m["checksums"].update({name: sha256_file(folder / name)}))


LAST = image_path(1, 2)  # the last image of the last trial: every image is checked, not only the first


def test_an_image_that_fails_its_checksum_is_refused(dataset):
    image = read_png(dataset / LAST)
    image[3, 4] ^= 1
    _replace(dataset, LAST, image, update_checksum=False)
    _refused(check_dataset, dataset, "view_02.png: does not match its SHA-256 in the manifest")


def test_a_truncated_image_is_refused(dataset):
    path = dataset / LAST
    path.write_bytes(path.read_bytes()[:-10])
    _refused(check_dataset, dataset, "view_02.png: does not match its SHA-256")


def test_a_missing_or_unlisted_image_is_refused(dataset):
    _edit(dataset, lambda m: m["checksums"].pop(LAST))
    _refused(check_dataset, dataset, "view_02.png: has no checksum in the manifest")
    (dataset / image_path(0, 1)).unlink()
    _refused(check_dataset, dataset, "trial_0000/view_01.png: missing (listed in the manifest)")


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda im: im[:, :-1], "view_02.png: is 39x24 px; the manifest's window is 40x24"),
        (lambda im: im[:-2, :], "view_02.png: is 40x22 px; the manifest's window is 40x24"),
        (lambda im: np.ascontiguousarray(im.T), "view_02.png: is 24x40 px; the manifest's window is 40x24"),
        (lambda im: (im >> 4).astype(np.uint8), "view_02.png: is an 8-bit PNG; dataset images are 16-bit"),
        (lambda im: np.dstack([im] * 3), "view_02.png: has 3 channels; dataset images are greyscale"),
    ],
    ids=["a column short", "two rows short", "transposed", "8-bit", "colour"],
)
def test_an_image_of_another_size_depth_or_channels_is_refused(dataset, make, needle):
    _replace(dataset, LAST, make(read_png(dataset / LAST)))
    _refused(check_dataset, dataset, needle)


def test_values_beyond_the_cameras_bit_depth_are_refused_and_its_top_code_is_not(dataset):
    image = read_png(dataset / LAST)
    image[0, 0] = 4095  # the 12-bit camera's top code: a saturated pixel is fine
    _replace(dataset, LAST, image)
    check_dataset(dataset)
    image[0, 0] = 4096
    _replace(dataset, LAST, image)
    _refused(check_dataset, dataset, "view_02.png: holds values up to 4096, above the 12-bit camera's 4095")
    _edit(dataset, lambda m: m["image"].update(bit_depth=16))  # the same image from a 16-bit camera
    check_dataset(dataset)


def test_a_file_that_is_not_a_png_is_refused(dataset):
    (dataset / LAST).write_bytes(b"not a PNG at all")
    _edit(dataset, lambda m: m["checksums"].update({LAST: sha256_file(dataset / LAST)}))
    _refused(check_dataset, dataset, "view_02.png: not a readable PNG")


# --------------------------------------------------------------------------- check_truth


def test_the_truth_of_the_manifest_passes(dataset, truth):
    assert check_truth(dataset, check_manifest(dataset)) == truth
    assert check_truth(dataset) == truth


def _edit_truth(folder: Path, change) -> None:
    truth = json.loads((folder / "truth.json").read_text())
    change(truth)
    (folder / "truth.json").write_text(json.dumps(truth))


def _nan_tip(t):
    t["trials"][1]["tips_mm"][0][2] = float("nan")  # json writes NaN, and reads it back


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda t: t.update(schema_version=SCHEMA_VERSION + 1), "is newer than this rig reads"),
        (lambda t: t.update(trials=[]), "truth.json: trials: missing or empty"),
        (
            lambda t: t["trials"][1]["tips_mm"].pop(),
            "truth.json: trials[1]: expected trial and tips_mm (2 x 3 finite mm)",
        ),
        (_nan_tip, "truth.json: trials[1]: expected trial and tips_mm"),
        (lambda t: t["trials"][0]["tips_mm"][1].pop(), "truth.json: trials[0]: expected trial and tips_mm"),
        (lambda t: t["trials"][0].pop("trial"), "truth.json: trials[0]: expected trial"),
    ],
    ids=["newer schema", "no trials", "a pin short", "NaN tip", "a coordinate short", "no index"],
)
def test_a_truth_that_cannot_be_scored_against_is_refused(dataset, change, needle):
    _edit_truth(dataset, change)
    _refused(check_truth, dataset, needle)


@pytest.mark.parametrize(
    "change",
    [
        lambda t: t["trials"].pop(),
        lambda t: t["trials"][1].update(trial=7),
        lambda t: t.update(pins=["P2", "P1"]),
    ],
    ids=["a trial fewer", "another trial", "pins reordered"],
)
def test_a_truth_of_another_dataset_is_refused_against_the_manifest(dataset, change):
    _edit_truth(dataset, change)
    check_truth(dataset)  # a truth on its own ...
    _refused(  # ... that does not belong beside this manifest
        lambda f: check_truth(f, check_manifest(f)),
        dataset,
        "truth.json: does not belong to the manifest beside it",
    )


def test_a_dataset_without_truth_has_nothing_to_score_against(dataset):
    (dataset / "truth.json").unlink()
    _refused(check_truth, dataset, "truth.json: not found: nothing to score against")


# --------------------------------------------------------------------------- clear_dataset


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_clearing_removes_only_the_rigs_own_files(dataset):
    own = _files(dataset)
    (dataset / "score.json").write_text("{}")
    (dataset / "estimates-joint.json").write_text("{}")
    (dataset / ".estimates-joint-0123456789abcdef.partial").mkdir()
    (dataset / ".estimates-joint-0123456789abcdef.partial/key.json").write_text("{}")
    (dataset / ".estimates-joint-0123456789abcdef.partial/trial_0000.json").write_text("{}")
    (dataset / "images/trial_0001/.view_02.png.abcd1234.tmp.png").write_bytes(b"half")  # a killed writer's
    user = ["notes.txt", "baseline.json", "images/README", "images/trial_0009/view_00.png", "estimates.csv"]
    for name in user:
        (dataset / name).parent.mkdir(parents=True, exist_ok=True)
        (dataset / name).write_text("the user's")

    removed, kept = clear_dataset(dataset)

    assert kept == sorted(user) == _files(dataset)
    assert all((dataset / name).read_text() == "the user's" for name in user)
    assert set(own) <= set(removed)
    assert {"score.json", "estimates-joint.json", "images/trial_0001/.view_02.png.abcd1234.tmp.png"} <= set(removed)
    assert not list(dataset.glob(".*.partial"))
    assert not (dataset / "images/trial_0000").exists()  # emptied image folders go, ...
    assert (dataset / "images/trial_0009").is_dir()  # ... one holding a user's file stays


def test_clearing_keeps_a_users_file_in_a_checkpoint_folder(dataset):
    partial = dataset / ".estimates-joint-0123456789abcdef.partial"
    partial.mkdir()
    (partial / "trial_0000.json").write_text("{}")
    (partial / "mine.txt").write_text("the user's")
    removed, kept = clear_dataset(dataset)
    assert ".estimates-joint-0123456789abcdef.partial/trial_0000.json" in removed
    assert kept == [".estimates-joint-0123456789abcdef.partial/mine.txt"]


def test_clearing_a_folder_whose_manifest_cannot_be_read_removes_nothing(dataset):
    before = _files(dataset)
    (dataset / "manifest.json").write_text('{"schema_version": 1, "views": [')
    with pytest.raises(DatasetError, match=re.escape("only a dataset whose manifest can be read is replaced")):
        clear_dataset(dataset)
    assert _files(dataset) == before
    _write_manifest(dataset, {"schema_version": SCHEMA_VERSION + 1, "views": [], "checksums": {}})
    with pytest.raises(DatasetError, match="is newer than this rig reads"):
        clear_dataset(dataset)
    assert _files(dataset) == before
