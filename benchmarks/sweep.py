"""rig sweep at scale on this machine: completion, kill-and-resume, Dask overhead, local vs scheduler.

Run: .venv/bin/python benchmarks/sweep.py [--json PATH] [--workers 2] [--sweeps analytic-200 rendered-16]
     [--runs local resume scheduler] [--compare REV [--repeats N]]

For each sweep (a name in scenes/sweeps/ or the path of a sweep file, such as
benchmarks/sweeps/analytic-8pin-800.toml; default: the 200-trial analytic and the 16-trial
rendered one), the runs ``--runs`` names (default all three):

1. ``rig sweep`` on a LocalCluster of ``--workers`` processes, uninterrupted: trials/s and the Dask
   overhead per task, (wall x worker slots - sum of task_s measured inside the workers) / tasks, as
   a fraction of the median task (for the rendered sweep: of a rendered trial);
2. the same run as a subprocess SIGKILLed (with its workers) once half of the results files exist,
   then rerun: it must compute only the missing trials and end with the uninterrupted tables
   (timing columns and ``worker`` excluded);
3. the same sweep through ``--scheduler`` on a real ``dask scheduler`` with two ``dask worker``
   processes (one thread each) on localhost: trials/s, and the same numbers as 1.

Every run's output folder is under a temporary directory, removed at the end.  ``--compare REV``
runs all of it on this checkout and on git revision REV alternately and tabulates the wall times
of the uninterrupted runs (benchmarks/compare.py).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from compare import add_compare_args, child_argv, compare, write_timings

from rig.core import write_json_atomic
from rig.sweep import TIMING_COLUMNS

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
RUNS = ("local", "resume", "scheduler")


def _rig_sweep(sweep: Path, out: Path, *extra: str) -> dict:
    start = time.perf_counter()
    subprocess.run(
        [str(BIN / "rig"), "sweep", str(sweep), "--out", str(out), "--quiet", *extra],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    run = json.loads((out / "run.json").read_text())
    run["command_s"] = time.perf_counter() - start
    return run


def _same_numbers(a: Path, b: Path) -> bool:
    ta, tb = pd.read_parquet(a / "trials.parquet"), pd.read_parquet(b / "trials.parquet")
    cols = [c for c in ta.columns if c not in TIMING_COLUMNS]
    return ta[cols].equals(tb[cols])


def _kill_and_resume(sweep: Path, out: Path, tasks: int, workers: int) -> dict:
    proc = subprocess.Popen(
        [str(BIN / "rig"), "sweep", str(sweep), "--out", str(out), "--quiet", "--workers", str(workers)],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    results = out / "results"
    while len(list(results.glob("cell_*/trial_*.json"))) < tasks // 2:
        if proc.poll() is not None:
            raise RuntimeError("the sweep ended before it could be killed")
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(list(results.glob("cell_*/trial_*.json")))
    run = _rig_sweep(sweep, out, "--workers", str(workers))
    return {
        "killed_after": done,
        "resumed_computed": run["tasks_computed"],
        "resumed_skipped": run["tasks_skipped"],
        "only_missing_computed": run["tasks_computed"] == tasks - done and run["tasks_skipped"] == done,
    }


class Scheduler:
    """A dask scheduler and two workers on localhost, each its own process group."""

    def __init__(self, folder: Path):
        self.procs = []
        sched_file = folder / "scheduler.json"
        self.procs.append(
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
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        while not sched_file.is_file():
            time.sleep(0.1)
        self.address = json.loads(sched_file.read_text())["address"]
        for i in range(2):
            self.procs.append(
                subprocess.Popen(
                    [
                        str(BIN / "dask"),
                        "worker",
                        self.address,
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                        "--local-directory",
                        str(folder / f"w{i}"),
                    ],
                    start_new_session=True,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        from distributed import Client  # deferred: only the scheduler run needs it, after its processes start

        with Client(self.address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)


def _figures(run: dict) -> dict:
    o = run.get("overhead", {})
    return {
        "tasks_computed": run["tasks_computed"],
        "wall_s": run.get("wall_s"),
        "trials_per_s": run.get("trials_per_s"),
        "cluster_start_s": run.get("cluster_start_s"),
        "command_s": run["command_s"],
        "median_task_s": o.get("median_task_s"),
        "overhead_per_task_s": o.get("per_task_s"),
        "overhead_fraction": o.get("fraction_of_median_task"),
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sweeps", nargs="+", default=["analytic-200", "rendered-16"])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--runs", nargs="+", choices=RUNS, default=list(RUNS), help="which runs of each sweep (default all)"
    )
    parser.add_argument("--json", type=Path, default=None)
    add_compare_args(parser, repeats=3)
    args = parser.parse_args()
    if args.compare:  # this checkout against REV, alternating
        compare(__file__, child_argv(sys.argv[1:]), args.compare, args.repeats, "s", 1.0)
        return
    tmp = Path(tempfile.mkdtemp(prefix="rig-bench-sweep-"))
    os.environ.setdefault("HOME", str(tmp))
    sched = Scheduler(tmp) if "scheduler" in args.runs else None
    report = {"workers": args.workers, "sweeps": {}}
    timings = {}
    try:
        for name in args.sweeps:
            sweep = Path(name).resolve() if name.endswith(".toml") else ROOT / "scenes" / "sweeps" / f"{name}.toml"
            name = sweep.stem
            local = _rig_sweep(sweep, tmp / f"{name}-local", "--workers", str(args.workers))
            tasks = local["tasks"]
            entry = {"tasks": tasks, "local": _figures(local)}
            timings[f"{name} LocalCluster({args.workers}) wall"] = local["wall_s"]
            lo = entry["local"]
            line = (
                f"{name}: {tasks} trials in {local.get('dask_tasks', tasks)} Dask tasks; LocalCluster({args.workers}) "
                f"{lo['trials_per_s']:.2f} trials/s, median task {lo['median_task_s']:.4f} s, Dask overhead "
                f"{lo['overhead_per_task_s'] * 1e3:.2f} ms per trial = {lo['overhead_fraction']:.1%} of it"
            )
            if "scheduler" in args.runs:
                remote = _rig_sweep(sweep, tmp / f"{name}-scheduler", "--scheduler", sched.address)
                entry["scheduler_2_workers"] = _figures(remote)
                entry["scheduler_identical"] = _same_numbers(tmp / f"{name}-local", tmp / f"{name}-scheduler")
                timings[f"{name} two-worker scheduler wall"] = remote["wall_s"]
                line += (
                    f"; two-worker scheduler {entry['scheduler_2_workers']['trials_per_s']:.2f} trials/s "
                    f"(identical: {entry['scheduler_identical']})"
                )
            if "resume" in args.runs:
                resume = _kill_and_resume(sweep, tmp / f"{name}-killed", tasks, args.workers)
                resume["tables_identical"] = _same_numbers(tmp / f"{name}-local", tmp / f"{name}-killed")
                entry["kill_and_resume"] = resume
                line += (
                    f"; killed after {resume['killed_after']}, resumed {resume['resumed_computed']} (only the "
                    f"missing: {resume['only_missing_computed']}, tables identical: {resume['tables_identical']})"
                )
            report["sweeps"][name] = entry
            print(line, flush=True)
    finally:
        if sched is not None:
            sched.close()
        shutil.rmtree(tmp, ignore_errors=True)
    write_timings(args.timings_out, timings)
    if args.json:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
