"""``rig estimate``, ``rig score``, ``rig validate`` and ``rig check-edges``: thin layers over
:mod:`rig.evaluate` (estimate_dataset, estimate_envelope_dataset, score_dataset) and :mod:`rig.harness`
(validate_payload, check_edges)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rig.core import RenderSpec, UsageError, check_value, load_rig, write_json_atomic
from rig.data import refuse_dataset_file
from rig.evaluate import (
    ANGLE_SOURCES,
    ENVELOPES,
    ESTIMATORS,
    SECTION_SOURCES,
    estimate_dataset,
    estimate_envelope_dataset,
    estimates_path,
    score_dataset,
)
from rig.harness import check_edges, format_tables, validate_payload

from ._common import add_spec_arguments, path_arg, refuse_dataset_outputs, require_count, require_seed

__all__ = [
    "cmd_estimate",
    "format_failures",
    "format_scores",
    "cmd_score",
    "cmd_validate",
    "add_commands",
    "cmd_check_edges",
    "add_check_edges",
]


def _envelope_flags(args) -> None:
    """``--envelope`` and ``--angles`` belong to the envelope method: refused with a pose method."""

    if args.method != "envelope":
        given = [f for f, v in (("--envelope", args.envelope), ("--angles", args.angles)) if v is not None]
        if given:
            raise UsageError(
                f"{' and '.join(given)} appl{'y' if len(given) > 1 else 'ies'} only with --method "
                f"envelope, not --method {args.method}"
            )
    args.envelope = args.envelope or ENVELOPES[0]
    args.angles = args.angles or ANGLE_SOURCES[0]


def cmd_estimate(args) -> int:
    _envelope_flags(args)
    refuse_dataset_file(args.json, args.dir)
    refuse_dataset_outputs(args.json)
    # written before the checkpoint goes: a kill at any point loses no finished trial
    path = estimates_path(args.dir, args.method)
    if args.method == "envelope":
        payload = estimate_envelope_dataset(
            args.dir, args.envelope, args.angles, pin_sections=args.pin_sections, out=path
        )
    else:
        payload = estimate_dataset(args.dir, args.method, pin_sections=args.pin_sections, out=path)
    if args.method == "envelope":
        not_ok = sum(int(np.sum(np.asarray(t["status"]) != "ok")) for t in payload["trials"] if "status" in t)
        envelope_ms = payload["median_envelope_ms"]
        print(
            f"{args.dir}: envelope ({args.envelope}, {args.angles} angles), {len(payload['trials'])} trials, "
            f"{not_ok} pins not ok, {payload['failures']} failures, {payload['median_ms_per_part']:.1f} ms per "
            f"part (edges + {'fit + ' if args.angles == 'fitted' else ''}envelope, median; envelope "
            f"{'-' if envelope_ms is None else f'{envelope_ms:.1f}'} ms)"
        )
        failed = [t for t in payload["trials"] if t["centres_xz_mm"] is None]
    else:
        withheld = sum(int((~np.asarray(t["valid"])).sum()) for t in payload["trials"])
        print(
            f"{args.dir}: {payload['method']}, {len(payload['trials'])} trials, {withheld} observations withheld "
            f"(hidden or merged), {payload['failures']} failures, {payload['median_ms_per_part']:.1f} ms per part "
            f"(features + fit, median)"
        )
        failed = [t for t in payload["trials"] if t["tips_mm"] is None]
    for t in failed:
        print(f"  trial {t['trial']}: failed [{t.get('reason') or 'fit_failed'}]: {t['error']}")
    failed_trials = {t["trial"] for t in failed}
    for t in payload["trials"]:
        for n in t.get("notes", []) if t["trial"] not in failed_trials else []:
            print(f"  trial {t['trial']}: {_where(n)} [{n['reason']}]: {n['message']}")
    print(f"wrote {path}")
    if args.json and Path(args.json) != path:
        print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def _where(note: dict) -> str:
    return f"view {note['view']}" if "view" in note else f"pin {note['pin']}"


def format_failures(methods: dict) -> str:
    """Per method the failed trials by reason, each failed trial, and what was left out of the
    others (``rig score``, ``rig validate``)."""
    lines = []
    for name, s in methods.items():
        if s["failed"]:
            counts = ", ".join(f"{r} {c}" for r, c in s.get("failure_reasons", {}).items())
            lines.append(
                f"  {name}: {len(s['failed'])} of {s['trials']} trials failed ({counts}); "
                f"the statistic is over the other {s['trials'] - len(s['failed'])}"
            )
        for f in s["failed"]:
            lines.append(f"  {name} trial {f['trial']} failed [{f.get('reason', 'fit_failed')}]: {f['error']}")
        for d in s.get("degraded", []):
            lines.append(f"  {name} trial {d['trial']} {_where(d)} [{d['reason']}]: {d['message']}")
    return "\n".join(lines)


def format_scores(methods: dict, analytic: dict | None = None) -> str:
    w = max(14, *(len(name) + 2 for name in methods))
    lines = [
        f"  {'method':<{w}}{'max_error_mm':>14}{'max_error_y_mm':>16}{'failures':>10}"
        + (f"{'analytic_mm':>13}{'ratio':>8}" if analytic else "")
    ]
    for name, s in methods.items():
        e, ey = s["max_error_mm"], s["max_error_y_mm"]
        row = (
            f"  {name:<{w}}{'-' if e is None else f'{e:.4f}':>14}{'-' if ey is None else f'{ey:.4f}':>16}"
            f"{s['failures']:>10}"
        )
        if analytic:
            a = analytic.get(name, {}).get("max_error_mm")  # none for the envelope
            row += (
                f"{a:13.4f}{(e / a if e is not None else float('nan')):8.2f}" if a is not None else f"{'-':>13}{'-':>8}"
            )
        lines.append(row)
    return "\n".join(lines)


def cmd_score(args) -> int:
    refuse_dataset_file(args.json, args.dir)
    refuse_dataset_outputs(args.json)
    payload = score_dataset(args.dir)
    print(f"{args.dir}: max over pins of |mean| + 3 std of the tip error over trials (x, z; and y)")
    print(format_scores(payload["methods"]))
    envelope = payload["methods"].get("envelope")
    if envelope:
        c = envelope["correction_error"]
        for label, e in (
            ("inscribed circles", envelope["pitch_error_mm"]),
            ("circle fit", envelope["circle_fit"]["pitch_error_mm"]),
        ):
            if e["n"]:
                print(
                    f"  envelope pitch error e = k - {envelope['pitch_mm']:g} mm over {e['n']} pairs, {label}: "
                    f"mean {e['mean']:+.4f}, std {e['std']:.4f}, max {e['max']:+.4f}, min {e['min']:+.4f} mm"
                )
        if c["x_mm"]["n"]:
            print(
                f"  envelope correction (eq. 18) max |error|: x {c['x_mm']['max_abs']:.4f} mm, "
                f"z {c['z_mm']['max_abs']:.4f} mm, theta {c['theta_deg']['max_abs']:.4f} deg"
            )
    failures = format_failures(payload["methods"])
    if failures:
        print(failures)
    path = Path(args.dir) / "score.json"
    print(f"wrote {write_json_atomic(path, payload)}")
    if args.json and Path(args.json) != path:
        print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def cmd_validate(args) -> int:
    require_count("--trials", args.trials, 2)
    require_seed(args.seed)
    if args.spp is not None:
        check_value(RenderSpec, "spp", args.spp, "--spp")
    refuse_dataset_file(args.json, args.out)
    refuse_dataset_outputs(args.json)
    payload = validate_payload(
        args.component,
        args.rig,
        args.trials,
        args.out,
        args.seed,
        args.spp,
        args.angles,
        pin_sections=args.pin_sections,
    )
    print(
        f"{payload['component']} on {payload['rig']}: {payload['trials']} rendered trials, seed {payload['seed']}, "
        f"commanded {', '.join(f'{a:g}' for a in payload['commanded_deg'])} deg, "
        + ("pin sections from the spec, " if payload["pin_sections"] == "spec" else "")
        + f"angle error {payload['angle_error_deg']:g} deg; feature noise u {payload['feature_noise_px'][0]:.4f} px, "
        f"v {payload['feature_noise_px'][1]:.4f} px (analytic matched: {payload['matched_noise_um']:.3f} um)"
    )
    print(format_scores(payload["methods"], payload["analytic"]))
    print(
        "  analytic with the rig's noise model: "
        + ", ".join(f"{m} {s['max_error_mm']:.4f}" for m, s in payload["analytic_rig_noise"].items())
    )
    print(
        "  pipeline ms per part (median; pose methods: features + fit; envelope: edges + fit + envelope): "
        + ", ".join(f"{m} {t:.1f}" for m, t in payload["ms_per_part"].items())
    )
    print(format_tables(payload["methods"]))
    failures = format_failures(payload["methods"])
    if failures:
        print(failures)
    if args.json:
        print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def _add_pin_sections(p) -> None:
    p.add_argument(
        "--pin-sections",
        default=SECTION_SOURCES[0],
        choices=SECTION_SOURCES,
        help="what the pipeline is told of the pins: round (its round model of the diameters; default) or "
        "spec (the component spec's cross-sections and tip end faces)",
    )


def add_commands(sub) -> None:
    """Register ``estimate``, ``score`` and ``validate`` on the ``rig`` parser's subparsers."""

    p = sub.add_parser(
        "estimate",
        help="run the pipeline on a dataset's images (never its truth)",
        description="Tip features of every view, then one pose estimator per trial (or line-L edges and "
        "the envelope); writes DIR/estimates-METHOD.json beside the dataset.",
    )
    p.add_argument("dir", type=path_arg, help="dataset folder (manifest.json and images)")
    p.add_argument(
        "--method",
        default="iterative",
        choices=(*ESTIMATORS, "envelope"),
        help="pose estimator, or the envelope of paper 001 (default iterative)",
    )
    p.add_argument(
        "--envelope",
        default=None,
        choices=ENVELOPES,
        help="with --method envelope: exact polygons or the paper's raster (default exact)",
    )
    p.add_argument(
        "--angles",
        default=None,
        choices=ANGLE_SOURCES,
        help="with --method envelope: commanded view angles or the joint fit's (default commanded)",
    )
    _add_pin_sections(p)
    p.add_argument("--json", type=path_arg, default=None, help="also write the estimates here")
    p.set_defaults(func=cmd_estimate)

    p = sub.add_parser(
        "score",
        help="score a dataset's estimates against its truth.json",
        description="Per-pin tip errors and the papers' max |mean| + 3 std over trials for every "
        "estimates-METHOD.json in DIR; writes DIR/score.json.",
    )
    p.add_argument("dir", type=path_arg, help="dataset folder with estimates-METHOD.json")
    p.add_argument("--json", type=path_arg, default=None, help="also write the scores here")
    p.set_defaults(func=cmd_score)

    p = sub.add_parser(
        "validate",
        help="render, estimate with every method, score, and compare with analytic mode",
        description="The whole chain on rendered trials: render (or resume) at the commanded angles, "
        "every pose method and the envelope (exact; fitted and commanded angles) on the "
        "images, scored against truth.json, beside analytic mode and paper 001's Tables 2-3.",
    )
    add_spec_arguments(p, "table1-4pin")
    p.add_argument("--trials", type=int, default=30, help="trials (default 30)")
    p.add_argument("--out", type=path_arg, required=True, help="dataset folder (new, or one to resume)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--spp", type=int, default=None, help="samples per pixel (default: the rig's)")
    p.add_argument(
        "--angles",
        default=None,
        help="commanded angles: paper (k*45 deg), auto (occlusion-free plan) or a list: 0,45,90 "
        "(default: the rig's [shooting] angles_deg)",
    )
    _add_pin_sections(p)
    p.add_argument("--json", type=path_arg, default=None, help="write the comparison as JSON here")
    p.set_defaults(func=cmd_validate)
    add_check_edges(sub)


def cmd_check_edges(args) -> int:
    require_count("--rows", args.rows, 4, 1000, "the rows are measured around line L, a few dozen suffice")
    refuse_dataset_outputs(args.json)
    payload = check_edges(load_rig(args.rig), rows=args.rows, variant=args.variant)
    print(f"  {'operator':<10}{'spp':>5}{'noise':>7}{'bits':>6}{'bias px':>10}{'std px':>9}{'ms/img':>8}")
    for s in payload["settings"]:
        print(
            f"  {s['operator']:<10}{s['spp']:>5}{'yes' if s['noise'] else 'no':>7}{s['bit_depth'] or '-':>6}"
            f"{s['mean_px']:+10.4f}{s['std_px']:9.4f}{s['ms_per_image']:8.2f}"
        )
    print(
        f"default operator {payload['operator']}: max_abs_bias_px {payload['max_abs_bias_px']:.4f} "
        f"(noise-free, spp {payload['reference_spp']}), std_px {payload['std_px']:.4f} (rig noise)"
    )
    if args.json:
        print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def add_check_edges(sub) -> None:
    """Register ``check-edges`` on the ``rig`` parser's subparsers."""
    p = sub.add_parser("check-edges", help="edge operators' bias and spread on renders at known geometry")
    add_spec_arguments(p, rig_only=True)
    p.add_argument("--rows", type=int, default=24, help="rows around line L per view (default 24)")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default automatic)")
    p.add_argument("--json", type=path_arg, default=None, help="write the study as JSON here")
    p.set_defaults(func=cmd_check_edges)
