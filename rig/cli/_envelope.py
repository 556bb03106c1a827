"""``rig envelope-study``: the envelope method on a component in analytic mode (paper 001, Table 2)."""

from __future__ import annotations

from rig.core import PAPER_TABLE2_MM, ShaftSpec, check_value, load_component, load_rig, write_json_atomic
from rig.harness import run_study

from ._common import add_spec_arguments, path_arg, refuse_dataset_outputs, require_count, require_seed, require_within

__all__ = ["cmd_envelope_study", "add_commands"]


def cmd_envelope_study(args) -> int:
    require_count("--trials", args.trials, 1)
    require_seed(args.seed)
    refuse_dataset_outputs(args.json)
    for error in args.angle_error_deg:
        check_value(ShaftSpec, "amplitude_deg", error, "--angle-error-deg")
    require_within(
        "--resolution-mm",
        args.resolution_mm,
        0.0005,
        1,
        "a raster cell over 1 mm is wider than a pin",
        why_low="a cell under a quarter of the paper's 2 um is far below the edges' noise and only takes longer",
    )
    component, rig = load_component(args.component), load_rig(args.rig)
    rows = []
    for error in args.angle_error_deg:
        for angles in args.angles:
            for method in args.envelope:
                rows.append(
                    run_study(
                        component,
                        rig,
                        trials=args.trials,
                        seed=args.seed,
                        angle_error_deg=error,
                        angles=angles,
                        method=method,
                        resolution_mm=args.resolution_mm,
                    )
                )
    print(
        f"{'belt deg':>8} {'angles':>9} {'envelope':>8} | {'|e| mean':>8} {'std':>7} {'max':>7} {'min':>7} "
        f"| {'e mean':>8} | {'dx':>7} {'dz':>7} {'dth deg':>7} (rigid, max |err|) | {'ms':>6}"
    )
    print(
        f"{'paper':>8} {'':>9} {'':>8} | "
        + " ".join(f"{PAPER_TABLE2_MM[k]:>{8 if k == 'mean' else 7}.4f}" for k in ("mean", "std", "max", "min"))
    )
    for r in rows:
        a, e, c = r["abs_pitch_error_mm"], r["pitch_error_mm"], r["correction_error"]["rigid"]
        print(
            f"{r['angle_error_deg']:>8g} {r['angles']:>9} {r['method']:>8} | {_stat(a, 'mean', 8)} "
            f"{_stat(a, 'std', 7)} {_stat(a, 'max', 7)} {_stat(a, 'min', 7)} | {_stat(e, 'mean', 8)} | "
            f"{_stat(c['x_mm'], 'max', 7)} {_stat(c['z_mm'], 'max', 7)} {_stat(c['theta_deg'], 'max', 7)}"
            f"                    | {r['time_ms']['mean']:>6.1f}"
        )
    if args.json is not None:
        write_json_atomic(args.json, {"paper_table2_mm": PAPER_TABLE2_MM, "runs": rows})
    return 0


def _stat(stats: dict, key: str, width: int) -> str:
    """One figure of :func:`rig.evaluate.abs_stats`, or ``-`` where there were no values (a part with
    no two pins in a row has no pitch error)."""
    return f"{stats[key]:>{width}.4f}" if stats.get("n") else f"{'-':>{width}}"


def add_commands(sub) -> None:
    """Register ``rig envelope-study`` on the CLI's subparsers."""
    p = sub.add_parser(
        "envelope-study",
        help="the envelope method in analytic mode, paper 001's Table 2",
        description="Exact line-L edges from the true geometry plus the rig's edge noise, the envelope "
        "(exact and/or raster) with commanded or true view angles at the occlusion-free "
        "shooting angles; pitch error e = k - 2.77 mm and correction errors against truth.",
    )
    add_spec_arguments(p, "dp15")
    p.add_argument("--trials", type=int, default=30, help="trials per cell (default 30, as the paper)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--angle-error-deg",
        type=float,
        nargs="+",
        default=[0.05, 0.5],
        help="belt angle error amplitudes, deg (default 0.05 0.5)",
    )
    p.add_argument("--angles", nargs="+", choices=("commanded", "true"), default=["commanded", "true"])
    p.add_argument("--envelope", nargs="+", choices=("exact", "raster"), default=["exact", "raster"])
    p.add_argument("--resolution-mm", type=float, default=0.002, help="raster cell size, mm (default 0.002)")
    p.add_argument("--json", type=path_arg, default=None, help="write the runs as JSON here")
    p.set_defaults(func=cmd_envelope_study)
