"""``rig occlusion``: free shooting intervals, chosen angles, a polar plot and the render check."""
from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np

from pipeline import occlusion as occ
from pipeline.silhouettes import silhouettes_touch

from .cli import add_spec_arguments
from .io import write_bytes_atomic, write_json_atomic
from .occlusion import (DEFAULT_MARGIN_PX, DEFAULT_MIN_SEPARATION_DEG, GRIP_SCHEMES, METHODS, OcclusionPlan,
                        SELECTIONS, focal_length_px, free_intervals, predicted_error_mm, split_at_zero)
from .specs import ComponentSpec, RigSpec, load_component, load_rig

FAR_DEG = 0.5  # a disagreement farther than this from a predicted boundary counts as a real one
SHEET_TILES = 24  # renders on the contact sheet


def _usage_error(message: str) -> Exception:
    from .cli import UsageError  # rig.cli imports this module to register the command

    return UsageError(message)


# --------------------------------------------------------------------------- intervals and angles

def occlusion_payload(component: ComponentSpec, rig: RigSpec, *, k: int, method: str, grip: str,
                      margin_px: float, min_separation_deg: float,
                      selection: str = "even") -> tuple[dict, OcclusionPlan]:
    """The JSON of ``rig occlusion`` without the check, and the plan it came from."""
    if k < 1:
        raise _usage_error(f"--k must be at least 1, got {k}")
    if min_separation_deg <= 0:
        raise _usage_error(f"--min-separation-deg must be positive, got {min_separation_deg:g}")
    try:
        plan = free_intervals(component, rig, method=method, grip=grip, margin_px=margin_px)
    except ValueError as exc:
        raise _usage_error(str(exc)) from None
    usable = np.deg2rad(plan.usable_deg)
    separation = np.deg2rad(min_separation_deg)
    predicted_um = {}
    try:
        chosen, problem = occ.choose_angles(usable, k, separation), None
        objective = predicted_error_mm(component, rig)
        predicted_um["even"] = objective(chosen) * 1e3
        if selection == "crb":
            chosen = occ.refine_angles(chosen, usable, separation, objective)
            predicted_um["crb"] = objective(chosen) * 1e3
        chosen = np.rad2deg(chosen)
    except ValueError as exc:
        chosen, problem = np.zeros(0), str(exc)
    # the paper's own construction beside the chosen method, before the belt shrink
    constructions = {}
    for name, m, g, mp in (("tangent_box", "tangent", "box", 0.0), ("tangent_paper_six", "tangent", "paper", 0.0),
                           (f"exact_box_margin_{margin_px:g}px", "exact", "box", margin_px)):
        other = free_intervals(component, rig, method=m, grip=g, margin_px=mp)
        constructions[name] = {"intervals_deg": split_at_zero(other.free_deg), "elapsed_ms": other.elapsed_ms}
    payload = {
        "component": component.name,
        "rig": rig.name,
        "method": method,
        "grip": grip,
        "margin_px": margin_px,
        "belt_error_deg": plan.belt_deg,
        "grip_bounds": {"offset_mm": rig.grip.offset_mm, "rotation_deg": rig.grip.rotation_deg},
        "camera_radius_mm": rig.camera.distance_to_axis_mm,
        "pin_diameters_mm": sorted(set(component.diameters_mm.tolist())),
        "free_intervals_deg": split_at_zero(plan.usable_deg),
        "free_intervals_unshrunk_deg": split_at_zero(plan.free_deg),
        "constructions": constructions,
        "k": k,
        "min_separation_deg": min_separation_deg,
        "chosen_angles_deg": chosen.tolist(),
        "selection": selection,
        "predicted_error_um": predicted_um,  # worst pin's CRB (1 sigma), angles free: per selection
        "largest_feasible_k": occ.max_count(usable, separation, limit=int(360 // min_separation_deg) + 1),
        "problem": problem,
        "elapsed_ms": plan.elapsed_ms,
    }
    return payload, plan


# --------------------------------------------------------------------------- pictures

def _figure_png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def polar_plot_png(component: ComponentSpec, plan: OcclusionPlan, chosen_deg, title: str) -> bytes:
    """Polar plot: commanded angle around (drawn where the camera sits relative to the part),
    occluded / free / usable arcs on the camera circle, the layout inside, the chosen angles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6.4, 6.8))
    ax = fig.add_subplot(projection="polar")
    # commanded angle theta puts the camera at (Lz sin t, -Lz cos t) of the part: 0 at the bottom
    ax.set_theta_zero_location("S")
    ax.set_theta_direction(1)
    ring = np.linspace(0, 2 * np.pi, 721)
    ax.plot(ring, np.full_like(ring, 1.0), color="#d62728", lw=6, solid_capstyle="butt", label="occluded")
    for label, ivs, colour, lw in (("free", plan.free_deg, "#98df8a", 6), ("usable (belt shrunk)", plan.usable_deg,
                                                                            "#2ca02c", 10)):
        for i, (a, b) in enumerate(np.deg2rad(ivs)):
            t = np.linspace(a, b, max(2, int(np.degrees(b - a) * 4)))
            ax.plot(t, np.full_like(t, 1.0), color=colour, lw=lw, solid_capstyle="butt", label=label if i == 0 else None)
    for i, a in enumerate(np.deg2rad(np.asarray(chosen_deg, float))):
        ax.plot([a, a], [0.72, 1.12], color="#1f77b4", lw=1.2, label="chosen" if i == 0 else None)
    # layout at scale inside the ring: a pin at (x, z) is seen from the camera side at angle
    # atan2(x, -z) in the same convention, radius scaled so the farthest pin sits at 0.6
    xz = component.layout_xz_mm
    r = np.hypot(xz[:, 0], xz[:, 1])
    scale = 0.6 / max(r.max() + component.diameters_mm.max(), 1e-9)
    ax.scatter(np.arctan2(xz[:, 0], -xz[:, 1]), r * scale, s=(component.diameters_mm * scale * 180) ** 2 + 4,
               color="black", label="pins (to scale)")
    ax.set_rmax(1.2)
    ax.set_rticks([])
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.12, -0.14), fontsize=7, ncol=3)
    data = _figure_png(fig)
    plt.close(fig)
    return data


def contact_sheet_png(images, angles_deg, predicted_free, observed_free, title: str) -> bytes:
    """Tiles of renders, each labelled with its angle and both verdicts (red when they differ)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(images)
    cols = 4
    rows = max(1, int(np.ceil(n / cols)))
    h, w = images[0].shape
    fig, axes = plt.subplots(rows, cols, figsize=(cols * 3.2, rows * 3.2 * h / w + 0.8), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, img, a, p, o in zip(axes.ravel(), images, angles_deg, predicted_free, observed_free):
        ax.imshow(np.clip(img, 0, 1), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        verdict = lambda free: "free" if free else "touch"  # noqa: E731
        ax.set_title(f"{a:.1f} deg  pred {verdict(p)} / obs {verdict(o)}", fontsize=7,
                     color="black" if p == o else "#d62728")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    data = _figure_png(fig)
    plt.close(fig)
    return data


# --------------------------------------------------------------------------- check against renders

def _sheet_subset(angles, predicted, observed, distance, count=SHEET_TILES) -> np.ndarray:
    """Indices for the contact sheet: every disagreement first, then the nearest angle on each
    side of each predicted boundary, then evenly spread angles, at most ``count``."""
    pick = list(np.flatnonzero(predicted != observed))
    near = np.argsort(distance)
    pick += [i for i in near if i not in pick][: max(0, count // 2 - len(pick))]
    spread = np.linspace(0, len(angles) - 1, count).round().astype(int)
    pick += [i for i in spread if i not in pick]
    return np.array(sorted(pick[:count]))


def render_check(component: ComponentSpec, rig: RigSpec, out_dir: Path, *, step_deg: float, spp: int,
                 usable_deg: np.ndarray) -> dict:
    """Render the part (nominal grip) every ``step_deg``, detect touching silhouettes in each image
    alone, and compare with the exact prediction for that same pose (no grip error, margin 0)."""
    try:
        from .render_mitsuba import render_silhouettes
    except ImportError as exc:
        raise _usage_error(f"--check needs the Mitsuba renderer (rig.render_mitsuba): {exc}") from None
    import cv2

    if not 0 < step_deg <= 90:
        raise _usage_error(f"--step-deg must be in (0, 90], got {step_deg:g}")
    angles = np.arange(0.0, 360.0 - 1e-9, step_deg)
    lz = rig.camera.distance_to_axis_mm
    nominal = occ.exact_free_intervals(component.layout_xz_mm, component.diameters_mm, lz, focal_length_px(rig),
                                       occ.GripBounds(0.0, 0.0), 0.0, "nominal")
    predicted_free = occ.in_intervals(np.deg2rad(angles), nominal)
    distance = np.rad2deg(occ.distance_to_boundary(np.deg2rad(angles), nominal))
    start = time.perf_counter()
    images = render_silhouettes(component, rig, angles, spp=spp, crop=True)
    render_s = time.perf_counter() - start
    n = len(component.pins)
    observed_free = np.array([not silhouettes_touch(img, n) for img in images])
    renders = out_dir / "renders"
    for a, img in zip(angles, images):
        ok, png = cv2.imencode(".png", np.round(np.clip(img, 0, 1) * 65535).astype(np.uint16))
        write_bytes_atomic(renders / f"view_{a:07.3f}.png", png.tobytes())
    disagree = predicted_free != observed_free
    far = disagree & (distance > FAR_DEG)
    planned = occ.in_intervals(np.deg2rad(angles), np.deg2rad(usable_deg))
    pick = _sheet_subset(angles, predicted_free, observed_free, distance)
    sheet = out_dir / "contact_sheet.png"
    write_bytes_atomic(sheet, contact_sheet_png(
        [images[i] for i in pick], angles[pick], predicted_free[pick], observed_free[pick],
        f"{component.name} on {rig.name}: renders at nominal grip, {spp} spp (red: verdicts differ)"))
    return {
        "dir": str(out_dir),
        "step_deg": step_deg,
        "spp": spp,
        "views": len(angles),
        "prediction": "exact test at the rendered pose (nominal grip, margin 0 px)",
        "predicted_free_intervals_deg": split_at_zero(np.rad2deg(nominal)),
        "agreement": {"agree": int((~disagree).sum()), "disagree": int(disagree.sum()),
                      "disagree_far": int(far.sum()), "far_deg": FAR_DEG},
        "confusion": {"predicted_free": {"observed_free": int((predicted_free & observed_free).sum()),
                                         "observed_touch": int((predicted_free & ~observed_free).sum())},
                      "predicted_touch": {"observed_free": int((~predicted_free & observed_free).sum()),
                                          "observed_touch": int((~predicted_free & ~observed_free).sum())}},
        "disagreements": [{"angle_deg": float(angles[i]), "predicted": "free" if predicted_free[i] else "touch",
                           "observed": "free" if observed_free[i] else "touch",
                           "distance_to_boundary_deg": float(distance[i])} for i in np.flatnonzero(disagree)],
        "planned_views_swept": int(planned.sum()),
        "planned_views_observed_touching": int((planned & ~observed_free).sum()),
        "contact_sheet": str(sheet),
        "contact_sheet_angles_deg": angles[pick].tolist(),
        "render_s": render_s,
    }


# --------------------------------------------------------------------------- command

def format_occlusion(payload: dict) -> str:
    fmt = lambda ivs: ", ".join(f"{a:.2f}-{b:.2f}" for a, b in ivs) or "none"  # noqa: E731
    lines = [f"{payload['component']} on {payload['rig']}: {payload['method']} test, grip {payload['grip']} "
             f"(+-{payload['grip_bounds']['offset_mm']:g} mm, +-{payload['grip_bounds']['rotation_deg']:g} deg), "
             f"margin {payload['margin_px']:g} px, belt +-{payload['belt_error_deg']:g} deg",
             f"  free (deg):   {fmt(payload['free_intervals_unshrunk_deg'])}",
             f"  usable (deg): {fmt(payload['free_intervals_deg'])}   [{payload['elapsed_ms']:.1f} ms]"]
    for name, c in payload["constructions"].items():
        lines.append(f"  {name}: {fmt(c['intervals_deg'])}   [{c['elapsed_ms']:.1f} ms]")
    if payload["problem"]:
        lines.append(f"  {payload['problem']}")
    else:
        bound = ", ".join(f"{name} {v:.2f} um" for name, v in payload["predicted_error_um"].items())
        lines.append(f"  chosen ({payload['k']}, {payload['selection']}; worst pin's CRB {bound}): "
                     + ", ".join(f"{a:.2f}" for a in payload["chosen_angles_deg"])
                     + f"   (largest feasible K at {payload['min_separation_deg']:g} deg apart: "
                       f"{payload['largest_feasible_k']})")
    check = payload.get("check")
    if check:
        a, c = check["agreement"], check["confusion"]
        lines.append(f"  check: {check['views']} renders every {check['step_deg']:g} deg at {check['spp']} spp: "
                     f"agree {a['agree']}, disagree {a['disagree']}, disagree farther than {a['far_deg']:g} deg "
                     f"from a boundary {a['disagree_far']}")
        lines.append(f"    predicted free:  observed free {c['predicted_free']['observed_free']}, "
                     f"touching {c['predicted_free']['observed_touch']}")
        lines.append(f"    predicted touch: observed free {c['predicted_touch']['observed_free']}, "
                     f"touching {c['predicted_touch']['observed_touch']}")
        for d in check["disagreements"]:
            lines.append(f"    {d['angle_deg']:7.2f} deg: predicted {d['predicted']}, observed {d['observed']}, "
                         f"{d['distance_to_boundary_deg']:.3f} deg from a boundary")
        lines.append(f"    planned (usable) angles swept {check['planned_views_swept']}, observed touching "
                     f"{check['planned_views_observed_touching']}")
    return "\n".join(lines)


def cmd_occlusion(args) -> int:
    component, rig = load_component(args.component), load_rig(args.rig)
    if args.check is not None:  # refuse bad render settings before the intervals are computed
        from .render_mitsuba import RenderSettings

        try:
            RenderSettings(spp=args.spp, sampler=rig.render.sampler).check()
        except ValueError as exc:
            raise _usage_error(f"--spp: {exc}") from None
        if not args.step_deg > 0:
            raise _usage_error(f"--step-deg must be positive, got {args.step_deg:g}")
    margin = args.margin_px if args.margin_px is not None else (0.0 if args.method == "tangent" else DEFAULT_MARGIN_PX)
    payload, plan = occlusion_payload(component, rig, k=args.k, method=args.method, grip=args.grip,
                                      margin_px=margin, min_separation_deg=args.min_separation_deg,
                                      selection=args.selection)
    if args.check is not None:
        payload["check"] = render_check(component, rig, Path(args.check), step_deg=args.step_deg, spp=args.spp,
                                        usable_deg=plan.usable_deg)
    print(format_occlusion(payload))
    if args.plot:
        title = (f"{component.name} on {rig.name}: {plan.method}, grip {plan.grip}, margin {plan.margin_px:g} px, "
                 f"belt {plan.belt_deg:g} deg")
        print(f"wrote {write_bytes_atomic(args.plot, polar_plot_png(component, plan, payload['chosen_angles_deg'], title))}")
    if args.check is not None:
        print(f"wrote {payload['check']['contact_sheet']}")
    print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def add_commands(sub) -> None:
    """Register ``rig occlusion`` on the CLI's subparsers."""
    p = sub.add_parser("occlusion", help="occlusion-free shooting intervals and angles (paper 001, section 1)",
                       description="Free shooting intervals of a part on a rig (every grip pose within the rig's "
                                   "bounds, shrunk by the belt error), K shooting angles spread evenly inside them, "
                                   "a polar plot, and with --check the prediction checked against renders.")
    add_spec_arguments(p)
    p.add_argument("--json", type=Path, required=True, help="write the result as JSON here")
    p.add_argument("--plot", type=Path, default=None, help="write the polar plot PNG here")
    p.add_argument("--check", type=Path, default=None, metavar="DIR",
                   help="render a sweep of angles into DIR and check the prediction against the images")
    p.add_argument("--k", type=int, default=8, help="number of shooting angles (default 8)")
    p.add_argument("--selection", choices=SELECTIONS, default="even",
                   help="even: spread as evenly as the intervals allow (default); crb: then moved inside the "
                        "intervals to lower the worst pin's Cramer-Rao bound")
    p.add_argument("--method", choices=METHODS, default="exact", help="exact (default) or tangent (the paper's)")
    p.add_argument("--grip", choices=GRIP_SCHEMES, default="box",
                   help="grip poses: box (every pose within the bounds, default), paper (its six extremes), nominal")
    p.add_argument("--margin-px", type=float, default=None,
                   help=f"least gap between silhouettes, px (default {DEFAULT_MARGIN_PX:g}; tangent has none)")
    p.add_argument("--min-separation-deg", type=float, default=DEFAULT_MIN_SEPARATION_DEG,
                   help=f"least gap between chosen angles, deg (default {DEFAULT_MIN_SEPARATION_DEG:g})")
    p.add_argument("--step-deg", type=float, default=1.0, help="sweep step of --check, deg (default 1)")
    p.add_argument("--spp", type=int, default=16, help="samples per pixel of the --check renders (default 16)")
    p.set_defaults(func=cmd_occlusion)
