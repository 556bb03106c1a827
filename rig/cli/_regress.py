"""``rig regress``: a thin layer over :func:`rig.harness.regress` and :func:`rig.harness.make_baseline`."""

from __future__ import annotations

import math
from pathlib import Path

from rig.core import UsageError, software_versions, write_json_atomic
from rig.data import refuse_dataset_file
from rig.harness import Tolerance, baseline_payload, load_baseline, make_baseline, regress

from ._common import path_arg, refuse_dataset_outputs

__all__ = [
    "EXIT_REGRESSION",
    "parse_tolerance",
    "write_baseline",
    "cmd_regress",
    "format_rows",
    "print_report",
    "add_commands",
]

EXIT_REGRESSION = 1


def parse_tolerance(text: str, flag: str, percent: bool = False) -> float:
    """A tolerance from the command line: a finite number >= 0 (with ``percent``, ``5%`` is 0.05)."""

    value = text.strip()
    scale = 1.0
    if percent and value.endswith("%"):
        value, scale = value[:-1], 0.01
    try:
        number = float(value) * scale
    except ValueError:
        raise UsageError(f"{flag} must be a number{' or a percentage' if percent else ''}, got '{text}'") from None
    if not math.isfinite(number) or number < 0:
        raise UsageError(f"{flag} must be finite and at least 0, got '{text}'")
    return number


def write_baseline(folder: Path, path: Path) -> Path:
    """Run the pipeline on a dataset and write its baseline to ``path`` (for ``rig render --baseline``)."""

    refuse_dataset_file(path, folder)
    return write_json_atomic(path, make_baseline(folder, software=software_versions()))


def cmd_regress(args) -> int:
    if args.baseline is None and args.write_baseline is None:
        raise UsageError("give --baseline BASELINE.json to compare with, or --write-baseline PATH to make one")
    tolerance = Tolerance(
        parse_tolerance(args.tolerance, "--tolerance", percent=True),
        parse_tolerance(args.tolerance_mm, "--tolerance-mm"),
    )
    for path in (args.json, args.write_baseline):
        refuse_dataset_file(path, args.dir)
    refuse_dataset_outputs(args.json, args.write_baseline)
    software = software_versions()
    code = 0
    if args.baseline is not None:
        baseline = load_baseline(args.baseline)
        payload = regress(args.dir, baseline, tolerance, baseline_name=str(args.baseline), software=software)
        code = EXIT_REGRESSION if payload["regressions"] else 0
        print_report(args, payload)
        if args.json:
            print(f"wrote {write_json_atomic(args.json, payload)}")
    if args.write_baseline is not None:
        # after a comparison, its statistics: the pipeline does not run twice
        new = (
            baseline_payload(payload["identity"], payload["methods"], software)
            if args.baseline is not None
            else make_baseline(args.dir, software=software)
        )
        print(f"wrote {write_json_atomic(args.write_baseline, new)} (baseline of {args.dir})")
    return code


def _figure(value, unit: str, signed: bool = False) -> str:
    if value is None:
        return "-"
    if unit == "count":
        return f"{value:+d}" if signed else f"{value:d}"
    return f"{value:+.6f}" if signed else f"{value:.6f}"


def format_rows(rows: list[dict], show_all: bool = False) -> str:
    """The comparison table: headline figures always, a pin's bound only when not ``same`` (or all)."""
    shown = [r for r in rows if show_all or not r["per_pin"] or r["verdict"] != "same"]
    w = max([14] + [len(r["method"]) + 2 for r in shown])
    m = max([16] + [len(r["metric"]) + 2 for r in shown])
    lines = [f"  {'method':<{w}}{'metric':<{m}}{'baseline':>11}{'now':>11}{'change':>11}{'':>9}  verdict"]
    for r in shown:
        relative = f"{r['change'] / r['baseline']:+.1%}" if r["unit"] == "mm" and r["change"] and r["baseline"] else ""
        lines.append(
            f"  {r['method']:<{w}}{r['metric']:<{m}}{_figure(r['baseline'], r['unit']):>11}"
            f"{_figure(r['now'], r['unit']):>11}{_figure(r['change'], r['unit'], True):>11}{relative:>9}"
            f"  {r['verdict']}"
        )
    hidden = [r for r in rows if r not in shown]
    if hidden:
        lines.append(f"  (and {len(hidden)} per-pin bounds, all same; --all prints them)")
    return "\n".join(lines)


def print_report(args, payload: dict) -> None:
    """The comparison as ``rig regress`` prints it: the table, the times, what changed, the summary."""
    t = payload["tolerance"]
    print(
        f"{args.dir} against {args.baseline}: {payload['identity']['trials']} trials x "
        f"{payload['identity']['views']} views; a figure regresses when it grows by more than "
        f"{t['relative']:.1%} or {t['absolute_mm']:g} mm, whichever is larger; a failure count when it grows"
    )
    print(format_rows(payload["rows"], args.all))
    timing = ", ".join(f"{m} {_ms(v['now'])} (baseline {_ms(v['baseline'])})" for m, v in payload["timing_ms"].items())
    print(f"  ms per part, median (reported, not compared): {timing}")
    for key in ("software", "pipeline"):
        then, now = payload[key]["baseline"], payload[key]["now"]
        changed = sorted(k for k in set(then or {}) | set(now or {}) if (then or {}).get(k) != (now or {}).get(k))
        if changed:
            print(
                f"  {key} differs from the baseline's: "
                + ", ".join(f"{k} {(then or {}).get(k)} -> {(now or {}).get(k)}" for k in changed)
            )
    c = payload["counts"]
    summary = (
        f"{len(payload['rows'])} figures: {c['same']} same, {c['better']} better, {c['worse']} worse "
        f"(within tolerance), {c['REGRESSION']} REGRESSION"
    )
    if payload["regressions"]:
        named = ", ".join(f"{r['method']} {r['metric']}" for r in payload["regressions"])
        print(f"{summary}: {named}")
    else:
        print(f"{summary}: no regression")


def _ms(value) -> str:
    return "-" if value is None else f"{value:.1f}"


def add_commands(sub) -> None:
    """Register ``regress`` on the ``rig`` parser's subparsers."""
    p = sub.add_parser(
        "regress",
        help="the current pipeline on a stored image set against its baseline",
        description="Run every method of the baseline on a stored dataset (read only: nothing is "
        "written into DIR), compare each statistic with the baseline and exit 1 on a "
        "regression beyond the tolerance; or write a baseline with --write-baseline.",
    )
    p.add_argument("dir", type=path_arg, help="dataset folder (manifest.json, truth.json and images)")
    p.add_argument("--baseline", type=path_arg, default=None, help="baseline JSON to compare with")
    p.add_argument(
        "--tolerance",
        default="0.05",
        help="relative growth allowed before a figure regresses: 0.05 or 5%% (default 0.05)",
    )
    p.add_argument("--tolerance-mm", default="0.0001", help="absolute growth always allowed, mm (default 0.0001)")
    p.add_argument("--all", action="store_true", help="print every pin's bound, not only those that changed")
    p.add_argument("--json", type=path_arg, default=None, help="write the comparison as JSON here")
    p.add_argument(
        "--write-baseline",
        type=path_arg,
        default=None,
        help="write a baseline of the current pipeline on DIR here (after the comparison, if any)",
    )
    p.set_defaults(func=cmd_regress)
