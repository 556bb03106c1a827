"""``rig sweep``: a sweep's trials as Dask tasks, their results written as they arrive, resumable.

:func:`run_sweep` writes the resolved definition to ``DIR/sweep.json`` (or checks that the one
there is the same), submits the (cell, trial)s that have no results file yet to a Dask cluster (a
LocalCluster of worker processes, or the scheduler at an address) as tasks of
:func:`rig.sweep._task.run_trials`: a rendered trial is a task of its own, an analytic task holds
a run of one cell's trials solved together (:func:`trials_per_task`), and writes each trial's rows
to ``DIR/results/cell_CCCC/trial_TTTT.json`` as its task's result comes back: only the client
writes results, once per (cell, trial), so a task that Dask recomputes after losing a worker is
not counted twice.  When every task is back it rebuilds
the tables from all results files (:mod:`rig.sweep._tables`) and writes ``run.json``.  Progress is
a bar on stderr (:func:`rig.core.progress_bar`): trials done, their rate, the time left and the cells done.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import time
from asyncio import CancelledError
from collections import Counter
from contextlib import suppress
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from rig.core import (
    FolderBusyError,
    Interrupted,
    SweepError,
    atomic_path,
    folder_lock,
    json_digest,
    json_text,
    progress_bar,
    round_trip,
    write_bytes_atomic,
    write_json_atomic,
)
from rig.harness import BATCH_TRIALS

from ._spec import Cell, Sweep, definition
from ._tables import cell_summaries, cells_frame, trial_table
from ._task import error_message, run_trials

__all__ = [
    "WORKER_WAIT_S",
    "TASKS_PER_SLOT",
    "trials_per_task",
    "results_path",
    "cell_payload",
    "prepare_out",
    "load_results",
    "open_client",
    "run_sweep",
]

_log = logging.getLogger(__name__)

WORKER_WAIT_S = 120  # how long a run waits for the first worker of a remote scheduler

STOP_CLOSE_S = 0.5  # how long a stopped run waits for its cluster, then its client, to close

TASKS_PER_SLOT = 4  # analytic tasks per worker thread at least (while they hold BATCH_TRIALS or fewer)


def trials_per_task(mode: str, trials: int, slots: int) -> int:
    """How many of a cell's trials one Dask task runs.

    Rendered: 1 (a trial takes seconds).  Analytic: enough to amortise the solves' fixed cost
    (:func:`rig.harness.solve_trials` on all of them at once), at most
    :data:`rig.harness.BATCH_TRIALS`, and few enough that the ``trials`` still to run make at least
    :data:`TASKS_PER_SLOT` tasks per worker thread, so every worker stays busy to the end and an
    interrupted run loses little.

    Examples
    --------
    >>> trials_per_task("rendered", 64, 2), trials_per_task("analytic", 120, 2), trials_per_task("analytic", 8000, 2)
    (1, 15, 250)
    """
    if mode == "rendered":
        return 1
    return max(1, min(BATCH_TRIALS, -(-trials // (TASKS_PER_SLOT * max(slots, 1)))))


def results_path(out: Path, cell: int, trial: int) -> Path:
    return Path(out) / "results" / f"cell_{cell:04d}" / f"trial_{trial:04d}.json"


def cell_payload(sweep: Sweep, cell: Cell, images_dir: str | None) -> dict:
    """What a worker needs to run the cell's trials: plain values only."""
    return {
        "mode": sweep.spec.mode,
        "cell": cell.index,
        "cell_key": cell.key,
        "seed": cell.seed,
        "methods": list(cell.methods),
        "component_json": cell.component.model_dump_json(),
        "rig_json": cell.rig.model_dump_json(),
        "crop": sweep.spec.crop,
        "images_dir": images_dir,
    }


def _differences(old: dict, new: dict) -> list[str]:
    names = []
    for key in sorted(set(old) | set(new)):
        if (
            key == "cells"
            and old.get(key) != new.get(key)
            and old.get("grid") == new.get("grid")
            and old.get("cell_list") == new.get("cell_list")
        ):
            a, b = old.get("cells") or [], new.get("cells") or []
            first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
            names.append(f"cells[{first}] (the resolved component or rig specs)")
        elif old.get(key) != new.get(key):
            names.append(key)
    return names


def prepare_out(sweep: Sweep, out: Path, software: dict) -> dict:
    """Write ``sweep.json`` into a new (or empty) folder, or check that the one there is this sweep's.

    Raises
    ------
    SweepError : the folder holds a different sweep, or something that is not a sweep.
    """
    record = definition(sweep)
    path = out / "sweep.json"
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise SweepError(f"{path} is not readable JSON ({exc}); write the sweep to another folder") from None
        old_def = {k: v for k, v in old.items() if k != "software"}
        new_def = round_trip(record)
        if old_def != new_def:
            raise SweepError(
                f"{out} holds a different sweep ({', '.join(_differences(old_def, new_def))} "
                f"differ); write this one to another folder"
            )
        return old
    if out.exists() and any(out.iterdir()):
        raise SweepError(f"{out} is not empty and holds no sweep.json; write the sweep to another folder")
    write_json_atomic(path, {**record, "software": software})
    return record


def load_results(sweep: Sweep, out: Path) -> tuple[dict, list[str]]:
    """The results files of the sweep's (cell, trial)s: ((cell, trial) -> result, unreadable files).

    A file that does not read back (it cannot be half-written, but could be damaged) is listed
    and its trial computed again."""
    results, bad = {}, []
    for cell in sweep.cells:
        for t in range(sweep.spec.trials):
            path = results_path(out, cell.index, t)
            if not path.is_file():
                continue
            try:
                result = json.loads(path.read_text())
                if (result["cell"], result["trial"]) != (cell.index, t) or {r["method"] for r in result["rows"]} != set(
                    cell.methods
                ):
                    raise ValueError("another trial's rows")
            except (ValueError, KeyError, TypeError):
                bad.append(str(path))
                continue
            results[(cell.index, t)] = result
    return results, bad


def open_client(scheduler: str | None, workers: int | None):
    """(client, cluster or None, label): the scheduler at ``scheduler``, or a LocalCluster of
    ``workers`` processes (default: the machine's cores), one thread each."""
    from distributed import Client, LocalCluster  # deferred: 0.4 s to import, only a run that computes needs it

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            client.close()
            raise SweepError(f"no Dask worker joined the scheduler at {scheduler} within {WORKER_WAIT_S} s") from None
        return client, None, scheduler
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR
    )
    return Client(cluster), cluster, f"LocalCluster({n})"


def _stop_cluster(client, cluster) -> None:
    """A stop signal: end a LocalCluster's worker processes at once (their trials in flight are
    dropped, and computed by a rerun), then close it and the client, each within a second (the
    command ends what is left).  Dask's complaints about the abandoned work are silenced: the stop
    has its one line."""
    for name in [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    for nanny in list(cluster.workers.values()) if cluster is not None else []:
        nanny.auto_restart = False  # a worker that dies now is not replaced
        pid = getattr(getattr(nanny, "process", None), "pid", None)
        if pid:
            with suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
    for close in [cluster.close] if cluster is not None else []:
        with suppress(TimeoutError):
            close(timeout=STOP_CLOSE_S)
    with suppress(TimeoutError):
        client.close(timeout=STOP_CLOSE_S)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    client=None,
    progress: bool = True,
    software: dict | None = None,
) -> dict:
    """Run (or resume) a sweep into folder ``out`` and write its tables.

    Parameters
    ----------
    sweep : Sweep
        The sweep (:func:`rig.sweep.load_sweep`).
    out : str or os.PathLike
        Output folder (created; one holding the same sweep is resumed).
    scheduler : str, optional
        A Dask scheduler's address (``tcp://host:8786``); None: a LocalCluster.
    workers : int, optional
        LocalCluster worker processes (default: the machine's cores).
    client : distributed.Client, optional
        An open client to use instead (tests).
    progress : bool, optional
        Show a progress bar on stderr (when it is a terminal).
    software : dict, optional
        Software versions to record in ``sweep.json`` and ``run.json``.

    Returns
    -------
    dict
        The content of ``run.json`` (``sweep``, ``mode``, ``started_utc``, ``finished_utc``,
        ``tasks``, ``tasks_skipped``, ``tasks_computed``, ``tasks_lost``, ``lost``, ``complete``,
        ``failed_rows``, the cluster and its timings: ``scheduler``, ``workers``, ``wall_s``,
        ``trials_per_s``, ``overhead``) plus ``cells`` (the per-cell summaries of ``cells.json``:
        per (cell, method) the papers' statistic, mm, failures and median times).

    Raises
    ------
    rig.core.SweepError
        A worker count below 1 or given with a scheduler; ``out`` is a file, holds a different sweep
        or something that is not a sweep, or another run is writing it; the scheduler cannot be
        reached or has no worker.

    Examples
    --------
    Starts a Dask cluster and runs every trial (minutes);
    ``rig sweep scenes/sweeps/analytic-200.toml --out outputs/sweep-analytic`` runs it and writes
    ``sweep.json``, ``results/``, ``trials.parquet``, ``trials.csv``, ``cells.csv``, ``cells.json``
    and ``run.json``::

        from rig.core import software_versions
        from rig.sweep import load_sweep, run_sweep

        sweep = load_sweep("scenes/sweeps/analytic-200.toml")
        run = run_sweep(sweep, "outputs/sweep-analytic", workers=4, software=software_versions())
        run["complete"], run["tasks_computed"], run["cells"][0]["max_error_mm"]
    """
    if workers is not None and workers < 1:
        raise SweepError(f"workers must be at least 1, got {workers}")
    if workers is not None and scheduler:
        raise SweepError(
            f"a worker count sizes a LocalCluster; the scheduler at {scheduler} has its own workers (got {workers})"
        )
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError(f"{out} is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    try:
        with folder_lock(out, "rig sweep"):  # two runs into one folder would compute the same trials twice
            return _run_locked(sweep, out, scheduler, workers, client, progress, software or {})
    except FolderBusyError as exc:
        raise SweepError(str(exc)) from None


def _run_locked(sweep: Sweep, out: Path, scheduler, workers, client, progress: bool, software: dict) -> dict:
    started = _now()
    prepare_out(sweep, out, software)
    images_dir = None
    if sweep.spec.images is not None:
        images_dir = str((out / sweep.spec.images).resolve())  # an absolute path in the file stays as it is
    results, bad = load_results(sweep, out)
    for path in bad:
        _log.warning("%s does not read back as this sweep's results; computing that trial again", path)
    todo = [(c, t) for c in sweep.cells for t in range(sweep.spec.trials) if (c.index, t) not in results]
    run = {
        "sweep": sweep.spec.name,
        "mode": sweep.spec.mode,
        "started_utc": started,
        "tasks": sweep.tasks,
        "tasks_skipped": sweep.tasks - len(todo),
        "tasks_computed": 0,
        "tasks_lost": 0,
        "lost": [],
    }
    if todo:
        own = client is None
        t0 = time.perf_counter()
        if own:
            client, cluster, label = open_client(scheduler, workers)
        else:
            cluster, label = None, "given client"
        run["cluster_start_s"] = time.perf_counter() - t0
        stopped = False
        try:
            info = client.scheduler_info(n_workers=-1)["workers"]
            run.update(scheduler=label, workers=len(info), worker_threads=sum(w["nthreads"] for w in info.values()))
            _compute(sweep, out, client, todo, images_dir, results, run, progress)
        except Interrupted:
            stopped = True
            if own:
                _stop_cluster(client, cluster)
            raise
        finally:
            if own and not stopped:
                client.close()
                if cluster is not None:
                    cluster.close()
    else:
        run.update(scheduler=None, workers=0, worker_threads=0)
    table = trial_table(sweep, results)
    summaries = cell_summaries(sweep, table)
    tables = {
        "trials.parquet": lambda p: table.to_parquet(p, index=False),
        "trials.csv": lambda p: table.to_csv(p, index=False),
        "cells.csv": lambda p: cells_frame(summaries).to_csv(p, index=False),
    }
    for name, write in tables.items():
        with atomic_path(out / name) as tmp:
            write(tmp)
    write_json_atomic(out / "cells.json", summaries)
    run["finished_utc"] = _now()
    run["complete"] = len(results) == sweep.tasks
    run["failed_rows"] = int((table["status"] != "ok").sum())
    run["software"] = software
    previous = out / "run.json"
    history = []
    if previous.is_file():
        try:
            old = json.loads(previous.read_text())
            history = old.pop("history", []) + [old]
        except json.JSONDecodeError:
            pass
    write_json_atomic(previous, {**run, "history": history})
    return {**run, "cells": summaries}


def _compute(sweep: Sweep, out: Path, client, todo, images_dir, results: dict, run: dict, progress: bool) -> None:
    """Submit the missing tasks and write each result as it arrives; fill ``run``'s timings."""

    from distributed import as_completed  # deferred: 0.4 s to import, only a run that computes needs it

    digest = json_digest(definition(sweep))[:12]
    payloads = {c.index: cell_payload(sweep, c, images_dir) for c in sweep.cells}
    left = Counter(c.index for c, _ in todo)  # trials still to come per cell
    size = trials_per_task(sweep.spec.mode, len(todo), run["worker_threads"])
    missing: dict[int, list[int]] = {}
    for c, t in todo:
        missing.setdefault(c.index, []).append(t)
    tasks = [(cell, ts[i : i + size]) for cell, ts in missing.items() for i in range(0, len(ts), size)]
    run.update(dask_tasks=len(tasks), trials_per_task=size)
    cells = len(sweep.cells)
    task_s = []
    start = time.perf_counter()
    with progress_bar(
        sweep.tasks, f"sweep {sweep.spec.name}", initial=sweep.tasks - len(todo), enabled=progress
    ) as bar:
        bar.set_postfix_str(f"cells {cells - len(left)}/{cells}")
        keys = {f"rig-sweep-{digest}-{cell}-{ts[0]}": (cell, ts) for cell, ts in tasks}
        futures = [client.submit(run_trials, payloads[c], ts, key=key, pure=False) for key, (c, ts) in keys.items()]
        for future in as_completed(futures):
            try:
                # a result lost with its worker after it was done is computed again: result() waits for it
                task_results = future.result()
            except (Exception, CancelledError) as exc:  # lost for good (e.g. its worker died every time it ran it)
                cell, ts = keys[future.key]
                run["tasks_lost"] += len(ts)
                for trial in ts[: max(0, 10 - len(run["lost"]))]:
                    run["lost"].append({"cell": cell, "trial": trial, "error": error_message(exc)})
                continue
            for result in task_results:
                key = (result["cell"], result["trial"])
                if key in results:  # cannot happen with one future per trial; a guard against writing twice
                    continue
                write_bytes_atomic(results_path(out, *key), json_text(result, indent=1).encode())
                results[key] = result
                task_s.append(result["task_s"])
                run["tasks_computed"] += 1
                bar.update()
                left[result["cell"]] -= 1
                if not left[result["cell"]]:
                    del left[result["cell"]]
                    bar.set_postfix_str(f"cells {cells - len(left)}/{cells}")
            future.release()
    wall = time.perf_counter() - start
    slots = max(run["worker_threads"], 1)
    n = len(task_s)
    run["wall_s"] = wall
    run["trials_per_s"] = n / wall if wall > 0 else None
    if n:
        # client-side wall time per task beyond the work done inside the workers, for all worker slots
        overhead = (wall * slots - sum(task_s)) / n
        median = float(np.median(task_s))
        run["overhead"] = {
            "sum_task_s": float(sum(task_s)),
            "median_task_s": median,
            "per_task_s": overhead,
            "fraction_of_median_task": overhead / median if median else None,
            "formula": "(wall_s x worker_threads - sum task_s) / tasks",
        }
