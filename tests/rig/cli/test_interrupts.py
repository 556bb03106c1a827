"""Interrupts: every long `rig` command stopped by SIGINT (and render and sweep by SIGTERM) at a
seeded random point, then rerun.

Each stopped run is a real `rig` process.  The signal goes to that process alone, after it has
taken over the stop signals (SIGTERM caught, the watchdog's socket pair open) and a command-specific sign
of work (an image, a checkpoint, a result) plus a random delay from a seeded generator; the sweep's
SIGINT goes to the whole process group, as a terminal's Ctrl-C does.  Every stop must end the
process within 2 s with exit 130 (SIGINT) or 143 (SIGTERM) and one `rig: stopped by ...` line as
the last line of stderr (no traceback), leave none of the processes it started running and no
temporary file, and a rerun of the same command must end as an uninterrupted run does (the
measured times aside).
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

from rig.cli import main
from rig.evaluate import without_timings
from rig.sweep import TIMING_COLUMNS

pytestmark = pytest.mark.render

RIG = str(Path(sys.executable).parent / "rig")
SWEEP = Path(__file__).resolve().parents[3] / "scenes" / "sweeps" / "tiny.toml"
ANGLES = "0,45,135,225,315"
RENDER = ["render", "--component", "table1-2pin", "--angles", ANGLES, "--spp", "4", "--seed", "3"]
STOP_S = 2.0  # the promise: the process is gone this long after the signal
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def files_of(folder: Path, skip=()) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not any(str(p.relative_to(folder)).startswith(s) for s in skip)
    }


def temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if ".tmp" in p.name]


def handlers_in_place(pid: int) -> bool:
    """Whether the command runs under its stop handlers: SIGTERM in its caught-signals mask and the
    handlers' socket pair (the watchdog's wakeup) open; before, only the start-up handler is there."""
    try:
        sockets = sum(os.readlink(f).startswith("socket:") for f in Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return False
    return catches(pid, signal.SIGTERM) and sockets >= 2


def catches(pid: int, signum: int) -> bool:
    """Whether process ``pid`` has a handler for ``signum`` (its caught-signals mask)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
    return bool(mask & (1 << (signum - 1)))


def stop(
    cmd, ready, delay_s: float, signum=signal.SIGINT, group=False, timeout_s=180.0, ignored=(), starting=False
) -> str:
    """Run ``cmd`` (started with the signals ``ignored`` ignored, as a script's background job is);
    once its handlers are in place and ``ready(pid)`` holds, wait ``delay_s`` and send ``signum`` (to
    the process, or its process group); ``starting``: as soon as the start-up handler catches it,
    before the command's handlers.  Checks the exit code, the time to stop, the one line and that
    no process it started is left; returns its stderr."""

    def ignore():
        for s in ignored:
            signal.signal(s, signal.SIG_IGN)

    def in_place(pid: int) -> bool:
        if starting:
            return catches(pid, signum) and not handlers_in_place(pid)
        return handlers_in_place(pid) and ready(pid)

    with (
        open(os.devnull, "w") as null,
        subprocess.Popen(
            cmd, stdout=null, stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=ignore
        ) as proc,
    ):
        seen: dict[int, psutil.Process] = {}
        try:
            end = time.monotonic() + timeout_s
            while not in_place(proc.pid):
                assert proc.poll() is None, f"finished (rc {proc.returncode}) before the stop: {proc.stderr.read()}"
                assert time.monotonic() < end, "never got ready"
                seen.update((c.pid, c) for c in _children(proc.pid))
                time.sleep(0.005)
            until = time.monotonic() + delay_s
            while time.monotonic() < until:
                seen.update((c.pid, c) for c in _children(proc.pid))
                time.sleep(0.005)
            seen.update((c.pid, c) for c in _children(proc.pid))
            assert proc.poll() is None, f"finished (rc {proc.returncode}) before the stop"
            (os.killpg if group else os.kill)(proc.pid, signum)
            sent = time.monotonic()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                raise AssertionError(f"still running 10 s after {signum.name}") from None
            took = time.monotonic() - sent
            err = proc.stderr.read()
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    assert proc.returncode == CODES[signum], err
    assert took <= STOP_S, f"took {took:.2f} s to stop"
    lines = err.strip().splitlines()
    assert "Traceback" not in err and lines[-1].startswith(f"rig: stopped by {signum.name}"), err
    assert sum(line.startswith("rig: stopped") for line in lines) == 1, err
    time.sleep(0.1)
    left = [p for p in seen.values() if _running(p)]
    assert not left, f"left running: {left}"
    return lines[-1]


def _children(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.Error:
        return []


def _running(p: psutil.Process) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def image_count(folder: Path) -> int:
    return len([p for p in folder.glob("images/*/view_*.png")])


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """A small rendered set, uninterrupted (in this process): 6 trials x 5 views."""
    out = tmp_path_factory.mktemp("interrupts") / "reference"
    assert main([*RENDER, "--trials", "6", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("signum, seed", [(signal.SIGINT, 1), (signal.SIGTERM, 2)])
def test_render_stops_and_resumes_to_the_same_dataset(tmp_path, dataset, capsys, signum, seed):
    rng = np.random.default_rng(seed)
    out = tmp_path / "set"
    n = int(rng.integers(1, 8))
    line = stop(
        [RIG, *RENDER, "--trials", "6", "--out", str(out)],
        lambda pid: image_count(out) >= n,
        float(rng.uniform(0, 0.3)),
        signum,
    )
    assert "views" in line and "run the same command again to resume" in line
    assert not temporaries(out)
    done = len(json.loads((out / "manifest.json").read_text())["checksums"])
    assert main([*RENDER, "--trials", "6", "--out", str(out)]) == 0
    assert f"rendered {30 - done}, {done} already complete" in capsys.readouterr().out
    assert files_of(out) == files_of(dataset)


def test_render_counts_are_true_after_force_replaces_a_dataset(tmp_path, dataset, capsys):
    out = tmp_path / "set"
    shutil.copytree(dataset, out)  # 6 trials, complete
    assert main([*RENDER, "--trials", "1", "--out", str(out), "--force"]) == 0
    assert "rendered 5, 0 already complete" in capsys.readouterr().out
    # the same dataset again, with --force: nothing to replace, every view verified
    assert main([*RENDER, "--trials", "1", "--out", str(out), "--force"]) == 0
    assert "rendered 0, 5 already complete" in capsys.readouterr().out


def _table(out: Path) -> pd.DataFrame:
    table = pd.read_parquet(out / "trials.parquet")
    return table[[c for c in table.columns if c not in TIMING_COLUMNS]].reset_index(drop=True)


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory) -> tuple[Path, Path]:
    """The tiny sweep's 4 cells at 8 trials each, and its uninterrupted run (in this process)."""
    folder = tmp_path_factory.mktemp("interrupts")
    path = folder / "tiny.toml"
    path.write_text(SWEEP.read_text().replace("trials = 30", "trials = 8"))
    out = folder / "sweep"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return path, out


@pytest.mark.parametrize("signum, group, seed", [(signal.SIGTERM, False, 4), (signal.SIGINT, True, 5)])
def test_sweep_stops_ends_its_cluster_and_resumes(tmp_path, small_sweep, signum, group, seed):
    rng = np.random.default_rng(seed)
    sweep, sweep_reference = small_sweep
    out = tmp_path / "sweep"
    n = int(rng.integers(1, 16))
    line = stop(
        [RIG, "sweep", str(sweep), "--out", str(out), "--workers", "1", "--quiet"],
        lambda pid: len(list(out.glob("results/cell_*/trial_*.json"))) >= n,
        float(rng.uniform(0, 0.05)),
        signum,
        group,
    )
    assert "trials" in line and "resume" in line
    assert not temporaries(out) and not (out / "trials.parquet").exists()
    done = len(list(out.glob("results/cell_*/trial_*.json")))
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["tasks_skipped"] == done and run["tasks_computed"] == run["tasks"] - done
    pd.testing.assert_frame_equal(_table(out), _table(sweep_reference), check_exact=True)


def test_estimate_stops_and_resumes_to_the_same_estimates(tmp_path, dataset):
    rng = np.random.default_rng(6)
    out = tmp_path / "set"
    shutil.copytree(dataset, out)
    assert main(["estimate", str(out), "--method", "joint"]) == 0
    expected = without_timings(json.loads((out / "estimates-joint.json").read_text()))
    (out / "estimates-joint.json").unlink()
    stop(
        [RIG, "estimate", str(out), "--method", "joint"],
        lambda pid: any(out.glob(".estimates-joint-*.partial/trial_*.json")),
        float(rng.uniform(0, 0.004)),
    )
    assert not (out / "estimates-joint.json").exists() and not temporaries(out)
    assert main(["estimate", str(out), "--method", "joint"]) == 0
    got = without_timings(json.loads((out / "estimates-joint.json").read_text()))
    assert json.dumps(got, sort_keys=True) == json.dumps(expected, sort_keys=True)


def _estimates(folder: Path) -> dict:
    """Each estimates file without its measured times and the folder's name."""
    return {
        p.name: json.dumps({**without_timings(json.loads(p.read_text())), "dataset": None}, sort_keys=True)
        for p in sorted(folder.glob("estimates-*.json"))
    }


def test_validate_stops_and_resumes_to_the_same_result(tmp_path):
    rng = np.random.default_rng(7)
    args = ["validate", "--component", "table1-2pin", "--trials", "2", "--angles", ANGLES, "--spp", "4"]
    reference, out = tmp_path / "reference", tmp_path / "set"
    assert main([*args, "--out", str(reference)]) == 0
    n = int(rng.integers(1, 10))
    stop([RIG, *args, "--out", str(out)], lambda pid: image_count(out) >= n, float(rng.uniform(0, 0.3)))
    assert not temporaries(out)
    assert main([*args, "--out", str(out)]) == 0
    skip = ("estimates-", "score")
    assert files_of(out, skip) == files_of(reference, skip)
    assert _estimates(out) == _estimates(reference)


def test_occlusion_check_stops_and_reruns_to_the_same_result(tmp_path):
    rng = np.random.default_rng(8)

    def args(where: Path):
        return ["occlusion", "--component", "table1-2pin", "--json", str(where / "occ.json")] + [
            "--check",
            str(where / "check"),
            "--step-deg",
            "30",
            "--spp",
            "4",
        ]

    reference, out = tmp_path / "reference", tmp_path / "run"
    assert main(args(reference)) == 0
    stop([RIG, *args(out)], lambda pid: True, float(rng.uniform(0.5, 2.0)))
    assert not (out / "occ.json").exists()
    assert main(args(out)) == 0
    assert files_of(out / "check") == files_of(reference / "check")
    got = json.loads((out / "occ.json").read_text().replace(str(out), str(reference)))
    assert _without_ms(got) == _without_ms(json.loads((reference / "occ.json").read_text()))


def _without_ms(payload):
    """A JSON payload without its measured times (keys ending in _ms or _s, or holding _ms_)."""
    if isinstance(payload, dict):
        return {k: _without_ms(v) for k, v in payload.items() if not (k.endswith(("_ms", "_s")) or "_ms_" in k)}
    if isinstance(payload, list):
        return [_without_ms(v) for v in payload]
    return payload


def test_envelope_study_stops_and_reruns_to_the_same_result(tmp_path):
    rng = np.random.default_rng(9)
    # enough trials that the study is still at work when the signal comes (2 trials end within it)
    args = ["envelope-study", "--trials", "40", "--angles", "true", "--envelope", "exact"]
    assert main([*args, "--json", str(tmp_path / "reference.json")]) == 0
    stop(
        [RIG, *args, "--json", str(tmp_path / "run.json")],
        lambda pid: True,
        float(rng.uniform(0, 0.5)),
    )
    assert not (tmp_path / "run.json").exists()
    assert main([*args, "--json", str(tmp_path / "run.json")]) == 0
    got, expected = (_without_ms(json.loads((tmp_path / n).read_text())) for n in ("run.json", "reference.json"))
    assert got == expected


def test_regress_stops_and_reruns_to_the_same_comparison(tmp_path, dataset):
    rng = np.random.default_rng(10)
    baseline = tmp_path / "baseline.json"
    assert main(["regress", str(dataset), "--write-baseline", str(baseline)]) == 0
    args = ["regress", str(dataset), "--baseline", str(baseline)]
    assert main([*args, "--json", str(tmp_path / "reference.json")]) == 0
    line = stop(
        [RIG, *args, "--json", str(tmp_path / "run.json")],
        lambda pid: True,
        float(rng.uniform(0, 0.5)),
    )
    assert "start over" in line
    assert not (tmp_path / "run.json").exists() and not temporaries(dataset)
    assert main([*args, "--json", str(tmp_path / "run.json")]) == 0
    got, expected = (_without_ms(json.loads((tmp_path / n).read_text())) for n in ("run.json", "reference.json"))
    assert got == expected


def test_experiment_stops_ends_its_processes_and_reruns_to_the_same_figures(tmp_path):
    rng = np.random.default_rng(11)
    args = ["experiment", "paper-000", "--reduced", "--trials", "2", "--timing-trials", "1", "--workers", "2"]
    reference, out = tmp_path / "reference", tmp_path / "run"
    assert main([*args, "--out", str(reference)]) == 0
    stop(
        [RIG, *args, "--out", str(out)],
        lambda pid: len(_children(pid)) >= 2,
        float(rng.uniform(0, 1.0)),
    )
    assert not (out / "experiment.json").exists()
    assert main([*args, "--out", str(out)]) == 0
    for name in [f"fig{k}.csv" for k in range(4, 9)]:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


@pytest.mark.parametrize("starting", [True, False])
def test_python_m_rig_cli_stops_as_the_rig_command_does_when_started_ignoring_sigint(starting):
    """``python -m rig.cli`` takes over the stop signals as the ``rig`` script does: from its first
    line (a SIGINT during the imports ends it with the start-up line) and in the command, also
    when it was started with SIGINT ignored."""
    cmd = [sys.executable, "-m", "rig.cli", "simulate", "--trials", "200000"]
    line = stop(cmd, lambda pid: True, 0.0, ignored=(signal.SIGINT,), starting=starting, timeout_s=60.0)
    if starting:
        assert line == "rig: stopped by SIGINT while starting; nothing was done"
    else:
        assert "start over" in line
