"""``rig experiment paper-000`` end to end on a reduced plan, its determinism, and ``rig bench``."""

import csv
import json

import pytest

from rig.cli import main
from rig.experiments import BOUNDS, FIGURES, reduced_plan, run_plan

PROMISED = [f"{f.name}.{ext}" for f in FIGURES for ext in ("png", "csv", "json")] + [
    "table2.csv",
    "table2.json",
    "table2.png",
    "summary.md",
    "experiment.json",
]


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def reduced_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper-000")
    code = main(
        [
            "experiment",
            "paper-000",
            "--out",
            str(out),
            "--reduced",
            "--trials",
            "12",
            "--timing-trials",
            "2",
            "--workers",
            "1",
        ]
    )
    return code, out


def test_reduced_experiment_writes_every_promised_file(reduced_run):
    code, out = reduced_run
    assert code == 0
    missing = [name for name in PROMISED if not (out / name).is_file()]
    assert not missing
    for name in PROMISED:
        if name.endswith(".png"):
            assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporary files


def test_figure_files_hold_every_series_and_point(reduced_run):
    _, out = reduced_run
    plan = reduced_plan()
    for figure in FIGURES:
        rows = _rows(out / f"{figure.name}.csv")
        series = {r["series"] for r in rows}
        assert series == set(figure.estimators) | set(BOUNDS)
        points = len(plan.levels[figure.name]) * len(plan.figure_angle_errors(figure))
        assert len(rows) == points * len(series)
        payload = json.loads((out / f"{figure.name}.json").read_text())
        assert len(payload["bound_checks"]) == points
        for row in rows:
            value = float(row["max_error_mm"])
            assert value > 0
            if row["series"] in BOUNDS:  # the bound is drawn as 3 sigma of the worst pin and coordinate
                assert value == pytest.approx(3 * float(row["max_std_mm"]))
            else:  # |m| + 3 std is at least 3 std
                assert value >= 3 * float(row["max_std_mm"]) - 1e-15


def test_the_default_cell_is_the_same_in_every_figure(reduced_run):
    _, out = reduced_run
    key = ("iterative", "0.5")
    values = []
    for figure in FIGURES:
        rows = _rows(out / f"{figure.name}.csv")
        values += [r["max_error_mm"] for r in rows if (r["series"], r["angle_error_deg"]) == key]
    assert len(values) == len(FIGURES) and len(set(values)) == 1


def test_summary_names_every_figure_and_claim(reduced_run):
    _, out = reduced_run
    text = (out / "summary.md").read_text()
    for title in ("Fig. 4", "Fig. 5", "Fig. 6", "Fig. 7", "Fig. 8", "Table 2", "Targets of the issue"):
        assert title in text
    payload = json.loads((out / "experiment.json").read_text())
    assert payload["claims"] and all(c["verdict"] in ("agrees", "disagrees", "n/a") for c in payload["claims"])
    table2 = _rows(out / "table2.csv")
    assert {(r["pins"], r["views"]) for r in table2} == {("2", "3"), ("2", "8"), ("8", "3"), ("8", "8")}


def test_rerun_is_identical_whatever_the_worker_count():
    plan = reduced_plan(trials=6, timing_trials=1)
    serial = run_plan(plan, workers=1)
    parallel = run_plan(plan, workers=2)
    assert json.dumps(serial["cells"], sort_keys=True) == json.dumps(parallel["cells"], sort_keys=True)


@pytest.mark.parametrize(
    "argv",
    [
        ["experiment", "paper-001", "--out", "x"],
        ["experiment", "paper-000", "--out", "x", "--trials", "1"],
        ["experiment", "paper-000", "--out", "x", "--workers", "0"],
    ],
)
def test_bad_experiment_arguments_exit_2(argv, tmp_path, capsys):
    argv = [a if a != "x" else str(tmp_path / "out") for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rig: error:")
    assert not (tmp_path / "out").exists()


def test_bench_json_has_the_8x8_median(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--trials", "2", "--cell-trials", "2", "--json", str(path)]) == 0
    payload = json.loads(path.read_text())
    for estimator in ("noniterative", "iterative", "joint", "map"):
        stats = payload["solve_ms"][estimator]["8x8"]
        assert stats["median"] > 0 and stats["n"] == 2
        assert len(payload["solve_ms"][estimator]) == 20  # the Table-2 grid
    assert payload["machine"]["before"]["cores"] >= 1
    assert payload["software"]["numpy"]
