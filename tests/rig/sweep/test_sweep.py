"""rig sweep: the sweep file, Dask runs on a LocalCluster and on a real scheduler with two workers,
analytic trials solved in batches with the one-at-a-time answers, resume after a SIGKILL, a worker
killed mid-sweep, failed trials, rendered mode."""

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rig.cli import main
from rig.harness import run_cell
from rig.sim import Scenario
from rig.sweep import TIMING_COLUMNS, load_sweep
from rig.sweep._run import TASKS_PER_SLOT, trials_per_task

SWEEPS = Path(__file__).resolve().parents[3] / "scenes" / "sweeps"
TINY = SWEEPS / "tiny.toml"
TINY_RENDERED = SWEEPS / "tiny-rendered.toml"
BIN = Path(sys.executable).parent
CONTRACT_COLUMNS = [
    "cell",
    "cell_key",
    "angle_error_deg",
    "pins",
    "method",
    "mode",
    "trial",
    "status",
    "error",
    "max_abs_error_xz_mm",
    "max_abs_error_y_mm",
    "errors_mm",
    "pitch_errors_mm",
    "render_s",
    "features_ms",
    "fit_ms",
    "envelope_ms",
    "task_s",
    "worker",
]


def _table(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "trials.parquet")


def _assert_same_numbers(a: pd.DataFrame, b: pd.DataFrame) -> None:
    cols = [c for c in a.columns if c not in TIMING_COLUMNS]
    pd.testing.assert_frame_equal(a[cols].reset_index(drop=True), b[cols].reset_index(drop=True), check_exact=True)


def _cells(out: Path) -> list[dict]:
    """cells.json without its timing fields."""
    return [
        {k: v for k, v in c.items() if not k.startswith("median_")}
        for c in json.loads((out / "cells.json").read_text())
    ]


def _results_files(out: Path) -> list[Path]:
    return sorted((out / "results").glob("cell_*/trial_*.json"))


def _env() -> dict:
    return {**os.environ, "HOME": os.environ["HOME"], "PYTHONUNBUFFERED": "1"}


def _stop(proc: subprocess.Popen) -> None:
    """End a process group this test started (SIGTERM, then SIGKILL)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def _wait_for_files(out: Path, n: int, proc: subprocess.Popen, timeout_s: float = 120) -> None:
    end = time.monotonic() + timeout_s
    while len(_results_files(out)) < n:
        assert proc.poll() is None, f"rig sweep ended (rc {proc.returncode}) before {n} results were written"
        assert time.monotonic() < end, f"fewer than {n} results files after {timeout_s} s"
        time.sleep(0.01)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny analytic sweep run once, uninterrupted, on a two-process LocalCluster."""
    out = tmp_path_factory.mktemp("sweep") / "reference"
    assert main(["sweep", str(TINY), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """A real Dask scheduler and two workers, each its own process group on localhost."""
    tmp = tmp_path_factory.mktemp("dask")
    sched_file = tmp / "scheduler.json"
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [
                    str(BIN / "dask"),
                    "scheduler",
                    "--scheduler-file",
                    str(sched_file),
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                ],
                start_new_session=True,
                env=_env(),
                cwd=tmp,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        end = time.monotonic() + 60
        while not sched_file.is_file():
            assert time.monotonic() < end and procs[0].poll() is None, "the Dask scheduler did not start"
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        str(BIN / "dask"),
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                        "--local-directory",
                        str(tmp / f"w{i}"),
                        "--name",
                        f"w{i}",
                    ],
                    start_new_session=True,
                    env=_env(),
                    cwd=tmp,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=90)
        yield {"address": address, "workers": procs[1:]}
    finally:
        for p in reversed(procs):
            _stop(p)


def test_analytic_sweep_gives_run_cell_numbers(reference):
    """Every cell's trials and statistic are those of rig.harness.run_cell with the cell's seed."""
    sweep = load_sweep(TINY)
    table = _table(reference)
    assert list(table.columns)[:3] == ["cell", "cell_key", "angle_error_deg"]
    assert set(CONTRACT_COLUMNS) <= set(table.columns)
    assert len(table) == len(sweep.cells) * sweep.spec.trials * 4
    assert not table.duplicated(["cell", "trial", "method"]).any()
    assert (table["status"] == "ok").all() and (table["error"] == "").all()
    assert len(_results_files(reference)) == sweep.tasks
    csv = pd.read_csv(reference / "trials.csv", keep_default_na=False)
    assert list(csv.columns) == list(table.columns)
    for col in ("cell", "trial", "pins", "method", "status", "errors_mm"):
        assert csv[col].tolist() == table[col].tolist()
    np.testing.assert_array_equal(csv["max_abs_error_xz_mm"].to_numpy(float), table["max_abs_error_xz_mm"])
    cells = json.loads((reference / "cells.json").read_text())
    assert len(cells) == len(sweep.cells) * 4
    for c in sweep.cells:
        scenario = Scenario.from_specs(c.component, c.rig)
        assert len(c.component.pins) == c.overrides["pins"]
        assert c.rig.shaft.amplitude_deg == c.overrides["angle_error_deg"]
        for m in c.methods:
            expected = run_cell(scenario, m, sweep.spec.trials, c.seed)
            rows = table[(table["cell"] == c.index) & (table["method"] == m)].sort_values("trial")
            got = np.array([json.loads(s) for s in rows["errors_mm"]])
            np.testing.assert_array_equal(got, expected.errors_mm)
            entry = next(e for e in cells if e["cell"] == c.index and e["method"] == m)
            assert entry["max_error_mm"] == expected.summary(None)["max_error_mm"]
            assert entry["ok"] == sweep.spec.trials and entry["failures"] == 0
    run = json.loads((reference / "run.json").read_text())
    assert run["tasks_computed"] == sweep.tasks and run["tasks_skipped"] == 0
    assert run["scheduler"] == "LocalCluster(2)" and run["workers"] == 2
    assert table["worker"].nunique() == 2


def test_analytic_tasks_batch_trials_with_the_one_at_a_time_answers(reference):
    """An analytic task solves a run of a cell's trials together; each trial's errors are those of
    its own fit, one trial at a time (run_estimator on the trial alone), to 1e-9 mm."""
    from rig.evaluate import run_estimator
    from rig.sim import rig_calibration, simulate_trial, trial_rng

    sweep = load_sweep(TINY)
    run = json.loads((reference / "run.json").read_text())
    assert run["trials_per_task"] == trials_per_task("analytic", sweep.tasks, 2) > 1
    assert run["dask_tasks"] == sweep.tasks // run["trials_per_task"] >= TASKS_PER_SLOT * 2
    table = _table(reference)
    worst = 0.0
    for c in sweep.cells:
        scenario = Scenario.from_specs(c.component, c.rig)
        calibration = rig_calibration(c.rig)
        for t in range(sweep.spec.trials):
            sim = simulate_trial(scenario, trial_rng(c.seed, t))
            for m in c.methods:
                alone = run_estimator(m, scenario, sim.observations_uv, sim.commanded_rad, calibration)
                row = table[(table["cell"] == c.index) & (table["trial"] == t) & (table["method"] == m)]
                got = np.array(json.loads(row["errors_mm"].item()))
                worst = max(worst, float(np.abs(got - (alone.tips_mm - sim.tips_mm)).max()))
    assert worst <= 1e-9, worst


def test_a_fit_that_fails_on_one_trial_fails_that_trials_rows_only(reference, tmp_path, monkeypatch):
    """In a batch, a trial its fits refuse (a NaN observation) gets the message each fit raises on
    it alone; the other trials of its task keep their numbers."""
    from distributed import Client

    import rig.sweep._task as task
    from rig.evaluate import run_estimator
    from rig.sim import rig_calibration
    from rig.sweep import run_sweep

    real = task.simulate_trial
    spoiled = {}

    def with_a_nan(scenario, rng):
        trial = real(scenario, rng)
        if len(scenario.component.pins) == 8 and (not spoiled or np.array_equal(trial.tips_mm, spoiled["tips"])):
            spoiled["tips"] = trial.tips_mm
            trial.observations_uv[3, 5, 0] = np.nan
            spoiled["trial"] = trial
        return trial

    monkeypatch.setattr(task, "simulate_trial", with_a_nan)
    sweep = load_sweep(TINY)
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0") as client:
        run = run_sweep(sweep, tmp_path / "nan", client=client, progress=False)
    assert run["trials_per_task"] > 1
    table = _table(tmp_path / "nan")
    failed = table[table["status"] == "failed"]
    assert len(failed) == 4 and failed["trial"].nunique() == 1 and failed["cell"].nunique() == 1
    c = sweep.cells[int(failed["cell"].iloc[0])]
    scenario, sim = Scenario.from_specs(c.component, c.rig), spoiled["trial"]
    for _, row in failed.iterrows():
        with pytest.raises(ValueError) as alone:
            run_estimator(row["method"], scenario, sim.observations_uv, sim.commanded_rad, rig_calibration(c.rig))
        assert row["error"] == f"ValueError: {alone.value}"
    ok = table[table["status"] == "ok"]
    _assert_same_numbers(ok, _table(reference).merge(ok[["cell", "trial", "method"]]))


def test_grid_growth_keeps_a_cells_draws(tmp_path):
    """A cell's seed depends on its own overrides only (and not on its method)."""
    small = load_sweep(TINY)
    bigger = tmp_path / "bigger.toml"
    bigger.write_text(TINY.read_text().replace("angle_error_deg = [0.1, 0.5]", "angle_error_deg = [0.05, 0.1, 0.5]"))
    grown = {c.key: c.seed for c in load_sweep(bigger).cells}
    assert all(grown[c.key] == c.seed for c in small.cells)
    assert len(set(grown.values())) == len(grown)


def test_occlusion_free_angles_are_planned_per_cell(tmp_path):
    """angles = "auto" gives each cell rig render --angles auto's plan for its own K views."""
    from rig.sim import plan_angles

    path = tmp_path / "auto.toml"
    path.write_text('component = "dp15"\ntrials = 4\nangles = "auto"\n[grid]\nviews = [6, 8]\n')
    sweep = load_sweep(path)
    for c in sweep.cells:
        k = c.overrides["views"]
        assert c.rig.shooting.angles_deg == [float(a) for a in plan_angles(c.component, c.rig, k)]
        assert len(c.rig.shooting.angles_deg) == k
        assert c.rig.shooting.angles_deg != [360.0 * i / k for i in range(k)]  # the even set is not free


def test_scheduler_with_two_workers_gives_the_local_numbers(reference, scheduler, tmp_path):
    out = tmp_path / "remote"
    assert main(["sweep", str(TINY), "--out", str(out), "--scheduler", scheduler["address"], "--quiet"]) == 0
    table = _table(out)
    _assert_same_numbers(table, _table(reference))
    assert table["worker"].nunique() == 2  # both worker processes ran trials
    run = json.loads((out / "run.json").read_text())
    assert run["scheduler"] == scheduler["address"] and run["workers"] == 2
    assert _cells(out) == _cells(reference)


def test_worker_killed_mid_sweep_loses_and_duplicates_nothing(reference, scheduler, tmp_path):
    out = tmp_path / "killed-worker"
    proc = subprocess.Popen(
        [str(BIN / "rig"), "sweep", str(TINY), "--out", str(out), "--scheduler", scheduler["address"], "--quiet"],
        start_new_session=True,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for_files(out, 15, proc)
        victim = scheduler["workers"][1]
        os.killpg(victim.pid, signal.SIGKILL)
        victim.wait(10)
        done_at_kill = len(_results_files(out))
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        _stop(proc)
    assert proc.returncode == 0, stdout + stderr
    sweep = load_sweep(TINY)
    assert done_at_kill < sweep.tasks, "the sweep ended before the worker was killed"
    table = _table(out)
    assert not table.duplicated(["cell", "trial", "method"]).any()
    _assert_same_numbers(table, _table(reference))
    run = json.loads((out / "run.json").read_text())
    assert run["tasks_computed"] == sweep.tasks and run["tasks_lost"] == 0
    assert len(_results_files(out)) == sweep.tasks


def test_sigkilled_sweep_resumes_with_only_the_missing_trials(reference, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [str(BIN / "rig"), "sweep", str(TINY), "--out", str(out), "--workers", "2", "--quiet"],
        start_new_session=True,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        _wait_for_files(out, 15, proc)
        os.killpg(proc.pid, signal.SIGKILL)  # the client and its LocalCluster's workers
        proc.wait(10)
    finally:
        _stop(proc)
    done = len(_results_files(out))
    sweep = load_sweep(TINY)
    assert 15 <= done < sweep.tasks
    assert not (out / "trials.parquet").exists()
    assert main(["sweep", str(TINY), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["tasks_skipped"] == done and run["tasks_computed"] == sweep.tasks - done
    _assert_same_numbers(_table(out), _table(reference))
    assert _cells(out) == _cells(reference)
    # nothing left to do: a third run computes nothing and rebuilds the same tables
    assert main(["sweep", str(TINY), "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / "run.json").read_text())["tasks_computed"] == 0
    _assert_same_numbers(_table(out), _table(reference))


def test_failed_trial_is_recorded_and_the_sweep_goes_on(reference, tmp_path, monkeypatch):
    from distributed import Client

    import rig.sweep._task as task
    from rig.sweep import run_sweep

    real = task.simulate_trial
    bad = {}

    def flaky(scenario, rng):
        trial = real(scenario, rng)
        if len(scenario.component.pins) == 8 and not bad:  # the first 8-pin trial drawn fails
            bad["tips"] = trial.tips_mm
        if bad and np.array_equal(trial.tips_mm, bad["tips"]):
            raise RuntimeError("injected failure")
        return trial

    monkeypatch.setattr(task, "simulate_trial", flaky)
    sweep = load_sweep(TINY)
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0") as client:
        run = run_sweep(sweep, tmp_path / "failing", client=client, progress=False)
    table = _table(tmp_path / "failing")
    failed = table[table["status"] == "failed"]
    assert len(failed) == 4 and failed["trial"].nunique() == 1 and failed["cell"].nunique() == 1
    assert (failed["error"] == "RuntimeError: injected failure").all()
    assert failed["max_abs_error_xz_mm"].isna().all() and (failed["errors_mm"] == "").all()
    assert run["complete"] and run["failed_rows"] == 4
    ref = _table(reference)
    ok = table[table["status"] == "ok"]
    _assert_same_numbers(ok, ref.merge(ok[["cell", "trial", "method"]]))
    cell = int(failed["cell"].iloc[0])
    entry = next(c for c in run["cells"] if c["cell"] == cell and c["method"] == "joint")
    assert entry["failures"] == 1 and entry["ok"] == sweep.spec.trials - 1
    assert entry["failure_reasons"] == {"RuntimeError: injected failure": 1}
    from rig.evaluate import max_error_statistic

    errors = np.array([json.loads(s) for s in ok[(ok["cell"] == cell) & (ok["method"] == "joint")]["errors_mm"]])
    assert entry["max_error_mm"] == max_error_statistic(errors)["max_error_mm"]


@pytest.mark.render
def test_rendered_sweep_matches_rig_render_and_resumes(tmp_path):
    from distributed import Client

    from rig.evaluate import estimate_dataset, estimate_envelope_dataset
    from rig.render import render_dataset
    from rig.sweep import run_sweep

    sweep = load_sweep(TINY_RENDERED)
    cell = sweep.cells[0]
    out = tmp_path / "rendered"
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0") as client:
        run_sweep(sweep, out, client=client, progress=False)
        table = _table(out)
        assert (table["status"] == "ok").all() and len(table) == 2 * 5
        assert (table["render_s"] > 0).all() and table["pitch_errors_mm"].ne("").sum() == 2
        # the same trials through rig render and rig estimate: the same images and the same errors
        ds = tmp_path / "dataset"
        render_dataset(
            cell.component,
            cell.rig,
            ds,
            trials=sweep.spec.trials,
            commanded_deg=cell.commanded_deg,
            seed=cell.seed,
            progress=False,
        )
        for t in range(sweep.spec.trials):
            for k in range(len(cell.commanded_deg)):
                name = f"trial_{t:04d}/view_{k:02d}.png"
                assert (out / "images/cell_0000" / name).read_bytes() == (ds / "images" / name).read_bytes()
        truth = json.loads((ds / "truth.json").read_text())
        for m in ("noniterative", "map"):
            for t in estimate_dataset(ds, m)["trials"]:
                row = table[(table["method"] == m) & (table["trial"] == t["trial"])].iloc[0]
                e = np.asarray(t["tips_mm"]) - np.asarray(truth["trials"][t["trial"]]["tips_mm"])
                np.testing.assert_array_equal(np.array(json.loads(row["errors_mm"])), e)
        for t in estimate_envelope_dataset(ds, "exact", "fitted")["trials"]:
            row = table[(table["method"] == "envelope") & (table["trial"] == t["trial"])].iloc[0]
            e = np.asarray(t["centres_xz_mm"]) - np.asarray(truth["trials"][t["trial"]]["tips_mm"])[:, [0, 2]]
            np.testing.assert_array_equal(np.array(json.loads(row["errors_mm"]), float)[:, [0, 2]], e)
        # resume: the trial without a results file is computed again, its images found identical
        (out / "results/cell_0000/trial_0001.json").unlink()
        run = run_sweep(sweep, out, client=client, progress=False)
    assert run["tasks_computed"] == 1 and run["tasks_skipped"] == 1
    _assert_same_numbers(_table(out), table)


BAD_SWEEPS = [
    ("trials = 4\n[grid]\nfoo_deg = [1]\n", "grid.foo_deg: unknown field"),
    ("trials = 4\n[grid]\nbit_depth = [10]\n", "grid.bit_depth[0]"),
    ("trials = 4\n[grid]\nangle_error_deg = [-1]\n", "grid.angle_error_deg[0]: must be >= 0"),
    ("trials = 4\n[grid]\nspp = [4]\n", "grid.spp: applies to rendered mode only"),
    ('trials = 4\nmode = "rendered"\n[[cells]]\nnoise_um = 1.0\n', "cells[0].noise_um: applies to analytic mode"),
    ('trials = 4\nmode = "rendered"\n[[cells]]\nspp = 5\n', "cells[0].spp: the stratified sampler needs a square"),
    ("trials = 4\n[grid]\npins = [99]\n", "grid.pins: no component named 'table1-99pin'"),
    ('trials = 4\n[grid]\ncomponent = ["nope"]\n', "grid.component: no component named 'nope'"),
    ('trials = 4\nmethods = ["envelope"]\n[grid]\nviews = [4]\n', "methods: 'envelope' is not a method of analytic"),
    ("trials = 4\n[grid]\nviews = [1]\n", "grid.views[0]: must be >= 2"),
    ("trials = 4\n", "grid: give either [grid] or [[cells]]"),
    ("trials = 0\n[grid]\nviews = [4]\n", "trials: must be positive"),
    ("trials = 4\n[grid]\nviews = 4\n", "grid.views"),
    ("trials = 4\n[[cells]]\nviews = 4\n[[cells]]\nviews = 4\n", "cells[1]: cell views=4 is listed twice"),
    (
        'trials = 4\nangles = "auto"\n[grid]\nviews = [80]\n',
        # the field is the sweep's, the reason rig.sim.commanded_angles's
        ("grid (cell views=80).angles: auto", "table1-4pin on default: no 80 occlusion-free shooting angles"),
    ),
    ('trials = 4\nangles = "every"\n[grid]\nviews = [4]\n', "angles: "),
]


@pytest.mark.parametrize("body,expected", BAD_SWEEPS)
def test_bad_sweep_file_is_one_line_exit_2(tmp_path, capsys, body, expected):
    path = tmp_path / "bad.toml"
    path.write_text('component = "table1-4pin"\n' + body)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"rig: error: {path}: ") and "\n" not in err
    assert all(needle in err for needle in ((expected,) if isinstance(expected, str) else expected)), err
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written


def test_a_different_sweep_into_the_same_folder_is_refused(reference, tmp_path, capsys):
    changed = tmp_path / "tiny.toml"
    changed.write_text(TINY.read_text().replace("seed = 7", "seed = 8").replace("trials = 30", "trials = 31"))
    before = {p: p.stat().st_mtime_ns for p in reference.rglob("*")}
    assert main(["sweep", str(changed), "--out", str(reference)]) == 2
    err = capsys.readouterr().err.strip()
    assert "holds a different sweep" in err and "seed" in err and "trials" in err and "\n" not in err
    assert {p: p.stat().st_mtime_ns for p in reference.rglob("*")} == before


def test_a_folder_being_written_is_refused(reference, capsys):
    from rig.core import folder_lock

    with folder_lock(reference, "another rig sweep"):
        assert main(["sweep", str(TINY), "--out", str(reference)]) == 2
    assert "is being written by another process" in capsys.readouterr().err


class _Terminal(io.StringIO):
    """A stderr that says it is a terminal, so that the progress bar draws."""

    def isatty(self) -> bool:
        return True


def test_progress_is_a_bar_on_the_stderr_of_the_moment(tmp_path, monkeypatch):
    """Trials done with rate and ETA, and the cells done, on sys.stderr as it is while the sweep runs
    (not the stream that was sys.stderr when rig.sweep was imported); nothing when progress is off."""
    from distributed import Client

    from rig.sweep import run_sweep

    small = tmp_path / "tiny.toml"  # the tiny sweep's 4 cells, 5 trials each
    small.write_text(TINY.read_text().replace("trials = 30", "trials = 5"))
    sweep = load_sweep(small)
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0") as client:
        stream = _Terminal()
        monkeypatch.setattr(sys, "stderr", stream)
        run_sweep(sweep, tmp_path / "shown", client=client)
        shown = stream.getvalue()
        stream = _Terminal()
        monkeypatch.setattr(sys, "stderr", stream)
        run_sweep(sweep, tmp_path / "quiet", client=client, progress=False)
        quiet = stream.getvalue()
    assert f"sweep {sweep.spec.name}" in shown and f"/{sweep.tasks}" in shown
    assert "trial/s" in shown and "cells 0/4" in shown and "cells 4/4" in shown
    assert f"sweep {sweep.spec.name}" not in quiet
