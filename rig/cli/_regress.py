"""``rig regress``: a thin layer over rig.regress."""

from __future__ import annotations

import math
from pathlib import Path

from rig.core import BaselineError, DatasetError, EstimateError, UsageError, software_versions, write_json_atomic
from rig.data import refuse_dataset_file as refuse
from rig.harness import Tolerance, baseline_payload, format_rows, load_baseline, make_baseline, regress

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


def refuse_dataset_file(path: Path | None, folder: Path, flag: str) -> None:
    """Never write over a dataset's own files: its manifest, its truth or anything under images/."""

    try:
        refuse(path, folder, flag)
    except DatasetError as exc:
        raise UsageError(str(exc)) from None


def write_baseline(folder: Path, path: Path) -> Path:
    """Run the pipeline on a dataset and write its baseline to ``path`` (for ``rig render --baseline``)."""

    refuse_dataset_file(path, folder, "--baseline")
    try:
        baseline = make_baseline(folder, software=software_versions())
    except (BaselineError, EstimateError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    return write_json_atomic(path, baseline)


def cmd_regress(args) -> int:
    if args.baseline is None and args.write_baseline is None:
        raise UsageError("give --baseline BASELINE.json to compare with, or --write-baseline PATH to make one")
    tolerance = Tolerance(
        parse_tolerance(args.tolerance, "--tolerance", percent=True),
        parse_tolerance(args.tolerance_mm, "--tolerance-mm"),
    )
    for path, flag in ((args.json, "--json"), (args.write_baseline, "--write-baseline")):
        refuse_dataset_file(path, args.dir, flag)
    software = software_versions()
    code = 0
    try:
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
    except (BaselineError, EstimateError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    return code


def print_report(args, payload: dict) -> None:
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
    p.add_argument("dir", type=Path, help="dataset folder (manifest.json, truth.json and images)")
    p.add_argument("--baseline", type=Path, default=None, help="baseline JSON to compare with")
    p.add_argument(
        "--tolerance",
        default="0.05",
        help="relative growth allowed before a figure regresses: 0.05 or 5%% (default 0.05)",
    )
    p.add_argument("--tolerance-mm", default="0.0001", help="absolute growth always allowed, mm (default 0.0001)")
    p.add_argument("--all", action="store_true", help="print every pin's bound, not only those that changed")
    p.add_argument("--json", type=Path, default=None, help="write the comparison as JSON here")
    p.add_argument(
        "--write-baseline",
        type=Path,
        default=None,
        help="write a baseline of the current pipeline on DIR here (after the comparison, if any)",
    )
    p.set_defaults(func=cmd_regress)
