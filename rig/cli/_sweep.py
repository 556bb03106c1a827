"""``rig sweep``: a thin layer over :func:`rig.sweep.load_sweep` (the file) and :func:`rig.sweep.run_sweep`
(the run on Dask)."""

from __future__ import annotations

from pathlib import Path

from rig.core import software_versions
from rig.sweep import load_sweep, run_sweep

from ._common import path_arg, refuse_dataset_outputs, require_workers

__all__ = ["format_summary", "cmd_sweep", "add_commands"]


def format_summary(sweep, run: dict, out: Path) -> str:
    """The closing lines of ``rig sweep``: the run, per cell and method max_error_mm and failures, the files."""
    rate = run.get("trials_per_s")
    where = run.get("scheduler") or "nothing to compute"
    lines = [
        f"sweep {sweep.spec.name}: {len(sweep.cells)} cells x {sweep.spec.trials} trials ({sweep.spec.mode}), "
        f"{run['tasks']} trials: {run['tasks_computed']} computed, {run['tasks_skipped']} already done"
        + (f", {run['tasks_lost']} lost (rerun to retry)" if run["tasks_lost"] else "")
        + f"; {where}"
        + (f", {rate:.2f} trials/s" if rate else "")
    ]
    width = max([len(c["cell_key"]) for c in run["cells"]] + [8])
    lines.append(
        f"  {'cell':>4}  {'cell_key':<{width}}  {'method':<13}{'ok':>6}{'failures':>9}{'max_error_mm':>14}"
        f"{'max_error_y_mm':>16}"
    )
    for c in run["cells"]:

        def fmt(v):
            return f"{v:.4f}" if v is not None else "-"

        lines.append(
            f"  {c['cell']:>4}  {c['cell_key']:<{width}}  {c['method']:<13}{c['ok']:>6}{c['failures']:>9}"
            f"{fmt(c['max_error_mm']):>14}{fmt(c['max_error_y_mm']):>16}"
        )
    reasons = {}
    for c in run["cells"]:
        for reason, n in c["failure_reasons"].items():
            reasons[reason] = reasons.get(reason, 0) + n
    for reason, n in sorted(reasons.items(), key=lambda kv: -kv[1])[:5]:
        lines.append(f"  failed {n}x: {reason}")
    for lost in run["lost"][:3]:
        lines.append(f"  lost: cell {lost['cell']} trial {lost['trial']}: {lost['error']}")
    names = ", ".join(str(out / n) for n in ("trials.parquet", "trials.csv", "cells.json", "cells.csv", "run.json"))
    lines.append(f"wrote {names}")
    return "\n".join(lines)


def cmd_sweep(args) -> int:
    refuse_dataset_outputs(args.out)
    require_workers(args.workers)
    sweep = load_sweep(args.sweep)
    run = run_sweep(
        sweep,
        args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.quiet,
        software=software_versions(),
    )
    print(format_summary(sweep, run, Path(args.out)))
    return 1 if run["tasks_lost"] else 0


def add_commands(sub) -> None:
    """Register ``sweep`` on the ``rig`` parser's subparsers."""
    p = sub.add_parser(
        "sweep",
        help="a grid of overrides x trials as Dask tasks (LocalCluster or your cluster)",
        description="Run every (cell, trial) of a sweep file as one Dask task: analytic or rendered "
        "trials, every method of the cell, the rows written to DIR as they come back. "
        "A rerun with the same file and --out computes only the missing trials.",
    )
    p.add_argument("sweep", type=path_arg, help="sweep file (TOML; see README, rig sweep)")
    p.add_argument("--out", type=path_arg, required=True, help="output folder (new, or one to resume)")
    p.add_argument(
        "--scheduler",
        default=None,
        help="address of a running Dask scheduler (tcp://host:8786); default: a LocalCluster",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="LocalCluster worker processes (default: the machine's cores)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=cmd_sweep)
