"""rig regress: the committed set against its baseline, a worsened pipeline, improvements, foreign baselines."""

import dataclasses
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from rig.cli import main
from rig.harness import METHODS, make_baseline, metrics

DATA = Path(__file__).parents[3] / "tests" / "data" / "regress-4pin"
BASELINE = DATA / "baseline.json"


def snapshot(folder: Path) -> dict:
    """Every file under a folder and its SHA-256."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def without_timing(methods: dict) -> dict:
    return {m: {k: v for k, v in s.items() if k != "median_ms_per_part"} for m, s in methods.items()}


def record_writes(monkeypatch) -> list[Path]:
    """Where the rig creates files (rig.core's atomic writes) and folders, while the test runs."""
    import tempfile

    made = []
    mkstemp, mkdir = tempfile.mkstemp, Path.mkdir

    def recording_mkstemp(*args, **kwargs):
        made.append(Path(kwargs.get("dir") or "."))  # rig.core.atomic_path passes dir=
        return mkstemp(*args, **kwargs)

    def recording_mkdir(self, *args, **kwargs):
        made.append(self)
        return mkdir(self, *args, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", recording_mkstemp)
    monkeypatch.setattr(Path, "mkdir", recording_mkdir)
    return made


def test_committed_set_matches_its_baseline_and_is_only_read(tmp_path, capsys, monkeypatch):
    before = snapshot(DATA)
    made = record_writes(monkeypatch)
    out = tmp_path / "regress.json"
    assert main(["regress", str(DATA), "--baseline", str(BASELINE), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    payload = json.loads(out.read_text())
    assert {r["method"] for r in payload["rows"]} == set(METHODS)
    assert payload["rows"] and all(r["verdict"] == "same" for r in payload["rows"])
    assert payload["counts"]["same"] == len(payload["rows"]) and not payload["regressions"]
    assert f"{len(payload['rows'])} same" in printed and "no regression" in printed
    # the baseline's every figure is compared, per-pin bounds included
    baseline = json.loads(BASELINE.read_text())
    assert len(payload["rows"]) == sum(len(metrics(s)) for s in baseline["methods"].values())
    # nothing written into the dataset, not even for a while, and nothing changed
    assert made and not [p for p in made if p.resolve().is_relative_to(DATA.resolve())]
    assert snapshot(DATA) == before


def test_rerun_gives_identical_statistics():
    first, second = make_baseline(DATA), make_baseline(DATA)
    assert first["dataset"] == second["dataset"] == json.loads(BASELINE.read_text())["dataset"]
    assert without_timing(first["methods"]) == without_timing(second["methods"])


def _bias_iterative(monkeypatch, bias_x_mm: float) -> None:
    """Worsen one estimator in-process: the iterative fit's tips shifted in x."""
    import rig.evaluate._estimate as module

    original = module.run_estimator

    def biased(name, *args, **kwargs):
        fit = original(name, *args, **kwargs)
        if name != "iterative":
            return fit
        return dataclasses.replace(fit, tips_mm=fit.tips_mm + np.array([bias_x_mm, 0.0, 0.0]))

    monkeypatch.setattr(module, "run_estimator", biased)


def test_a_worsened_estimator_is_a_regression_named_by_method_and_metric(monkeypatch, tmp_path, capsys):
    _bias_iterative(monkeypatch, 0.02)  # 20 um, twice the set's iterative max_error_mm
    out = tmp_path / "regress.json"
    assert main(["regress", str(DATA), "--baseline", str(BASELINE), "--json", str(out)]) == 1
    printed = capsys.readouterr().out
    payload = json.loads(out.read_text())
    regressed = {(r["method"], r["metric"]) for r in payload["regressions"]}
    assert ("iterative", "max_error_mm") in regressed
    assert {m for m, _ in regressed} == {"iterative"}
    # the other methods run the same pipeline and stay the same
    assert all(r["verdict"] == "same" for r in payload["rows"] if r["method"] != "iterative")
    summary = next(line for line in printed.splitlines() if " figures: " in line)
    assert "REGRESSION: " in summary and "iterative max_error_mm" in summary
    row = next(r for r in payload["rows"] if (r["method"], r["metric"]) == ("iterative", "max_error_mm"))
    assert row["change"] > row["allowed"] > 0


def test_a_worsened_envelope_is_a_regression_of_its_pitch(monkeypatch, tmp_path):
    import rig.evaluate._envelope as module

    original = module.estimate_envelope

    def stretched(*args, **kwargs):  # the pin centres spread by 0.1 %: ~0.01 mm on the 10.5 mm pitch
        res = original(*args, **kwargs)
        return dataclasses.replace(res, centres_xz=res.centres_xz * 1.001)

    monkeypatch.setattr(module, "estimate_envelope", stretched)
    out = tmp_path / "regress.json"
    assert main(["regress", str(DATA), "--baseline", str(BASELINE), "--json", str(out)]) == 1
    payload = json.loads(out.read_text())
    regressed = {(r["method"], r["metric"]) for r in payload["regressions"]}
    assert {("envelope", "pitch_abs_mean_mm"), ("envelope", "pitch_max_abs_mm")} <= regressed
    assert {m for m, _ in regressed} == {"envelope"}


def test_a_change_within_the_tolerance_is_worse_not_a_regression(monkeypatch, tmp_path):
    _bias_iterative(monkeypatch, 0.02)
    out = tmp_path / "regress.json"
    # 20 um on ~10 um figures is within a 1000 % tolerance
    assert main(["regress", str(DATA), "--baseline", str(BASELINE), "--tolerance", "1000%", "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    row = next(r for r in payload["rows"] if (r["method"], r["metric"]) == ("iterative", "max_error_mm"))
    assert row["verdict"] == "worse" and not payload["regressions"]


def test_a_baseline_with_worse_figures_reports_better(tmp_path, capsys):
    worse = json.loads(BASELINE.read_text())
    s = worse["methods"]["joint"]
    s["failures"] += 1
    s["max_error_mm"] *= 1.5
    s["per_pin"][0]["bound_mm"][2] *= 1.5
    worse["methods"]["envelope"]["pitch_error_mm"]["max_abs"] *= 1.5
    path = tmp_path / "worse.json"
    path.write_text(json.dumps(worse))
    out = tmp_path / "regress.json"
    assert main(["regress", str(DATA), "--baseline", str(path), "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    verdicts = {(r["method"], r["metric"]): r["verdict"] for r in payload["rows"]}
    pin = s["per_pin"][0]["pin"]
    for key in (
        ("joint", "failures"),
        ("joint", "max_error_mm"),
        ("joint", f"{pin} bound_z_mm"),
        ("envelope", "pitch_max_abs_mm"),
    ):
        assert verdicts.pop(key) == "better"
    assert set(verdicts.values()) == {"same"}
    printed = capsys.readouterr().out
    assert f"{pin} bound_z_mm" in printed  # a changed per-pin bound is printed without --all
    assert "4 better" in printed and "no regression" in printed


@pytest.mark.render
def test_render_writes_a_baseline_and_one_of_another_set_is_refused(tmp_path, capsys):
    other, other_baseline = tmp_path / "other", tmp_path / "other.json"
    assert (
        main(
            [
                "render",
                "--component",
                "table1-2pin",
                "--trials",
                "2",
                "--angles",
                "0,120,240",
                "--spp",
                "4",
                "--out",
                str(other),
                "--baseline",
                str(other_baseline),
            ]
        )
        == 0
    )
    assert main(["regress", str(other), "--baseline", str(other_baseline)]) == 0  # its own set passes
    capsys.readouterr()
    assert main(["regress", str(DATA), "--baseline", str(other_baseline)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rig: error:")
    assert "component table1-2pin (baseline) vs table1-4pin (here)" in err[0] and "trials 2" in err[0]


def _drop_last_trial(src: Path, dst: Path) -> None:
    """A consistent smaller dataset: the first trials of ``src``."""
    shutil.copytree(src, dst)
    manifest = json.loads((dst / "manifest.json").read_text())
    last = manifest["views"].pop()
    for name in last["files"]:
        del manifest["checksums"][name]
        (dst / name).unlink()
    manifest["settings"]["trials"] -= 1
    (dst / "manifest.json").write_text(json.dumps(manifest))
    truth = json.loads((dst / "truth.json").read_text())
    truth["trials"].pop()
    (dst / "truth.json").write_text(json.dumps(truth))


def test_a_baseline_of_a_subset_or_other_images_is_refused_naming_the_mismatch(tmp_path, capsys):
    subset, subset_baseline = tmp_path / "subset", tmp_path / "subset.json"
    _drop_last_trial(DATA, subset)
    assert main(["regress", str(subset), "--write-baseline", str(subset_baseline)]) == 0
    forged = json.loads(BASELINE.read_text())
    forged["dataset"]["images_sha256"] = "0" * 64
    (tmp_path / "forged.json").write_text(json.dumps(forged))
    capsys.readouterr()
    for path, named in (
        (subset_baseline, "trials 3 (baseline) vs 4 (here)"),
        (tmp_path / "forged.json", "the images differ"),
    ):
        assert main(["regress", str(DATA), "--baseline", str(path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and named in err[0]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--baseline", "{data}/manifest.json"], "not a rig regress baseline"),
        (["--baseline", "{tmp}/missing.json"], "not found"),
        (["--baseline", "{tmp}/notjson.json"], "not JSON"),
        (["--baseline", "{tmp}/malformed.json"], "methods.joint"),
        (["--baseline", "{baseline}", "--tolerance", "-0.1"], "--tolerance"),
        (["--baseline", "{baseline}", "--tolerance", "five"], "--tolerance"),
        (["--baseline", "{baseline}", "--tolerance-mm", "nan"], "--tolerance-mm"),
        (["--baseline", "{baseline}", "--json", "{data}/truth.json"], "truth.json"),
        (["--write-baseline", "{data}/images/trial_0000/view_00.png"], "images"),
        ([], "--baseline"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, message, tmp_path, capsys):
    (tmp_path / "notjson.json").write_text("{not json")
    malformed = json.loads(BASELINE.read_text())
    del malformed["methods"]["joint"]["per_pin"]
    (tmp_path / "malformed.json").write_text(json.dumps(malformed))
    before = snapshot(DATA)
    argv = [a.format(data=DATA, tmp=tmp_path, baseline=BASELINE) for a in argv]
    assert main(["regress", str(DATA), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rig: error:") and message in err[0]
    assert snapshot(DATA) == before


def test_render_refuses_a_baseline_path_over_the_dataset_before_rendering(tmp_path, capsys):
    out = tmp_path / "set"
    assert (
        main(
            [
                "render",
                "--component",
                "table1-2pin",
                "--trials",
                "2",
                "--angles",
                "0,120,240",
                "--spp",
                "4",
                "--out",
                str(out),
                "--baseline",
                str(out / "truth.json"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "truth.json" in err[0] and not out.exists()
