"""Bad input to the real commands: exit 2, one line on stderr naming the file and what is wrong, no
traceback, and nothing written or overwritten (every file under the test's folder hashed before and
after).  Specs, datasets (rig estimate, rig score, and rig render / rig validate resuming) and flags."""

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from rig.cli import main
from rig.data import image_path, sha256_file

RIG = str(Path(sys.executable).with_name("rig"))
ROOT = Path(__file__).parents[3]
ANGLES = "0,90,200"
SEED = 21

GOOD_COMPONENT = (ROOT / "tests/data/probe.toml").read_text()
GOOD_RIG = (ROOT / "scenes/rigs/default.toml").read_text()


def snapshot(folder: Path) -> dict:
    """Every file under a folder (hidden ones too) with its SHA-256."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def assert_refused(code: int, err: str, *needles: str) -> str:
    """Exit 2 and exactly one stderr line, ``rig: error: ...``, holding every needle."""
    lines = err.strip().splitlines()
    assert code == 2, err
    assert "Traceback" not in err
    assert len(lines) == 1, err
    assert lines[0].startswith("rig: error: ")
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def refused(capsys, folder: Path, argv: list[str], *needles: str) -> str:
    """Run ``rig argv`` in-process; it must refuse and leave ``folder`` exactly as it was."""
    capsys.readouterr()
    before = snapshot(folder)
    code = main(argv)
    line = assert_refused(code, capsys.readouterr().err, *needles)
    assert snapshot(folder) == before
    return line


# --------------------------------------------------------------------------- specs


def _component(text):
    return ("component", text)


def _rig(old, new):
    assert old in GOOD_RIG
    return ("rig", GOOD_RIG.replace(old, new))


def _comp(old, new):
    assert old in GOOD_COMPONENT
    return _component(GOOD_COMPONENT.replace(old, new))


SPEC_CASES = {
    "unknown top-level key": (_component('colour = "red"\n' + GOOD_COMPONENT), "colour: unknown field"),
    "unknown pin key": (_comp("x_mm = 6.0", "x_mm = 6.0\npitch_mm = 2.0"), "pins[0].pitch_mm: unknown field"),
    "unknown rig section": (_rig("[runout]", "[runout_model]\nkind = 1\n[runout]"), "runout_model: unknown field"),
    "wrong unit suffix": (_comp("diameter_mm = 0.6", "diameter_in = 0.024"), "wrong unit: expected diameter_mm"),
    "missing body": (_component(GOOD_COMPONENT.split("[body]")[0]), "body: required field is missing"),
    "missing pin length": (_comp("length_mm = 8.0\n", ""), "pins[0].length_mm: required field is missing"),
    "missing camera focal length": (_rig("focal_length_mm = 16.0\n", ""), "camera.focal_length_mm: required"),
    "string for a number": (_comp("diameter_mm = 0.6", 'diameter_mm = "0.6 mm"'), "diameter_mm: expected a number"),
    "bool for a number": (_comp("diameter_mm = 0.6", "diameter_mm = true"), "diameter_mm: expected a number"),
    "number for a list": (_comp("size_mm = [13.5, 3.0]", "size_mm = 13.5"), "body.size_mm: expected a list"),
    "fractional pixel count": (
        _rig("resolution_px = [1280, 960]", "resolution_px = [1280.5, 960]"),
        "camera.resolution_px[0]: expected a whole number",
    ),
    "string for a bool": (_rig("shot_noise = true", 'shot_noise = "yes"'), "sensor.shot_noise: expected true or false"),
    "pixel pitch in mm": (
        _rig("pixel_pitch_um = 4.8", "pixel_pitch_um = 0.0048"),
        "camera.pixel_pitch_um: must be >= 0.5",
    ),
    "tilt out of range": (_rig("tilt_deg = [0.0, 0.0]", "tilt_deg = [60.0, 0.0]"), "axis.tilt_deg[0]: must be <= 45"),
    "angle out of range": (_rig("angles_deg = [0.0,", "angles_deg = [7200.0,"), "shooting.angles_deg[0]: must be <="),
    "exposure above full well": (_rig("exposure = 0.8", "exposure = 1.5"), "sensor.exposure: must be <= 1"),
    "unknown bit depth": (_rig("bit_depth = 12", "bit_depth = 10"), "sensor.bit_depth: must be 8, 12 or 16 (got 10)"),
    "diameter in um": (_comp("diameter_mm = 0.6", "diameter_mm = 600.0"), "pins[0].diameter_mm: must be <= 20"),
    "one shooting angle": (
        _rig("angles_deg = [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0]", "angles_deg = [0.0]"),
        "shooting.angles_deg: needs at least 2 entries (got 1)",
    ),
    "pins overlap": (_comp("x_mm = -4.5", "x_mm = 6.3"), "pins[1]: pin P2 overlaps pin P1"),
    "pin across the body's edge": (
        _comp("x_mm = -4.5", "x_mm = 7.4"),
        "pins[1]: pin P2 (x 7.4, z 8, radius 0.3 mm) overlaps the body's edge",
    ),
    "pin outside the field of view": (_comp("x_mm = -4.5", "x_mm = -30.0"), "leaves the camera's field of view"),
    "zero diameter": (_comp("diameter_mm = 0.6", "diameter_mm = 0.0"), "pins[0].diameter_mm: must be positive"),
    "negative length": (_comp("length_mm = 8.0", "length_mm = -8.0"), "pins[0].length_mm: must be positive"),
    "zero body height": (_comp("height_mm = 5.0", "height_mm = 0.0"), "body.height_mm: must be positive"),
    "negative resolution": (
        _rig("resolution_px = [1280, 960]", "resolution_px = [-1280, 960]"),
        "camera.resolution_px[0]: must be positive",
    ),
    "negative axis distance": (
        _rig("distance_to_axis_mm = 121.0", "distance_to_axis_mm = -121.0"),
        "camera.distance_to_axis_mm: must be positive",
    ),
    "NaN": (_comp("diameter_mm = 0.6", "diameter_mm = nan"), "pins[0].diameter_mm: must be a finite number"),
    "inf": (_comp("x_mm = 6.0", "x_mm = inf"), "pins[0].x_mm: must be a finite number"),
    "-inf in the rig": (_rig("focal_length_mm = 16.0", "focal_length_mm = -inf"), "camera.focal_length_mm: must be"),
    "no pins": (
        _component('name = "x"\npins = []\n[body]\ncenter_mm = [0.0, 0.0]\nsize_mm = [1.0, 1.0]\nheight_mm = 1.0\n'),
        "pins: needs at least 1 entries (got 0)",
    ),
    "duplicate pin names": (
        _comp("z_mm = 8.0\n[[pins]]", 'z_mm = 8.0\nname = "A"\n[[pins]]\nname = "A"'),
        "pin names must be unique",
    ),
    "tip larger than the pin": (
        _comp("length_mm = 8.0", 'length_mm = 8.0\ntip = "chamfered"\ntip_size_mm = 0.5'),
        "tip_size_mm",
    ),
    "invalid TOML": (_comp("[body]", "[body"), "invalid TOML"),
    "duplicate key": (_comp("x_mm = 6.0", "x_mm = 6.0\nx_mm = 7.0"), "invalid TOML"),
    "empty file": (_component(""), "empty file"),
    "whitespace only": (_component("\n   \n\t\n"), "empty file"),
    "binary file": (("component", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)) * 4), "binary file"),
    "not UTF-8": (("component", GOOD_COMPONENT.replace('"probe"', '"pr\xf6be"').encode("latin-1")), "not UTF-8"),
    "very large file": (_component(GOOD_COMPONENT + ("# padding\n" * 120_000)), "too large for a spec"),
}


@pytest.mark.parametrize("case", SPEC_CASES)
def test_bad_spec_is_refused_before_anything_is_written(tmp_path, capsys, case):
    (kind, content), needle = SPEC_CASES[case]
    path = tmp_path / f"bad-{kind}.toml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    out = tmp_path / "out"
    spec = ["--component", str(path)] if kind == "component" else ["--component", "table1-2pin", "--rig", str(path)]
    line = refused(capsys, tmp_path, ["render", *spec, "--angles", ANGLES, "--spp", "4", "--out", str(out)], needle)
    assert str(path) in line
    assert not out.exists()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--component", "no-such-part"], "no component named 'no-such-part' (known: dp15"),
        (["--component", "/nonexistent/part.toml"], "/nonexistent/part.toml: no such file"),
        (["--component", "table1-2pin", "--rig", "/nonexistent/rig.toml"], "/nonexistent/rig.toml: no such file"),
    ],
)
def test_missing_spec_is_named(tmp_path, capsys, argv, needle):
    refused(capsys, tmp_path, ["simulate", *argv, "--trials", "5", "--json", str(tmp_path / "s.json")], needle)


def test_spec_size_limit_is_checked_before_parsing(tmp_path, monkeypatch):
    # a file one byte over the limit is refused without reading it, whatever it holds
    from rig.core import _specs as specs

    path = tmp_path / "big.toml"
    path.write_bytes(b"\x00" * (specs.MAX_SPEC_BYTES + 1))
    monkeypatch.setattr(Path, "read_bytes", lambda self: pytest.fail("read a file over the limit"))
    with pytest.raises(specs.SpecError, match="too large"):
        specs.load_component(path)


# --------------------------------------------------------------------------- datasets


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A tiny finished dataset with joint estimates and a score beside it."""
    from rig.core import write_json_atomic
    from rig.evaluate import estimate_dataset, estimates_path

    out = tmp_path_factory.mktemp("bad-input") / "set"
    assert (
        main(
            [
                "render",
                "--component",
                "table1-2pin",
                "--trials",
                "2",
                "--angles",
                ANGLES,
                "--seed",
                str(SEED),
                "--spp",
                "4",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    write_json_atomic(estimates_path(out, "joint"), estimate_dataset(out, "joint"))
    assert main(["score", str(out)]) == 0
    return out


@pytest.fixture
def copy(tmp_path, dataset):
    target = tmp_path / "set"
    shutil.copytree(dataset, target)
    return target


def _manifest(folder):
    return json.loads((folder / "manifest.json").read_text())


def _write_manifest(folder, manifest):
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _replace_image(folder, image, update_checksum=True):
    """Put another image in view (0, 1), as a real machine's set might hold it (with its checksum)."""
    name = image_path(0, 1)
    ok, buf = cv2.imencode(".png", image)
    assert ok
    (folder / name).write_bytes(buf.tobytes())
    if update_checksum:
        m = _manifest(folder)
        m["checksums"][name] = sha256_file(folder / name)
        _write_manifest(folder, m)
    return folder / name


def _stored(folder):
    return cv2.imread(str(folder / image_path(0, 1)), cv2.IMREAD_UNCHANGED)


def _edit(key_path, value):
    def apply(folder):
        m = _manifest(folder)
        target = m
        for k in key_path[:-1]:
            target = target[k]
        if value is KeyError:
            del target[key_path[-1]]
        else:
            target[key_path[-1]] = value
        _write_manifest(folder, m)

    return apply


def _drop_view_file(folder):
    m = _manifest(folder)
    m["views"][0]["files"].pop()
    _write_manifest(folder, m)


def _extra_angle(folder):
    m = _manifest(folder)
    m["commanded_deg"].append(300.0)
    _write_manifest(folder, m)


def _truncate(folder):
    path = folder / image_path(0, 1)
    path.write_bytes(path.read_bytes()[:1000])


def _flip_pixel(folder):
    image = _stored(folder)
    image[5, 5] ^= 1
    _replace_image(folder, image, update_checksum=False)


def _not_a_png(folder):
    name = image_path(0, 1)
    (folder / name).write_bytes(b"not a PNG at all")
    m = _manifest(folder)
    m["checksums"][name] = sha256_file(folder / name)
    _write_manifest(folder, m)


def _unlisted(folder):
    m = _manifest(folder)
    del m["checksums"][image_path(0, 1)]
    _write_manifest(folder, m)


def _truth_in_views(folder):
    m = _manifest(folder)
    truth = json.loads((folder / "truth.json").read_text())
    m["views"][0]["tips_mm"] = truth["trials"][0]["tips_mm"]
    _write_manifest(folder, m)


def _truth_top_level(folder):
    m = _manifest(folder)
    m["truth"] = json.loads((folder / "truth.json").read_text())
    _write_manifest(folder, m)


def _grip_in_settings(folder):
    m = _manifest(folder)
    truth = json.loads((folder / "truth.json").read_text())
    m["settings"]["grip"] = truth["trials"][0]["grip"]
    _write_manifest(folder, m)


def _bad_component(folder):
    m = _manifest(folder)
    m["settings"]["component"]["pins"][0]["diameter_mm"] = -0.6
    _write_manifest(folder, m)


def _write(name, data):
    def apply(folder):
        (folder / name).write_bytes(data)

    return apply


def _remove(name):
    def apply(folder):
        (folder / name).unlink()

    return apply


# (how to break the copy, the command's arguments after DIR, what the line must say)
ESTIMATE = ["estimate", "{dir}", "--method", "joint", "--json", "{tmp}/est.json"]
DATASET_CASES = {
    "missing manifest": (_remove("manifest.json"), ESTIMATE, "manifest.json: not found: not a dataset folder"),
    "manifest from a newer schema": (_edit(["schema_version"], 2), ESTIMATE, "schema_version 2 is newer"),
    "manifest without schema": (_edit(["schema_version"], KeyError), ESTIMATE, "schema_version: missing"),
    "malformed manifest": (
        _write("manifest.json", b'{"schema_version": 1, "views": ['),
        ESTIMATE,
        "manifest.json: malformed JSON (line 1",
    ),
    "manifest is a list": (_write("manifest.json", b"[1, 2]"), ESTIMATE, "expected a JSON object"),
    "binary manifest": (_write("manifest.json", bytes(range(128, 256))), ESTIMATE, "manifest.json: not UTF-8"),
    "incomplete manifest": (_edit(["complete"], False), ESTIMATE, "incomplete (an interrupted render?)"),
    "missing image": (_remove(image_path(0, 1)), ESTIMATE, "view_01.png: missing"),
    "truncated image": (_truncate, ESTIMATE, "view_01.png: does not match its SHA-256"),
    "checksum mismatch": (_flip_pixel, ESTIMATE, "view_01.png: does not match its SHA-256"),
    "image without checksum": (_unlisted, ESTIMATE, "view_01.png: has no checksum"),
    "wrong-size image": (lambda f: _replace_image(f, _stored(f)[:, :600]), ESTIMATE, "is 600x"),
    "8-bit image": (
        lambda f: _replace_image(f, (_stored(f) >> 4).astype(np.uint8)),
        ESTIMATE,
        "is an 8-bit PNG; dataset images are 16-bit",
    ),
    "values beyond the bit depth": (
        lambda f: _replace_image(f, _stored(f) * 16),
        ESTIMATE,
        "above the 12-bit camera's 4095",
    ),
    "colour image": (lambda f: _replace_image(f, np.dstack([_stored(f)] * 3)), ESTIMATE, "has 3 channels"),
    "not a PNG": (_not_a_png, ESTIMATE, "view_01.png: not a readable PNG"),
    "fewer images than angles": (_drop_view_file, ESTIMATE, "trial 0 lists 2 images for 3 commanded angles"),
    "more angles than images": (_extra_angle, ESTIMATE, "trial 0 lists 3 images for 4 commanded angles"),
    "image outside the folder": (
        _edit(["views", 0, "files", 0], "../../etc/passwd"),
        ESTIMATE,
        "'../../etc/passwd' is not a path inside the dataset folder",
    ),
    "truth in the views": (_truth_in_views, ESTIMATE, "carries ground truth (views[0].tips_mm)"),
    "truth.json inside the manifest": (_truth_top_level, ESTIMATE, "carries ground truth (truth)"),
    "true grip in the settings": (_grip_in_settings, ESTIMATE, "carries ground truth (settings.grip.offset_x_mm)"),
    "invalid part in the manifest": (
        _bad_component,
        ESTIMATE,
        "settings.component.pins[0].diameter_mm: must be positive",
    ),
    "calibration without focal length": (
        _edit(["calibration", "focal_length_mm"], KeyError),
        ESTIMATE,
        "calibration.focal_length_mm: expected a positive number",
    ),
    "window of the wrong shape": (_edit(["image", "window_px"], [0, 0, 10]), ESTIMATE, "image.window_px"),
    "truncated image, envelope": (_truncate, ["estimate", "{dir}", "--method", "envelope"], "does not match its SHA"),
    "missing truth": (_remove("truth.json"), ["score", "{dir}"], "truth.json: not found: nothing to score against"),
    "malformed truth": (_write("truth.json", b'{"trials": [}'), ["score", "{dir}"], "truth.json: malformed JSON"),
    "truth from a newer schema": (
        lambda f: (f / "truth.json").write_text(
            json.dumps({**json.loads((f / "truth.json").read_text()), "schema_version": 7})
        ),
        ["score", "{dir}"],
        "truth.json: schema_version 7 is newer",
    ),
    "truth of another dataset": (
        lambda f: (f / "truth.json").write_text(
            json.dumps(
                {
                    **json.loads((f / "truth.json").read_text()),
                    "trials": json.loads((f / "truth.json").read_text())["trials"][:1],
                }
            )
        ),
        ["score", "{dir}"],
        "truth.json: does not belong to the manifest",
    ),
    "malformed estimates": (
        _write("estimates-joint.json", b"{"),
        ["score", "{dir}"],
        "estimates-joint.json: malformed JSON",
    ),
    "estimates of unknown trials": (
        lambda f: (f / "estimates-joint.json").write_text(
            json.dumps({"method": "joint", "pins": ["P1", "P2"], "trials": [{"trial": 9, "tips_mm": None}]})
        ),
        ["score", "{dir}"],
        "estimates-joint.json: trials[0]: not a trial of truth.json",
    ),
    "render resume: malformed manifest": (
        _write("manifest.json", b"{not json"),
        [
            "render",
            "--component",
            "table1-2pin",
            "--trials",
            "2",
            "--angles",
            ANGLES,
            "--seed",
            str(SEED),
            "--spp",
            "4",
            "--out",
            "{dir}",
        ],
        "manifest.json: malformed JSON",
    ),
    "render resume: newer schema": (
        _edit(["schema_version"], 2),
        [
            "render",
            "--component",
            "table1-2pin",
            "--trials",
            "2",
            "--angles",
            ANGLES,
            "--seed",
            str(SEED),
            "--spp",
            "4",
            "--out",
            "{dir}",
        ],
        "schema_version 2 is newer",
    ),
    "render resume: truncated image": (
        _truncate,
        [
            "render",
            "--component",
            "table1-2pin",
            "--trials",
            "2",
            "--angles",
            ANGLES,
            "--seed",
            str(SEED),
            "--spp",
            "4",
            "--out",
            "{dir}",
        ],
        "view_01.png is missing or does not match its checksum",
    ),
    "render resume: malformed truth": (
        _write("truth.json", b"\x00\x01"),
        [
            "render",
            "--component",
            "table1-2pin",
            "--trials",
            "2",
            "--angles",
            ANGLES,
            "--seed",
            str(SEED),
            "--spp",
            "4",
            "--out",
            "{dir}",
        ],
        "truth.json: ",
    ),
    "validate resume: truncated image": (
        _truncate,
        [
            "validate",
            "--component",
            "table1-2pin",
            "--trials",
            "2",
            "--angles",
            ANGLES,
            "--seed",
            str(SEED),
            "--spp",
            "4",
            "--out",
            "{dir}",
        ],
        "view_01.png is missing or does not match its checksum",
    ),
    "dataset folder is a file": (
        lambda f: None,
        ["estimate", "{tmp}/set/manifest.json", "--method", "joint"],
        "manifest.json: is a file, not a dataset folder",
    ),
}


@pytest.mark.render
@pytest.mark.parametrize("case", DATASET_CASES)
def test_bad_dataset_is_refused_and_left_as_it_was(tmp_path, capsys, copy, case):
    breaker, argv, needle = DATASET_CASES[case]
    breaker(copy)
    argv = [a.format(dir=copy, tmp=tmp_path) for a in argv]
    refused(capsys, tmp_path, argv, needle)
    assert not (tmp_path / "est.json").exists()


@pytest.mark.render
def test_estimate_never_reads_truth(tmp_path, capsys, copy):
    # the pipeline's results do not change when truth.json is garbage: it is never opened
    from rig.evaluate import estimate_dataset

    reference = estimate_dataset(copy, "joint")
    (copy / "truth.json").write_bytes(b"\x00 not truth")
    blind = estimate_dataset(copy, "joint")
    for a, b in zip(reference["trials"], blind["trials"]):
        assert np.array_equal(a["tips_mm"], b["tips_mm"])


# --------------------------------------------------------------------------- flags


def _render(out, *extra, seed=SEED):
    return [
        "render",
        "--component",
        "table1-2pin",
        "--trials",
        "2",
        "--angles",
        ANGLES,
        "--seed",
        str(seed),
        "--spp",
        "4",
        "--out",
        str(out),
        *extra,
    ]


FLAG_CASES = {
    "budget spp in analytic mode": (
        ["budget", "--component", "table1-2pin", "--mode", "analytic", "--spp", "4", "--out", "{tmp}/new"],
        "spp: only rendered budgets render",
    ),
    "budget ranked by a figure it has not": (
        ["budget", "--component", "table1-2pin", "--mode", "analytic", "--rank-by", "envelope", "--out", "{tmp}/new"],
        "rank_by: 'envelope' is not a figure of this budget",
    ),
    "envelope flag with a pose method": (
        ["estimate", "{dir}", "--method", "joint", "--envelope", "raster"],
        "--envelope applies only with --method envelope, not --method joint",
    ),
    "envelope angles with a pose method": (
        ["estimate", "{dir}", "--method", "map", "--angles", "fitted"],
        "--angles applies only with --method envelope",
    ),
    "outer iterations with another estimator": (
        ["simulate", "--estimator", "joint", "--outer-iterations", "5", "--json", "{tmp}/sim.json"],
        "--outer-iterations applies only to --estimator iterative",
    ),
    "NaN angle": (
        ["render", "--component", "table1-2pin", "--angles", "0,nan,90", "--out", "{tmp}/new"],
        "commanded angles: nan is not a shaft angle in degrees (-360 to 720), in '0,nan,90'",
    ),
    "angle beyond two turns": (
        ["render", "--component", "table1-2pin", "--angles", "0,1000", "--out", "{tmp}/new"],
        "commanded angles: 1000 is not a shaft angle",
    ),
    "the same angle twice": (
        ["render", "--component", "table1-2pin", "--angles", "0,90,450", "--out", "{tmp}/new"],
        "views 1 and 2 (90 and 450 deg) are at the same shaft angle",
    ),
    "one angle": (
        ["render", "--component", "table1-2pin", "--angles", "45", "--out", "{tmp}/new"],
        "commanded angles: at least 2 are needed, got '45'",
    ),
    "zero trials": (
        ["render", "--component", "table1-2pin", "--angles", ANGLES, "--trials", "0", "--out", "{tmp}/new"],
        "trials must be at least 1, got 0",
    ),
    "estimate --json over the truth": (
        ["estimate", "{dir}", "--method", "joint", "--json", "{dir}/truth.json"],
        "would overwrite the dataset's truth.json",
    ),
    "score --json over the manifest": (
        ["score", "{dir}", "--json", "{dir}/manifest.json"],
        "would overwrite the dataset's manifest.json",
    ),
    "estimate --json into the images": (
        ["estimate", "{dir}", "--method", "joint", "--json", "{dir}/images/trial_0000/view_00.png"],
        "is inside the dataset's images",
    ),
    "validate --json over the truth": (
        ["validate", "--component", "table1-2pin", "--trials", "2", "--out", "{dir}", "--json", "{dir}/truth.json"],
        "would overwrite the dataset's truth.json",
    ),
    "render --out is a file": (_render("{dir}/score.json"), "score.json: is a file, not a folder"),
    "render over a different dataset": (
        _render("{dir}", seed=SEED + 1),
        "holds a different dataset (seed differ)",
    ),
    "render into a folder that is not a dataset": (_render("{dir}/images"), "is not empty and holds no manifest.json"),
    "occlusion check at a spp the sampler cannot stratify": (
        [
            "occlusion",
            "--component",
            "table1-2pin",
            "--json",
            "{tmp}/new/occ.json",
            "--check",
            "{tmp}/new/check",
            "--spp",
            "8",
        ],
        "--spp: the stratified sampler needs a square spp",
    ),
    "occlusion check with a zero step": (
        [
            "occlusion",
            "--component",
            "table1-2pin",
            "--json",
            "{tmp}/new/occ.json",
            "--check",
            "{tmp}/new/check",
            "--step-deg",
            "0",
        ],
        "--step-deg must be positive",
    ),
    "a Mitsuba variant that is not built": (
        ["render", "--component", "table1-2pin", "--angles", ANGLES, "--variant", "bogus_mono", "--out", "{tmp}/new"],
        "no usable Mitsuba variant: bogus_mono: not built",
    ),
    "--force over an unreadable manifest": (
        ["render", "--component", "table1-2pin", "--angles", ANGLES, "--out", "{tmp}/junk", "--force"],
        "only a dataset whose manifest can be read is replaced",
    ),
}


@pytest.mark.render
@pytest.mark.parametrize("case", FLAG_CASES)
def test_contradictory_or_unsafe_flags_are_refused(tmp_path, capsys, copy, case):
    argv, needle = FLAG_CASES[case]
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "manifest.json").write_text("{truncated")
    (tmp_path / "junk" / "truth.json").write_text("{}")
    refused(capsys, tmp_path, [a.format(dir=copy, tmp=tmp_path) for a in argv], needle)
    assert not (tmp_path / "new").exists() and not (tmp_path / "sim.json").exists()


@pytest.mark.render
def test_force_replaces_only_what_the_rig_wrote(tmp_path, capsys, copy):
    notes = copy / "notes.txt"
    notes.write_text("lab notes: keep")
    mine = copy / "images" / "trial_0000" / "mine.tif"
    mine.write_bytes(b"a user's own image")
    checkpoint = copy / ".estimates-joint-0123456789abcdef.partial"  # a killed estimate's, and its temporary
    checkpoint.mkdir()
    (checkpoint / "key.json").write_text("{}")
    (checkpoint / "trial_0000.json").write_text("{}")
    (copy / ".score.json.abcd1234.tmp.json").write_text("{")
    foreign = copy / ".mine.partial"  # named like a checkpoint, holding a user's file: stays
    foreign.mkdir()
    (foreign / "keep.txt").write_text("keep")
    old_images = {n: sha256_file(copy / n) for n in _manifest(copy)["checksums"]}
    capsys.readouterr()
    assert main(_render(copy, "--force", seed=SEED + 1)) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "kept 3 that the rig did not write: .mine.partial/keep.txt, images/trial_0000/mine.tif, notes.txt" in err
    assert not checkpoint.exists() and not (copy / ".score.json.abcd1234.tmp.json").exists()
    assert (foreign / "keep.txt").read_text() == "keep"
    assert notes.read_text() == "lab notes: keep" and mine.read_bytes() == b"a user's own image"
    m = _manifest(copy)
    assert m["settings"]["seed"] == SEED + 1 and m["complete"]
    assert not (copy / "estimates-joint.json").exists() and not (copy / "score.json").exists()
    assert set(m["checksums"]) == set(old_images)
    assert any(sha256_file(copy / n) != d for n, d in old_images.items())  # re-rendered with the new seed
    truth = json.loads((copy / "truth.json").read_text())
    assert len(truth["trials"]) == 2
    from rig.data import verify_dataset

    assert verify_dataset(copy) == []


@pytest.mark.render
def test_force_into_a_folder_without_a_manifest_keeps_what_is_there(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "readme.md").write_text("not ours")
    (out / "truth.json").write_text('{"stale": true}')  # a stale truth would be scored against: it goes
    capsys.readouterr()
    assert main(_render(out, "--force")) == 0
    assert (out / "readme.md").read_text() == "not ours"
    assert "stale" not in (out / "truth.json").read_text()
    assert "kept 1 that the rig did not write: readme.md" in capsys.readouterr().err


@pytest.mark.render
def test_resume_of_the_same_dataset_needs_no_force(tmp_path, capsys, copy):
    before = snapshot(copy)
    assert main(_render(copy)) == 0
    assert snapshot(copy) == before  # every view verified, nothing rewritten


# --------------------------------------------------------------------------- end to end


@pytest.mark.render
@pytest.mark.parametrize("kind", ["spec", "image", "flags"])
def test_the_installed_command_prints_one_line_and_no_traceback(tmp_path, copy, kind):
    if kind == "spec":
        path = tmp_path / "bin.toml"
        path.write_bytes(bytes(range(256)))
        argv, needle = ["render", "--component", str(path), "--out", str(tmp_path / "new")], f"{path}: binary file"
    elif kind == "image":
        _truncate(copy)
        argv, needle = ["estimate", str(copy), "--method", "iterative"], "view_01.png: does not match its SHA-256"
    else:
        argv, needle = ["estimate", str(copy), "--method", "joint", "--envelope", "raster"], "applies only with"
    before = snapshot(tmp_path)
    proc = subprocess.run([RIG, *argv], capture_output=True, text=True)
    assert_refused(proc.returncode, proc.stderr, needle)
    assert proc.stdout == ""
    assert snapshot(tmp_path) == before
