"""``rig experiment`` and ``rig bench``: the paper-000 study and the solve-time benchmark."""

from __future__ import annotations

import shlex
import sys

from rig.core import UsageError, software_versions, write_json_atomic
from rig.experiments import Plan, reduced_plan, run_bench, run_paper000

from ._common import path_arg, refuse_dataset_outputs, require_count, require_seed, require_workers

__all__ = ["EXPERIMENTS", "cmd_experiment", "cmd_bench", "add_commands"]

EXPERIMENTS = ("paper-000",)


def cmd_experiment(args) -> int:
    if args.name not in EXPERIMENTS:
        raise UsageError(f"unknown experiment '{args.name}' (choose from {', '.join(EXPERIMENTS)})")
    require_count("--trials", args.trials, 2)
    require_count("--timing-trials", args.timing_trials, 1)
    require_seed(args.seed)
    refuse_dataset_outputs(args.out)
    require_workers(args.workers)
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out} exists and is not a folder")
    plan = (
        reduced_plan(args.trials, args.seed, args.timing_trials)
        if args.reduced
        else Plan(trials=args.trials, seed=args.seed, timing_trials=args.timing_trials)
    )
    command = (
        "rig " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        if sys.argv[1:2] == ["experiment"]
        else f"rig experiment {args.name} --out {args.out} --trials {args.trials} --seed {args.seed}"
    )
    payload = run_paper000(args.out, plan, args.workers, command)
    for t in payload["targets"]:
        print(f"{t['verdict']:<6}  {t['target']}: {t['measured']}")
    verdicts = [c["verdict"] for c in payload["claims"]]
    print(
        f"paper claims: {verdicts.count('agrees')} agree, {verdicts.count('disagrees')} disagree, "
        f"{verdicts.count('n/a')} n/a (see {args.out / 'summary.md'})"
    )
    print(f"wrote {len(payload['files'])} files to {args.out} in {payload['wall_s']:.0f} s")
    return 0


def cmd_bench(args) -> int:
    require_count("--trials", args.trials, 1)
    require_count("--cell-trials", args.cell_trials, 2)
    require_seed(args.seed)
    refuse_dataset_outputs(args.json)
    payload = run_bench(
        args.trials,
        args.cell_trials,
        args.seed,
        progress=True,
    )
    payload["software"] = software_versions()
    print(f"median ms per solve ({args.trials} solves per cell; paper 000's iterative fit in MATLAB beside it)")
    names = list(payload["solve_ms"])
    print(f"  {'pins x views':<13}{'paper':>9}" + "".join(f"{n:>14}" for n in names))
    for key, paper_ms in payload["paper_table2_ms"].items():
        print(f"  {key:<13}{paper_ms:9.2f}" + "".join(f"{payload['solve_ms'][n][key]['median']:14.3f}" for n in names))
    cell = payload["monte_carlo_cell"]
    print(
        f"one {cell['trials']}-trial Monte-Carlo cell ({cell['component']}, {cell['views']} views): "
        + ", ".join(f"{n} {v['cell_s']:.1f} s" for n, v in cell["estimators"].items())
    )
    load = payload["machine"]["before"]["load_average_1_5_15"]
    print(
        f"machine: {payload['machine']['before']['cpu']}, {payload['machine']['before']['cores']} cores, "
        f"load {load[0]:.2f} at the start"
        if load
        else ""
    )
    if args.json:
        print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def add_commands(sub) -> None:
    """Register ``experiment`` and ``bench`` on the ``rig`` sub-parser set."""
    p = sub.add_parser(
        "experiment",
        help="reproduce a paper's study (paper-000: Figs. 4-8 and Table 2, analytic mode)",
        description="Reproduce paper 000's section-3 study in analytic mode with the default rig: "
        "Figs. 4-8 and Table 2 as PNG, CSV and JSON, with the joint and MAP estimators and "
        "the Cramer-Rao bound, and DIR/summary.md checking every claim.",
    )
    p.add_argument("name", help="the study: paper-000")
    p.add_argument("--out", type=path_arg, required=True, help="folder to write into (created if missing)")
    p.add_argument("--trials", type=int, default=2000, help="Monte-Carlo trials per cell (default 2000, as the paper)")
    p.add_argument("--seed", type=int, default=0, help="seed of the run (default 0)")
    p.add_argument("--workers", type=int, default=None, help="parallel processes (default: every core)")
    p.add_argument("--timing-trials", type=int, default=200, help="solves timed per Table-2 cell (default 200)")
    p.add_argument(
        "--reduced",
        action="store_true",
        help="smoke run: each figure at its default level and two angle errors only (two cells)",
    )
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser("bench", help="time each estimator over paper 000's Table-2 grid and one Monte-Carlo cell")
    p.add_argument("--json", type=path_arg, default=None, help="write the timings, machine and versions as JSON here")
    p.add_argument("--trials", type=int, default=200, help="solves timed per grid cell (default 200)")
    p.add_argument("--cell-trials", type=int, default=2000, help="trials of the Monte-Carlo cell (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.set_defaults(func=cmd_bench)
