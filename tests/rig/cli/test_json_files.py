"""Every JSON file the rig writes is strict JSON (RFC 8259): the commands that write JSON, run on
tiny inputs, and every ``*.json`` they leave read back by a parser that refuses the NaN, Infinity
and -Infinity tokens (as jq, browsers and most languages do); and a statistic over no values
printed as ``-`` (rig envelope-study once ended in KeyError 'mean' on it).

Not run here, for their cost: ``rig experiment`` (13 s for a reduced run) and ``rig check-render``
(30 s); they write through the same encoder (rig.core.write_json_atomic).
"""

import json
import shutil
from pathlib import Path

import pytest

from rig.cli import main

ROOT = Path(__file__).parents[3]


def strict_loads(text: str):
    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def run(argv: list[str]) -> None:
    code = main([str(a) for a in argv])
    assert code == 0, argv


def assert_all_strict(folder: Path, at_least: int) -> list[Path]:
    paths = sorted(folder.rglob("*.json"))
    assert len(paths) >= at_least, [str(p) for p in paths]
    for path in paths:
        try:
            strict_loads(path.read_text())
        except ValueError as exc:
            pytest.fail(f"{path}: {exc}")
    return paths


def test_analytic_commands_write_strict_json(tmp_path):
    sweep = tmp_path / "s.toml"
    # the envelope-free pose rows carry envelope_ms = NaN: the case that wrote NaN tokens before
    sweep.write_text('name = "t"\ncomponent = "table1-2pin"\ntrials = 2\nmethods = ["map"]\n[grid]\nviews = [4]\n')
    run(["simulate", "--trials", "2", "--json", tmp_path / "simulate.json"])
    run(["demo", "--trials", "2", "--json", tmp_path / "demo.json"])
    run(["bench", "--trials", "1", "--cell-trials", "2", "--json", tmp_path / "bench.json"])
    run(["occlusion", "--component", "table1-2pin", "--json", tmp_path / "occlusion.json"])
    # table1-2pin has no two pins in a row: its pitch statistics are over no values
    run(
        ["envelope-study", "--component", "table1-2pin", "--trials", "1", "--angle-error-deg", "0.5"]
        + ["--angles", "true", "--envelope", "exact", "--json", tmp_path / "envelope.json"]
    )
    run(["sweep", sweep, "--out", tmp_path / "sweep", "--workers", "1", "--quiet"])
    names = {p.name for p in assert_all_strict(tmp_path, 10)}
    assert {"simulate.json", "demo.json", "bench.json", "occlusion.json", "envelope.json"} <= names
    assert {"sweep.json", "cells.json", "run.json", "trial_0000.json"} <= names


def test_dataset_commands_write_strict_json(tmp_path):
    ds = tmp_path / "ds"
    shutil.copytree(ROOT / "tests/data/regress-4pin", ds)
    run(["estimate", ds, "--method", "joint", "--json", tmp_path / "estimate.json"])
    run(["estimate", ds, "--method", "envelope"])
    run(["score", ds, "--json", tmp_path / "score.json"])
    run(["regress", ds, "--baseline", ds / "baseline.json", "--json", tmp_path / "regress.json"])
    run(["regress", ds, "--write-baseline", tmp_path / "baseline.json"])
    names = {p.name for p in assert_all_strict(tmp_path, 10)}
    assert {"estimates-joint.json", "estimates-envelope.json", "score.json", "regress.json", "baseline.json"} <= names


def test_envelope_study_of_a_part_with_no_row_prints_dashes(capsys):
    """table1-2pin has no two pins in a row, so no pitch error: its statistics print as -, not KeyError 'mean'."""
    argv = ["envelope-study", "--component", "table1-2pin", "--trials", "1", "--angle-error-deg", "0.5"]
    assert main([*argv, "--angles", "true", "--envelope", "exact"]) == 0
    row = capsys.readouterr().out.strip().splitlines()[-1].split("|")
    assert [c.split() for c in row[1:3]] == [["-", "-", "-", "-"], ["-"]]  # |e| mean std max min, e mean
    assert len(row[3].split()) >= 3 and "-" not in row[3].split()[:3]  # the corrections are there


@pytest.mark.render
def test_rendering_commands_write_strict_json(tmp_path, capsys):
    out = tmp_path / "v"
    run(
        ["validate", "--component", "table1-2pin", "--trials", "2", "--spp", "4", "--angles", "0,90,200"]
        + ["--out", out, "--json", tmp_path / "validate.json"]
    )
    run(["check-edges", "--rows", "4", "--json", tmp_path / "check-edges.json"])
    names = {p.name for p in assert_all_strict(tmp_path, 10)}
    assert {"manifest.json", "truth.json", "score.json", "validate.json", "check-edges.json"} <= names
    # what rig validate leaves is a folder rig report opens (it wrote score.json)
    capsys.readouterr()
    run(["report", out])
    assert (out / "report.html").is_file()
