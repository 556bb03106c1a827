"""rig import: a rendered dataset's images, as a folder of camera images without truth, give the
same estimates as the dataset itself; bad images are refused with one line each."""

import json
import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from rig.cli import main
from rig.core import ComponentSpec, DatasetError, FolderOccupiedError, RigSpec, json_text, load_component, load_rig
from rig.data import check_dataset, import_images, read_png
from rig.evaluate import estimate_dataset, estimate_envelope_dataset, score_dataset, without_timings

RENDERED = Path(__file__).resolve().parents[2] / "data" / "regress-4pin"  # rendered by rig render
RIG = RENDERED.parent / "regress-4pin.rig.toml"
MANIFEST = json.loads((RENDERED / "manifest.json").read_text())
WINDOW = ",".join(str(v) for v in MANIFEST["image"]["window_px"])
ANGLES = ",".join(f"{a:g}" for a in MANIFEST["commanded_deg"])


def camera_folder(folder: Path, trials=(0, 1), tiff_trials=(1,)) -> Path:
    """The rendered set's images as a camera would leave them: one folder per part, no manifest,
    no truth; the parts in ``tiff_trials`` as 16-bit TIFF."""
    for t in trials:
        part = folder / f"part-{t + 1:02d}"
        part.mkdir(parents=True)
        for k, name in enumerate(MANIFEST["views"][t]["files"]):
            if t in tiff_trials:
                assert cv2.imwrite(str(part / f"shot_{k}.tif"), read_png(RENDERED / name))
            else:
                shutil.copy(RENDERED / name, part / f"shot_{k}.png")
    return folder


def original(tmp_path: Path, trials=(0, 1)) -> Path:
    """A copy of the rendered set reduced to ``trials`` (rig estimate writes beside its images)."""
    copy = tmp_path / "rendered"
    shutil.copytree(RENDERED, copy)
    manifest = dict(MANIFEST)
    manifest["views"] = [MANIFEST["views"][t] for t in trials]
    manifest["settings"] = {**MANIFEST["settings"], "trials": len(trials)}
    (copy / "manifest.json").write_text(json.dumps(manifest))
    return copy


def fit_fields(payload: dict, keys) -> str:
    """The fit's results as JSON text (NaN of a left-out view compares equal as text)."""
    return json_text([{k: t.get(k) for k in keys} for t in without_timings(payload)["trials"]])


def test_round_trip_gives_the_same_estimates(tmp_path, capsys):
    images = camera_folder(tmp_path / "camera")
    out = tmp_path / "imported"
    argv = ["import", str(images), "--component", "table1-4pin", "--rig", str(RIG), "--angles", ANGLES]
    assert main(argv + ["--window-px", WINDOW, "--out", str(out)]) == 0
    assert "no truth" in capsys.readouterr().out
    manifest = check_dataset(out)
    assert not (out / "truth.json").exists()
    for key in ("calibration", "commanded_deg", "image", "pins"):
        assert manifest[key] == MANIFEST[key], key
    assert ComponentSpec.model_validate(manifest["settings"]["component"]) == load_component("table1-4pin")
    assert RigSpec.model_validate(manifest["settings"]["rig"]) == RigSpec.model_validate(MANIFEST["settings"]["rig"])
    assert [s["file"] for s in manifest["views"][1]["sources"]][:2] == ["part-02/shot_0.tif", "part-02/shot_1.tif"]
    for t in (0, 1):  # the digital numbers unchanged, PNG or TIFF
        for mine, theirs in zip(manifest["views"][t]["files"], MANIFEST["views"][t]["files"]):
            assert np.array_equal(read_png(out / mine), read_png(RENDERED / theirs))

    base = original(tmp_path)
    keys = ("trial", "tips_mm", "reason", "valid", "hidden", "merged", "views_used", "tips_uv", "view_angles_rad")
    for method in ("joint", "noniterative"):
        a, b = estimate_dataset(base, method), estimate_dataset(out, method)
        assert fit_fields(a, keys) == fit_fields(b, keys), method
        assert a["failures"] == 0 and all(t["tips_mm"] is not None for t in b["trials"])
    env_keys = ("trial", "centres_xz_mm", "radii_mm", "status", "correction")
    a, b = estimate_envelope_dataset(base, "exact", "commanded"), estimate_envelope_dataset(out, "exact", "commanded")
    assert fit_fields(a, env_keys) == fit_fields(b, env_keys)

    # the report of the imported set: the estimates, each view's residual, the envelope over the images
    for method in ("joint", "envelope"):
        assert main(["estimate", str(out), "--method", method]) == 0
    assert main(["report", str(out)]) == 0
    assert "not scored (no truth)" in capsys.readouterr().out
    page = (out / "report.html").read_text()
    assert "Nothing is scored" in page and "Envelope regions over the images" in page
    assert page.count("data:image/png;base64,") == 1
    residuals = [float(v) for v in re.findall(r'data-key="residuals\.joint\.\d+\.\d+">([0-9.]+)<', page)]
    assert len(residuals) == 2 * len(MANIFEST["commanded_deg"]) and max(residuals) < 0.5  # px
    assert 'data-key="estimates.joint.1.3.2"' in page


def test_pattern_and_single_folder_layouts(tmp_path):
    part, rig = load_component("table1-2pin"), load_rig("default")
    flat = tmp_path / "flat"
    flat.mkdir()
    rng = np.random.default_rng(3)
    for t in (7, 3):
        for k in (2, 0, 1):
            cv2.imwrite(str(flat / f"p{t}_v{k}.png"), rng.integers(0, 4096, (5, 6), dtype=np.uint16))
    (flat / "notes.txt").write_text("not an image")
    manifest = json.loads(
        import_images(
            flat, part, rig, [0, 120, 240], tmp_path / "a", window_px=(10, 20, 6, 5), pattern="p{trial}_v{view}.png"
        ).read_text()
    )
    assert [[s["file"] for s in v["sources"]] for v in manifest["views"]] == [
        ["p3_v0.png", "p3_v1.png", "p3_v2.png"],
        ["p7_v0.png", "p7_v1.png", "p7_v2.png"],
    ]
    one = tmp_path / "one"
    one.mkdir()
    for k in (10, 2, 1):  # name order is numeric: 1, 2, 10
        cv2.imwrite(str(one / f"view{k}.png"), np.full((5, 6), k, np.uint16))
    out = import_images(one, part, rig, [0, 120, 240], tmp_path / "b", window_px=(10, 20, 6, 5)).parent
    assert [int(read_png(out / f).max()) for f in check_dataset(out)["views"][0]["files"]] == [1, 2, 10]


def test_an_occupied_folder_is_refused_and_force_replaces_only_the_rigs_files(tmp_path):
    part, rig = load_component("table1-2pin"), load_rig("default")
    one = tmp_path / "one"
    one.mkdir()
    for k in range(2):
        cv2.imwrite(str(one / f"v{k}.png"), np.full((3, 4), 100, np.uint16))
    out = tmp_path / "set"
    import_images(one, part, rig, [0, 90], out, window_px=(0, 0, 4, 3))
    before = (out / "manifest.json").read_bytes()
    with pytest.raises(FolderOccupiedError):
        import_images(one, part, rig, [0, 180], out, window_px=(0, 0, 4, 3))
    assert (out / "manifest.json").read_bytes() == before
    (out / "mine.txt").write_text("kept")
    import_images(one, part, rig, [0, 180], out, window_px=(0, 0, 4, 3), force=True)
    assert check_dataset(out)["commanded_deg"] == [0.0, 180.0] and (out / "mine.txt").read_text() == "kept"


def _write(path: Path, image: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), image)


GOOD = np.full((3, 4), 3000, np.uint16)


def _case(name: str, folder: Path) -> tuple[list[str], str]:
    """One bad input: the folder's files, extra flags and the words its error must hold."""
    for k in range(3):
        _write(folder / "part" / f"v{k}.png", GOOD)
    bad = folder / "part" / "v1.png"
    flags = []
    if name == "size":
        _write(bad, np.full((4, 4), 3000, np.uint16))
        words = "is 4x4 px; the window is 4x3 px"
    elif name == "8-bit":
        _write(bad, np.full((3, 4), 200, np.uint8))
        words = "is an 8-bit image; the rig's 12-bit camera"
    elif name == "msb-aligned":
        _write(bad, np.full((3, 4), 3000 << 4, np.uint16))
        words = "above the 12-bit camera's 4095"
    elif name == "colour":
        _write(bad, np.full((3, 4, 3), 3000, np.uint16))
        words = "has 3 channels"
    elif name == "float-tiff":
        bad.unlink()
        bad = bad.with_suffix(".tif")
        _write(bad, np.full((3, 4), 0.5, np.float32))
        words = "float32 image"
    elif name == "not-an-image":
        bad.write_bytes(b"not a PNG at all")
        words = "not a readable PNG or TIFF"
    elif name == "truncated":
        bad.write_bytes(bad.read_bytes()[:40])
        words = "not a readable PNG or TIFF"
    elif name == "16-bit-for-8-bit":
        flags = ["--rig", str(folder / "rig8.toml")]
        text = (Path(__file__).resolve().parents[3] / "scenes" / "rigs" / "default.toml").read_text()
        assert text.count("bit_depth = 12") == 1
        (folder / "rig8.toml").write_text(text.replace("bit_depth = 12", "bit_depth = 8"))
        for k in (0, 2):
            _write(folder / "part" / f"v{k}.png", np.full((3, 4), 200, np.uint8))
        words = "is a 16-bit image; the rig's camera is 8-bit"
    elif name == "missing-view":
        bad.unlink()
        words = "holds 2 images (png, tif) for 3 commanded angles"
    elif name == "mixed-layout":
        _write(folder / "stray.png", GOOD)
        words = "holds both images and folders"
    else:
        raise AssertionError(name)
    return flags, words


BAD_CASES = [
    "size",
    "8-bit",
    "msb-aligned",
    "colour",
    "float-tiff",
    "not-an-image",
    "truncated",
    "16-bit-for-8-bit",
    "missing-view",
    "mixed-layout",
]


@pytest.mark.parametrize("name", BAD_CASES)
def test_bad_images_are_refused_with_one_line(tmp_path, capsys, name):
    images = tmp_path / "camera"
    flags, words = _case(name, images)
    out = tmp_path / "set"
    argv = ["import", str(images), "--component", "table1-2pin", "--angles", "0,120,240", "--window-px", "0,0,4,3"]
    assert main(argv + flags + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rig: error: ") and err.count("\n") == 1, err
    assert words in err, err
    assert not out.exists()


def test_several_bad_images_are_each_named_before_the_count(tmp_path, capsys):
    images = tmp_path / "camera"
    for k in range(3):
        _write(images / f"v{k}.png", np.full((5, 5), 10, np.uint16))
    argv = ["import", str(images), "--component", "table1-2pin", "--angles", "0,120,240", "--window-px", "0,0,4,3"]
    assert main(argv + ["--out", str(tmp_path / "set")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 4 and all("is 5x5 px" in line for line in lines[:3])
    assert lines[3].startswith("rig: error: ") and "3 images refused" in lines[3]


def test_an_imported_set_is_not_scored(tmp_path):
    one = tmp_path / "one"
    for k in range(2):
        _write(one / f"v{k}.png", GOOD)
    out = import_images(
        one, load_component("table1-2pin"), load_rig("default"), [0, 90], tmp_path / "s", window_px=(0, 0, 4, 3)
    )
    with pytest.raises(DatasetError, match="nothing to score against"):
        score_dataset(out.parent)
