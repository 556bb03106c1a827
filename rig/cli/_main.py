"""The ``rig`` command line.  Each subcommand is a thin layer over the library."""

from __future__ import annotations

import argparse
import logging
import platform
import signal
import sys

import numpy as np

from rig import __version__
from rig.core import (
    SCENES_DIR,
    FolderOccupiedError,
    ImageSpec,
    Interrupted,
    RigError,
    ShaftSpec,
    StderrOfTheMoment,
    UsageError,
    announce_stop,
    check_value,
    end_child_processes,
    exit_code,
    leave,
    software_versions,
    stop_handlers,
    work_done,
    write_json_atomic,
)
from rig.evaluate import ESTIMATORS
from rig.harness import simulate_payload
from rig.render import ensure_libllvm, mitsuba_variants

from . import _budget as cli_budget
from . import _envelope as cli_envelope
from . import _estimate as cli_estimate
from . import _experiment as cli_experiment
from . import _import as cli_import
from . import _occlusion as cli_occlusion
from . import _part as cli_part
from . import _regress as cli_regress
from . import _render as cli_render
from . import _report as cli_report
from . import _sweep as cli_sweep
from ._common import EXIT_USAGE, add_spec_arguments, path_arg, refuse_dataset_outputs, require_count, require_seed

__all__ = ["format_simulation", "cmd_simulate", "cmd_demo", "cmd_info", "build_parser", "stop_line", "main"]


def format_simulation(payload: dict) -> str:
    """The payload of ``rig simulate`` as it prints it: the cell, per pin the error figures, the statistic."""
    est = payload["estimator"] + (f" (M={payload['outer_iterations']})" if payload["outer_iterations"] else "")
    lines = [
        f"{payload['component']} on {payload['rig']}: {est}, {payload['trials']} trials, "
        f"{payload['views']} views, angle error {payload['angle_error_deg']:g} deg "
        f"({payload['angle_error_model']}), seed {payload['seed']}",
        f"  {'pin':<5}{'mean x':>9}{'std x':>9}{'mean z':>9}{'std z':>9}{'|m|+3s x':>10}{'|m|+3s z':>10}  (um)",
    ]
    for pin in payload["per_pin"]:
        m, s, b = (np.asarray(pin[k]) * 1e3 for k in ("mean_mm", "std_mm", "bound_mm"))
        lines.append(f"  {pin['pin']:<5}{m[0]:9.2f}{s[0]:9.2f}{m[2]:9.2f}{s[2]:9.2f}{b[0]:10.2f}{b[2]:10.2f}")
    lines.append(
        f"  max_error_mm {payload['max_error_mm']:.4f}   max_error_y_mm {payload['max_error_y_mm']:.4f}   "
        f"ms_per_solve {payload['ms_per_solve']:.3f}   converged {payload['converged_fraction']:.0%}"
    )
    return "\n".join(lines)


def cmd_simulate(args) -> int:
    if args.outer_iterations is not None and args.estimator != "iterative":
        raise UsageError(f"--outer-iterations applies only to --estimator iterative, not {args.estimator}")
    require_count("--trials", args.trials, 2)
    require_seed(args.seed)
    refuse_dataset_outputs(args.json)
    if args.outer_iterations is not None:
        require_count("--outer-iterations", args.outer_iterations, 1, 1000, "the fit settles in a few outer iterations")
    if args.views is not None:
        require_count("--views", args.views, 2, 360, "more than one view a degree adds nothing")
    for flag, model, field, value in (
        ("--angle-error-deg", ShaftSpec, "amplitude_deg", args.angle_error_deg),
        ("--noise-um", ImageSpec, "noise_um", args.noise_um),
        ("--resolution-px", ImageSpec, "quantisation_px", args.resolution_px),
    ):
        if value is not None:  # the spec field's own bounds, named by the flag
            check_value(model, field, value, flag)
    payload = simulate_payload(
        args.component,
        args.rig,
        args.estimator,
        args.trials,
        args.seed,
        angle_error_deg=args.angle_error_deg,
        outer_iterations=10 if args.outer_iterations is None else args.outer_iterations,
        views=args.views,
        noise_um=args.noise_um,
        resolution_px=args.resolution_px,
    )
    print(format_simulation(payload))
    if args.json:
        print(f"wrote {write_json_atomic(args.json, payload)}")
    return 0


def cmd_demo(args) -> int:
    require_count("--trials", args.trials, 2)
    require_seed(args.seed)
    refuse_dataset_outputs(args.json)
    check_value(ShaftSpec, "amplitude_deg", args.angle_error_deg, "--angle-error-deg")
    rows = []
    print(
        f"analytic mode, rig {args.rig}, angle error {args.angle_error_deg:g} deg, {args.trials} trials per cell, "
        f"seed {args.seed}; max_error = max over pins and x, z of |mean| + 3 std"
    )
    for component in ("table1-2pin", "table1-8pin"):
        for estimator in ESTIMATORS:
            p = simulate_payload(
                component, args.rig, estimator, args.trials, args.seed, angle_error_deg=args.angle_error_deg
            )
            rows.append(p)
            print(
                f"  {component:<12} {estimator:<13} max_error {p['max_error_mm'] * 1e3:7.2f} um   "
                f"y {p['max_error_y_mm'] * 1e3:6.2f} um   {p['ms_per_solve']:6.3f} ms/solve",
                flush=True,
            )
    if args.json:
        print(f"wrote {write_json_atomic(args.json, {'cells': rows})}")
    return 0


def cmd_info(args) -> int:
    print(f"rig {__version__}, Python {platform.python_version()} on {platform.machine()}")
    for name, version in software_versions().items():
        if name not in ("rig", "python"):
            print(f"  {name:<8} {version}")
    llvm = ensure_libllvm(verbose=False)
    print(f"  libLLVM  {llvm or 'none >= 16 found'}")
    print(f"  mitsuba variants: {', '.join(mitsuba_variants())}")

    for kind in ("components", "rigs"):
        names = sorted(p.stem for p in (SCENES_DIR / kind).glob("*.toml"))
        print(f"  {kind}: {', '.join(names)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rig", description="Validation rig for rotational-vision pin localisation.")
    parser.add_argument("--version", action="version", version=f"rig {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "simulate",
        help="the paper's Monte-Carlo study in analytic mode (no rendering)",
        description="Analytic Monte-Carlo of one cell: project the true tips in closed form, add the "
        "paper's image errors, run an estimator on every trial and report the error statistic.",
    )
    add_spec_arguments(p, "table1-4pin")
    p.add_argument("--trials", type=int, default=2000, help="Monte-Carlo trials (default 2000)")
    p.add_argument(
        "--angle-error-deg", type=float, default=None, help="shaft angle error amplitude A, deg (default: the rig's)"
    )
    p.add_argument("--estimator", default="iterative", help="noniterative, iterative, joint or map (default iterative)")
    p.add_argument(
        "--outer-iterations",
        type=int,
        default=None,
        help="M of the iterative fit (default 10; 1 = non-iterative); only with --estimator iterative",
    )
    p.add_argument(
        "--views", type=int, default=None, help="K views spread evenly over the circle (default: the rig's angles)"
    )
    p.add_argument(
        "--noise-um", type=float, default=None, help="image noise amplitude at the sensor, um (default: the rig's)"
    )
    p.add_argument("--resolution-px", type=float, default=None, help="edge quantisation, px (default: the rig's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the run (default 0)")
    p.add_argument("--json", type=path_arg, default=None, help="write the result as JSON here")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("demo", help="compare the four estimators on the 2- and 8-pin parts (analytic mode)")
    add_spec_arguments(p, rig_only=True)
    p.add_argument("--trials", type=int, default=2000)
    p.add_argument("--angle-error-deg", type=float, default=0.5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=path_arg, default=None)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("info", help="versions, the libLLVM drjit will use, Mitsuba variants and the known specs")
    p.set_defaults(func=cmd_info)

    cli_render.add_commands(sub)
    cli_occlusion.add_commands(sub)
    cli_experiment.add_commands(sub)
    cli_estimate.add_commands(sub)

    cli_envelope.add_commands(sub)
    cli_sweep.add_commands(sub)
    cli_budget.add_commands(sub)
    cli_report.add_commands(sub)
    cli_regress.add_commands(sub)
    cli_part.add_commands(sub)
    cli_import.add_commands(sub)
    return parser


def _log_to_stderr() -> None:
    """The library's diagnostics (logger ``rig``) as ``rig: MESSAGE`` lines on the stderr of the moment."""
    logger = logging.getLogger("rig")
    if not any(isinstance(getattr(h, "stream", None), StderrOfTheMoment) for h in logger.handlers):
        handler = logging.StreamHandler(StderrOfTheMoment())
        handler.setFormatter(logging.Formatter("rig: %(message)s"))
        logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False


# the flag that resolves a fault, added to the library's description of it
_FLAG_HINTS = {FolderOccupiedError: " (--force replaces it, removing only the rig's own files)"}

# what a rerun of a command that a signal stopped does (the others keep nothing partial)
_RESUMES = {
    "render": "finished views are kept",
    "validate": "finished views and the estimate's checkpointed trials are kept",
    "estimate": "checkpointed trials are kept",
    "sweep": "finished trials are kept",
}


def stop_line(command: str, signum: int) -> str:
    """The one line of a run that a signal stopped: what was done, and what a rerun does.

    Examples
    --------
    >>> import signal
    >>> from rig.cli._main import stop_line
    >>> stop_line("sweep", signal.SIGTERM)
    'rig: stopped by SIGTERM; run the same command again to resume (finished trials are kept)'
    >>> stop_line("regress", signal.SIGINT)
    'rig: stopped by SIGINT; it keeps nothing partial: run the same command again to start over'
    """
    done = work_done()
    head = f"rig: stopped by {signal.Signals(signum).name}" + (f" (done: {done})" if done else "")
    if command in _RESUMES:
        return f"{head}; run the same command again to resume ({_RESUMES[command]})"
    return f"{head}; it keeps nothing partial: run the same command again to start over"


def main(argv: list[str] | None = None) -> int:
    """The ``rig`` command: run one subcommand; a :class:`rig.core.RigError` is one line, exit 2.

    SIGINT and SIGTERM stop it within :data:`rig.core.STOP_GRACE_S` s (:func:`rig.core.stop_handlers`):
    one line (:func:`stop_line`), the worker processes it started ended, exit 130 or 143.  As
    the process's own command (``argv`` None) it then leaves at once (:func:`rig.core.leave`), so that no
    library's exit hook can delay the stop.
    """
    _log_to_stderr()
    parser = build_parser()
    args = parser.parse_args(argv)
    with stop_handlers(lambda signum: stop_line(args.command, signum)):
        try:
            return args.func(args)
        except RigError as exc:
            print(f"rig: error: {exc}{_FLAG_HINTS.get(type(exc), '')}", file=sys.stderr)
            return EXIT_USAGE
        except Interrupted as exc:
            announce_stop(exc.signum)
            end_child_processes()
            if argv is not None:
                return exit_code(exc.signum)
            leave(exit_code(exc.signum))
