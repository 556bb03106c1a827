"""``rig render``, ``rig check-render`` and ``rig mesh``: thin layers over :func:`rig.render.render_dataset`,
:func:`rig.harness.check_render` and :func:`rig.sim.component_meshes`."""

from __future__ import annotations

import argparse

from rig.core import (
    RenderSpec,
    UsageError,
    check_fits,
    check_value,
    load_component,
    load_rig,
    software_versions,
    write_json_atomic,
)
from rig.data import refuse_dataset_file
from rig.harness import SHINY_ROUGHNESS, check_render, check_shiny
from rig.render import SAMPLINGS, render_dataset
from rig.sim import commanded_angles, component_meshes, export_ply

from ._common import add_spec_arguments, path_arg, refuse_dataset_outputs, require_count, require_seed
from ._regress import write_baseline

__all__ = ["cmd_render", "cmd_check_render", "cmd_mesh", "add_commands"]


def cmd_render(args) -> int:
    require_count("--trials", args.trials, 1)
    require_seed(args.seed)
    if args.spp is not None:
        check_value(RenderSpec, "spp", args.spp, "--spp")
    component = load_component(args.component)
    rig = load_rig(args.rig)
    check_fits(component, rig)
    angles = commanded_angles(args.angles, component, rig)
    refuse_dataset_file(args.baseline, args.out)
    refuse_dataset_outputs(args.baseline)
    run = render_dataset(
        component,
        rig,
        args.out,
        trials=args.trials,
        commanded_deg=angles,
        seed=args.seed,
        spp=args.spp,
        sampling=args.sampling,
        crop=args.crop,
        exr=args.exr,
        variant=args.variant,
        software=software_versions(),
        force=args.force,
    )
    # (the views a killed run of the same dataset finished are verified, not rendered again)
    print(
        f"wrote {run.manifest.parent} ({args.trials} trials x {len(angles)} views; rendered {run.rendered}, "
        f"{run.verified} already complete)"
    )
    if args.baseline is not None:  # the current pipeline's statistics on the finished set, for rig regress
        print(f"wrote {write_baseline(run.manifest.parent, args.baseline)} (baseline for rig regress)")
    return 0


def cmd_check_render(args) -> int:
    require_count("--rows", args.rows, 4, 1000, "the rows are measured around line L, a few dozen suffice")
    refuse_dataset_outputs(args.json)
    alphas = _roughness_alphas(args.finish, args.roughness)
    rig = load_rig(args.rig)
    if args.finish == "tin":
        return _check_shiny(args, rig, alphas)

    def report(r):
        s = r["setting"]
        print(
            f"  {s['method']:<6} {s['sampler']:<11} {s['rfilter']:<8} {s['sampling']:<8} spp {s['spp']:>4}   "
            f"bias L {r['bias_px'].get('left', float('nan')):+.5f}  R {r['bias_px'].get('right', float('nan')):+.5f} px"
            f"   std {r['std_px']:.5f} px   {r['edges']} edges   {r['rays'] / r['pixels']:.1f} rays/px"
            f"   {r['render_s']:.2f} s",
            flush=True,
        )

    payload = check_render(rig, rows=args.rows, variant=args.variant, progress=report)
    print(
        f"default {payload['default']}: max_abs_bias_px {payload['max_abs_bias_px']:.5f}, "
        f"std_px {payload['std_px']:.5f}; recommended {payload['recommended']}"
    )
    if args.json:
        print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def _roughness_alphas(finish: str, text: str | None) -> tuple[float, ...]:
    """The GGX alphas of ``--roughness`` (default :data:`rig.harness.SHINY_ROUGHNESS` with ``--finish tin``)."""
    if finish != "tin":
        if text is not None:
            raise UsageError("--roughness is the tin finish's: give it with --finish tin")
        return ()
    if text is None:
        return SHINY_ROUGHNESS
    alphas = []
    for item in text.split(","):
        try:
            alpha = float(item)
        except ValueError:
            raise UsageError(f"--roughness must be GGX alphas separated by commas (0.05,0.1), got {text!r}") from None
        if not 0 < alpha <= 1:  # also refuses nan
            raise UsageError(f"--roughness: each GGX alpha must be > 0 and <= 1 (1 is already matte), got {item}")
        alphas.append(alpha)
    return tuple(alphas)


def _check_shiny(args, rig, alphas) -> int:
    print(f"edge bias of tin leads vs the black-pin truth (inward = into the pin, px); {rig.render.spp} spp")

    def report(r):
        label = "black" if r["finish"] == "black" else f"tin alpha {r['roughness_alpha']:g}"
        lo, hi = r["inward_edge_range_px"]
        c_lo, c_hi = r["centre_shift_range_px"] or (float("nan"), float("nan"))
        print(
            f"  {label:<16} inward {r['inward_px']:+.4f} px   row spread {r['inward_std_px']:.4f} px   "
            f"edges {lo:+.4f} .. {hi:+.4f} px   centres {c_lo:+.4f} .. {c_hi:+.4f} px   {r['edges']} edges   "
            f"{r['render_s']:.2f} s",
            flush=True,
        )

    payload = check_shiny(rig, alphas, rows=args.rows, variant=args.variant, progress=report)
    if args.json:
        print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def cmd_mesh(args) -> int:
    refuse_dataset_outputs(args.out)
    component, rig = load_component(args.component), load_rig(args.rig)
    meshes = component_meshes(component, rig.grip.tip_y_mm)
    for path in export_ply(meshes, args.out):
        mesh = meshes[path.stem]
        print(f"wrote {path} ({len(mesh.faces)} faces, watertight {mesh.is_watertight})")
    return 0


def add_commands(sub) -> None:
    """Register ``render``, ``check-render`` and ``mesh`` on the ``rig`` parser's subparsers."""
    p = sub.add_parser(
        "mesh",
        help="write a part's meshes (pins with their tips, body) as PLY for inspection",
        description="The meshes the renderer uses, in the component frame (mm; tips at the rig's "
        "grip.tip_y_mm), one binary PLY per pin and one for the body.",
    )
    add_spec_arguments(p)
    p.add_argument("--out", type=path_arg, required=True, help="folder to write the PLY files into")
    p.set_defaults(func=cmd_mesh)

    p = sub.add_parser(
        "render",
        help="render a part's trials with Mitsuba into a regression image set",
        description="Render trials of a component on a rig (true shaft angles, runout, grip, tilt and "
        "sensor effects) into a dataset folder: manifest.json, truth.json and the images. "
        "An interrupted run resumes: completed views are verified by checksum, not redone.",
    )
    add_spec_arguments(p)
    p.add_argument("--trials", type=int, default=1, help="trials (default 1)")
    p.add_argument(
        "--angles",
        default="paper",
        help="paper (k*45 deg), auto (occlusion-free plan), auto-crb (the same, placed to lower the "
        "Cramer-Rao bound) or a list: 0,45,90",
    )
    p.add_argument("--out", type=path_arg, required=True, help="dataset folder (new, or one to resume)")
    p.add_argument("--seed", type=int, default=0, help="seed of the run (default 0)")
    p.add_argument("--spp", type=int, default=None, help="samples per pixel (default: the rig's [render] spp)")
    p.add_argument(
        "--sampling",
        choices=SAMPLINGS,
        default="adaptive",
        help="adaptive (default): the full spp only for pixels a silhouette may touch, the rest from a "
        "2-sample first pass; full: every pixel gets the full spp",
    )
    p.add_argument("--exr", action="store_true", help="also store the linear image of each view as EXR")
    p.add_argument(
        "--crop",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="render only the window around the tips and line L (default) or full frames",
    )
    p.add_argument("--variant", default=None, help="Mitsuba variant (default: cuda_ad_mono, llvm_ad_mono, scalar_rgb)")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace a different dataset in --out: removes only the rig's own files there "
        "(manifest, truth, listed images, estimates, score) and reports the rest",
    )
    p.add_argument(
        "--baseline",
        type=path_arg,
        default=None,
        help="after the render, run the pipeline on the set and write its baseline for rig regress here",
    )
    p.set_defaults(func=cmd_render)

    p = sub.add_parser(
        "check-render",
        help="rendered silhouette edges vs the analytic projection, per setting",
        description="Render pins at known positions and angles and compare each silhouette edge "
        "(area-sum estimator along rows) with the analytic tangent projection.",
    )
    add_spec_arguments(p, rig_only=True)
    p.add_argument("--rows", type=int, default=24, help="image rows around line L measured per view (default 24)")
    p.add_argument("--variant", default=None)
    p.add_argument(
        "--finish",
        choices=("black", "tin"),
        default="black",
        help="black (default): the render settings' table; tin: the edge bias of tin-plated leads "
        "vs the black-pin truth, per --roughness",
    )
    p.add_argument(
        "--roughness",
        default=None,
        help="GGX alphas of the tin, comma-separated (default 0.05,0.1,0.2,0.4; only with --finish tin)",
    )
    p.add_argument("--json", type=path_arg, default=None, help="write the measurement as JSON here")
    p.set_defaults(func=cmd_check_render)
