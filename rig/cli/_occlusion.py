"""``rig occlusion``: free shooting intervals, chosen angles, a polar plot and the render check."""

from __future__ import annotations

from pathlib import Path

from rig.core import (
    RenderSpec,
    UsageError,
    check_value,
    load_component,
    load_rig,
    write_bytes_atomic,
    write_json_atomic,
)
from rig.harness import occlusion_payload, polar_plot_png, render_check
from rig.render import RenderSettings
from rig.sim import DEFAULT_MARGIN_PX, DEFAULT_MIN_SEPARATION_DEG, GRIP_SCHEMES, METHODS, SELECTIONS

from ._common import add_spec_arguments, path_arg, refuse_dataset_outputs, require_count, require_within

__all__ = ["format_occlusion", "cmd_occlusion", "add_commands"]


def format_occlusion(payload: dict) -> str:
    """The plan (and the check, when there is one) as ``rig occlusion`` prints it."""
    fmt = lambda ivs: ", ".join(f"{a:.2f}-{b:.2f}" for a, b in ivs) or "none"  # noqa: E731
    lines = [
        f"{payload['component']} on {payload['rig']}: {payload['method']} test, grip {payload['grip']} "
        f"(+-{payload['grip_bounds']['offset_mm']:g} mm, +-{payload['grip_bounds']['rotation_deg']:g} deg), "
        f"margin {payload['margin_px']:g} px, belt +-{payload['belt_error_deg']:g} deg",
        f"  free (deg):   {fmt(payload['free_intervals_unshrunk_deg'])}",
        f"  usable (deg): {fmt(payload['free_intervals_deg'])}   [{payload['elapsed_ms']:.1f} ms]",
    ]
    for name, c in payload["constructions"].items():
        lines.append(f"  {name}: {fmt(c['intervals_deg'])}   [{c['elapsed_ms']:.1f} ms]")
    if payload["problem"]:
        lines.append(f"  {payload['problem']}")
    else:
        bound = ", ".join(f"{name} {v:.2f} um" for name, v in payload["predicted_error_um"].items())
        lines.append(
            f"  chosen ({payload['k']}, {payload['selection']}; worst pin's CRB {bound}): "
            + ", ".join(f"{a:.2f}" for a in payload["chosen_angles_deg"])
            + f"   (largest feasible K at {payload['min_separation_deg']:g} deg apart: "
            f"{payload['largest_feasible_k']})"
        )
    check = payload.get("check")
    if check:
        a, c = check["agreement"], check["confusion"]
        lines.append(
            f"  check: {check['views']} renders every {check['step_deg']:g} deg at {check['spp']} spp: "
            f"agree {a['agree']}, disagree {a['disagree']}, disagree farther than {a['far_deg']:g} deg "
            f"from a boundary {a['disagree_far']}"
        )
        lines.append(
            f"    predicted free:  observed free {c['predicted_free']['observed_free']}, "
            f"touching {c['predicted_free']['observed_touch']}"
        )
        lines.append(
            f"    predicted touch: observed free {c['predicted_touch']['observed_free']}, "
            f"touching {c['predicted_touch']['observed_touch']}"
        )
        for d in check["disagreements"]:
            lines.append(
                f"    {d['angle_deg']:7.2f} deg: predicted {d['predicted']}, observed {d['observed']}, "
                f"{d['distance_to_boundary_deg']:.3f} deg from a boundary"
            )
        lines.append(
            f"    planned (usable) angles swept {check['planned_views_swept']}, observed touching "
            f"{check['planned_views_observed_touching']}"
        )
    return "\n".join(lines)


_TURN = "an angle between views is at most a turn"


def cmd_occlusion(args) -> int:
    require_count("--k", args.k, 1, 360, "more than one shooting angle a degree adds nothing")
    if not args.min_separation_deg > 0:
        raise UsageError(f"--min-separation-deg must be positive, got {args.min_separation_deg:g}")
    require_within("--min-separation-deg", args.min_separation_deg, 0, 360, _TURN, open_low=True)
    if args.margin_px is not None:
        require_within("--margin-px", args.margin_px, 0, 1000, "a gap of 1000 px is wider than the image")
    refuse_dataset_outputs(args.json, args.plot, args.check)
    component, rig = load_component(args.component), load_rig(args.rig)
    if args.check is not None:  # refuse bad render settings before the intervals are computed
        check_value(RenderSpec, "spp", args.spp, "--spp")
        try:
            RenderSettings(spp=args.spp, sampler=rig.render.sampler).check()
        except UsageError as exc:  # the render settings' own check, named by its flag here
            raise UsageError(f"--spp: {exc}") from None
        if not args.step_deg > 0:
            raise UsageError(f"--step-deg must be positive, got {args.step_deg:g}")
        require_within(
            "--step-deg", args.step_deg, 0.01, 360, _TURN, why_low="a step under 0.01 deg is 36000 renders a turn"
        )
    margin = args.margin_px if args.margin_px is not None else (0.0 if args.method == "tangent" else DEFAULT_MARGIN_PX)
    payload, plan = occlusion_payload(
        component,
        rig,
        k=args.k,
        method=args.method,
        grip=args.grip,
        margin_px=margin,
        min_separation_deg=args.min_separation_deg,
        selection=args.selection,
    )
    if args.check is not None:
        payload["check"] = render_check(
            component, rig, Path(args.check), step_deg=args.step_deg, spp=args.spp, usable_deg=plan.usable_deg
        )
    print(format_occlusion(payload))
    if args.plot:
        title = (
            f"{component.name} on {rig.name}: {plan.method}, grip {plan.grip}, margin {plan.margin_px:g} px, "
            f"belt {plan.belt_deg:g} deg"
        )
        png = polar_plot_png(component, plan, payload["chosen_angles_deg"], title)
        print(f"wrote {write_bytes_atomic(args.plot, png)}")
    if args.check is not None:
        print(f"wrote {payload['check']['contact_sheet']}")
    print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def add_commands(sub) -> None:
    """Register ``rig occlusion`` on the CLI's subparsers."""
    p = sub.add_parser(
        "occlusion",
        help="occlusion-free shooting intervals and angles (paper 001, section 1)",
        description="Free shooting intervals of a part on a rig (every grip pose within the rig's "
        "bounds, shrunk by the belt error), K shooting angles spread evenly inside them, "
        "a polar plot, and with --check the prediction checked against renders.",
    )
    add_spec_arguments(p)
    p.add_argument("--json", type=path_arg, required=True, help="write the result as JSON here")
    p.add_argument("--plot", type=path_arg, default=None, help="write the polar plot PNG here")
    p.add_argument(
        "--check",
        type=path_arg,
        default=None,
        metavar="DIR",
        help="render a sweep of angles into DIR and check the prediction against the images",
    )
    p.add_argument("--k", type=int, default=8, help="number of shooting angles (default 8)")
    p.add_argument(
        "--selection",
        choices=SELECTIONS,
        default="even",
        help="even: spread as evenly as the intervals allow (default); crb: then moved inside the "
        "intervals to lower the worst pin's Cramer-Rao bound",
    )
    p.add_argument("--method", choices=METHODS, default="exact", help="exact (default) or tangent (the paper's)")
    p.add_argument(
        "--grip",
        choices=GRIP_SCHEMES,
        default="box",
        help="grip poses: box (every pose within the bounds, default), paper (its six extremes), nominal",
    )
    p.add_argument(
        "--margin-px",
        type=float,
        default=None,
        help=f"least gap between silhouettes, px (default {DEFAULT_MARGIN_PX:g}; tangent has none)",
    )
    p.add_argument(
        "--min-separation-deg",
        type=float,
        default=DEFAULT_MIN_SEPARATION_DEG,
        help=f"least gap between chosen angles, deg (default {DEFAULT_MIN_SEPARATION_DEG:g})",
    )
    p.add_argument("--step-deg", type=float, default=1.0, help="sweep step of --check, deg (default 1)")
    p.add_argument("--spp", type=int, default=16, help="samples per pixel of the --check renders (default 16)")
    p.set_defaults(func=cmd_occlusion)
