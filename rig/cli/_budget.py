"""``rig budget``: a thin layer over :func:`rig.sweep.run_budget` (every error source alone, all ideal,
all together, on the same trials, as a sweep on Dask) and its ranked table."""

from __future__ import annotations

from pathlib import Path

from rig.core import software_versions
from rig.sweep import budget_metrics, run_budget

from ._common import add_spec_arguments, path_arg, refuse_dataset_outputs, require_count, require_seed, require_workers

__all__ = ["format_budget", "cmd_budget", "add_commands"]


def _um(v) -> str:
    return "-" if v is None else f"{v * 1e3:.2f}"


def format_budget(budget: dict, out: Path) -> str:
    """The lines ``rig budget`` prints: the run, then the ranked table in µm (each run source, the
    root-sum-square of the single sources, all together, all ideal) and the sources not run."""
    run = budget["run"]
    metrics = budget["metrics"]
    rate = run.get("trials_per_s")
    lines = [
        f"budget {budget['component']} on {budget['rig']} ({budget['mode']}, {budget['trials']} trials, "
        f"seed {budget['seed']}): {run['tasks']} tasks, {run['tasks_computed']} computed, "
        f"{run['tasks_skipped']} already done"
        + (f", {run['tasks_lost']} lost (rerun to retry)" if run["tasks_lost"] else "")
        + (f"; {run['scheduler']}, wall {run['wall_s']:.1f} s, {rate:.2f} trials/s" if rate else ""),
        f"  figures in µm, ranked by {budget['rank_by']}",
    ]
    heads = [
        m.replace(".max_error_mm", "").replace("envelope.abs_pitch_error_", "|e| ").replace("_mm", "") for m in metrics
    ]
    width = max(len(h) for h in heads) + 2
    lines.append(f"  {'':>4} {'source':<18}" + "".join(f"{h:>{width}}" for h in heads) + f"{'failed':>8}")
    by_name = {r["source"]: r for r in budget["sources"]}
    rows = [(str(i + 1), name, by_name[name]["figures"]) for i, name in enumerate(budget["ranked"])]
    rows += [("", "RSS of singles", budget["rss"]), ("", "all together", budget["all"]["figures"])]
    rows += [("", "all ideal", budget["ideal"]["figures"])]
    for rank, name, f in rows:
        failed = f.get("failures")
        lines.append(
            f"  {rank:>4} {name:<18}"
            + "".join(f"{_um(f[m]):>{width}}" for m in metrics)
            + f"{'' if failed is None else failed:>8}"
        )
    idle = [r["source"] for r in budget["sources"] if r["status"] == "at_ideal"]
    other = [r["source"] for r in budget["sources"] if r["status"] == "other_mode"]
    if idle:
        lines.append(f"  at ideal in this rig (not run): {', '.join(idle)}")
    if other:
        lines.append(f"  no effect in {budget['mode']} mode: {', '.join(other)}")
    lines.append(
        f"wrote {out / 'budget.json'}, {out / 'budget.csv'}, {out / 'budget.png'} and the sweep {out / 'sweep'}"
    )
    return "\n".join(lines)


def cmd_budget(args) -> int:
    refuse_dataset_outputs(args.out)
    require_count("--trials", args.trials, 2)
    require_seed(args.seed)
    require_workers(args.workers)
    if args.spp is not None:
        require_count("--spp", args.spp, 1, 65536, "beyond 65536 samples a pixel a render only takes longer")
    budget = run_budget(
        args.component,
        args.rig,
        args.trials,
        args.out,
        mode=args.mode,
        seed=args.seed,
        spp=args.spp,
        rank_by=args.rank_by,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.quiet,
        software=software_versions(),
    )
    print(format_budget(budget, Path(args.out)))
    return 1 if budget["run"]["tasks_lost"] else 0


def add_commands(sub) -> None:
    """Register ``budget`` on the ``rig`` parser's subparsers."""
    p = sub.add_parser(
        "budget",
        help="error budget: each error source of the rig alone, all ideal, all together, same trials",
        description="Run the same trials with every error source of the rig alone at its level (all "
        "others ideal), all ideal, and all together, as a sweep on Dask (resumable); print and write "
        "the ranked table, the root-sum-square of the single sources and a bar chart.",
    )
    add_spec_arguments(p)
    p.add_argument("--trials", type=int, default=30, help="trials per cell (default 30)")
    p.add_argument("--out", type=path_arg, required=True, help="budget folder (new, or one to resume)")
    p.add_argument("--mode", choices=("rendered", "analytic"), default="rendered", help="default rendered")
    p.add_argument("--seed", type=int, default=0, help="seed of the trials (default 0)")
    p.add_argument("--spp", type=int, default=None, help="samples per pixel (rendered; default: the rig's)")
    p.add_argument(
        "--rank-by",
        default=None,
        help=f"the figure that ranks the sources, e.g. {', '.join(budget_metrics(['map', 'envelope'])[:2])} "
        "(default joint.max_error_mm)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="address of a running Dask scheduler (tcp://host:8786); default: a LocalCluster",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="LocalCluster worker processes (default: the machine's cores)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=cmd_budget)
