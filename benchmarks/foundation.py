"""Benchmark of the foundation issue's targets (analytic mode, default rig) and the DP15 pipeline's time.

    python benchmarks/foundation.py [--trials 2000] [--json outputs/bench-foundation.json]
    python benchmarks/foundation.py --timings-only [--dp15 DIR]
    python benchmarks/foundation.py --compare main [--repeats 5] [--dp15 DIR]
    python benchmarks/foundation.py --profile [--dp15 DIR]

Prints max_error_mm per part, amplitude and estimator, checks each target and reports met/missed,
then the DP15 pipeline per part (rendered images; median over the trials, image reading
excluded): the envelope with commanded and with fitted angles and its stages, and the joint and
MAP pose methods (features + fit); and the 8 pins x 8 views solve times.  ``--dp15 DIR`` times a
rendered DP15 set (``rig render --component dp15``); without it a small one (``--dp15-trials``,
``--spp``) is rendered into a temporary folder first.  ``--compare REV`` times only these, on
this checkout and on git revision REV alternately, on the same images (benchmarks/compare.py).
``--profile`` prints the CPU time per part of each pipeline stage (envelope, fitted angles).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from compare import add_compare_args, child_argv, compare, write_timings

from rig.core import load_component, load_rig, software_versions, write_json_atomic
from rig.data import read_png
from rig.evaluate import ESTIMATORS, envelope_trial, estimate_trial, layout_of, open_dataset, run_estimator
from rig.harness import run_cell
from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

AMPLITUDES = (0.05, 0.1, 0.2, 0.3, 0.5)


def render_dp15(folder: Path, trials: int, spp: int) -> Path:
    """A small rendered DP15 set (paper angles) for the pipeline timings."""
    subprocess.run(
        [str(Path(sys.executable).parent / "rig"), "render", "--component", "dp15", "--trials", str(trials)]
        + ["--spp", str(spp), "--out", str(folder)],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return folder


def pipeline_timings(folder: Path, passes: int = 3) -> dict[str, float]:
    """The DP15 pipeline per part on a rendered set, s: medians over ``passes`` x trials, after one
    warm-up trial.  ``per part`` is the records' own wall time (image reading excluded) and its
    stages; ``CPU per part`` the process's CPU time of the same call, which a loaded machine's
    waits for a core do not inflate."""
    manifest, calibration, component, rig, model = open_dataset(folder)
    scenario, layout = Scenario.from_specs(component, rig), layout_of(component)
    parts = [[read_png(folder / name) for name in v["files"]] for v in manifest["views"]]
    envelope_trial(parts[0], manifest, calibration, model, scenario, layout, "exact", "fitted")  # warm-up
    times: dict[str, list[float]] = {}

    def add(name: str, ms: float) -> None:
        times.setdefault(name, []).append(ms)

    for _ in range(passes):
        for images in parts:
            for angles in ("commanded", "fitted"):
                cpu = time.process_time()
                rec = envelope_trial(images, manifest, calibration, model, scenario, layout, "exact", angles)
                add(f"dp15 envelope {angles}: CPU per part", (time.process_time() - cpu) * 1e3)
                add(f"dp15 envelope {angles}: per part", rec["total_ms"])
                add(f"dp15 envelope {angles}: edges", rec["edges_ms_per_image"] * len(images))
                add(f"dp15 envelope {angles}: envelope", rec["envelope_ms"])
                if angles == "fitted":
                    add("dp15 envelope fitted: joint fit", rec["fit_ms"])
            for method in ("joint", "map"):
                cpu = time.process_time()
                rec = estimate_trial(images, method, manifest, calibration, model, scenario)
                add(f"dp15 {method}: CPU per part", (time.process_time() - cpu) * 1e3)
                add(f"dp15 {method}: per part", rec["features_ms"] + rec["fit_ms"])
    return {name: float(np.median(v)) * 1e-3 for name, v in sorted(times.items())}


# the stages --profile times, by module: the pipeline functions one DP15 part runs through (a
# name a module lacks, as at an older revision, is left out)
PROFILED = {
    "rig.evaluate._envelope": ("view_features", "fit_trial", "estimate_envelope"),
    "pipeline.features": (
        "_components",
        "_common_shift",
        "_tip_features",
        "edges_on_line_L",
        "profile_edges",
        "sample_line",
        "linear_sum_assignment",
    ),
    "rig.evaluate._estimate": ("normalise", "rows_of_interest", "extract_view"),
    "pipeline.envelope": (
        "view_wedges",
        "exact_regions",
        "_clip",
        "coarse_pose",
        "assign_regions",
        "chebyshev_centres",
        "circle_fit_to_rays",
    ),
}


def stage_profile(folder: Path, passes: int = 3) -> dict[str, float]:
    """CPU ms per part of each stage of the envelope with fitted angles, by wrapping the functions
    of :data:`PROFILED` where they are called from (nested stages overlap: ``profile_edges`` runs
    inside ``_tip_features`` and ``edges_on_line_L``, everything inside ``view_features``,
    ``fit_trial`` or ``estimate_envelope``); ``whole part`` is the call itself."""
    import importlib  # deferred: only --profile patches modules

    manifest, calibration, component, rig, model = open_dataset(folder)
    scenario, layout = Scenario.from_specs(component, rig), layout_of(component)
    parts = [[read_png(folder / name) for name in v["files"]] for v in manifest["views"]]
    total: dict[str, float] = {}

    def timed(name, fn):
        def call(*args, **kwargs):
            start = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                total[name] = total.get(name, 0.0) + time.process_time() - start

        return call

    for module_name, names in PROFILED.items():
        module = importlib.import_module(module_name)
        for name in names:
            if hasattr(module, name):
                setattr(module, name, timed(name, getattr(module, name)))
    run = timed("whole part", envelope_trial)
    run(parts[0], manifest, calibration, model, scenario, layout, "exact", "fitted")  # warm-up
    total.clear()
    for _ in range(passes):
        for images in parts:
            run(images, manifest, calibration, model, scenario, layout, "exact", "fitted")
    return {k: v * 1e3 / (passes * len(parts)) for k, v in sorted(total.items(), key=lambda kv: -kv[1])}


def solve_timings(trials: int, seed: int, rig_name: str) -> dict[str, float]:
    """Median solve time per estimator, 8 pins x 8 views, s, as ``rig bench`` measures it (runout
    modelled, one warm-up solve, the simulation not timed)."""
    rig = load_rig(rig_name)
    scenario = Scenario.from_specs(load_component("table1-8pin"), rig)
    calibration = rig_calibration(rig)
    parts = [simulate_trial(scenario, trial_rng(seed, t)) for t in range(trials)]
    out = {}
    for name in ESTIMATORS:
        times = []
        for part in parts[:1] + parts:
            start = time.perf_counter()
            run_estimator(name, scenario, part.observations_uv, part.commanded_rad, calibration, model_runout=True)
            times.append(time.perf_counter() - start)
        out[f"8x8 solve {name}"] = float(np.median(times[1:]))
    return out


def timings(args, folder: Path) -> dict[str, float]:
    out = pipeline_timings(folder)
    out.update(solve_timings(args.solve_trials, args.seed, args.rig))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rig", default="default")
    ap.add_argument("--json", default=None)
    ap.add_argument("--dp15", type=Path, default=None, help="rendered DP15 set to time the pipeline on")
    ap.add_argument("--dp15-trials", type=int, default=3, help="trials of the DP15 set rendered without --dp15")
    ap.add_argument("--spp", type=int, default=16, help="samples per pixel of that set")
    ap.add_argument("--solve-trials", type=int, default=200, help="solves timed per estimator, 8 pins x 8 views")
    ap.add_argument("--timings-only", action="store_true", help="only the DP15 pipeline and solve timings")
    ap.add_argument("--profile", action="store_true", help="CPU ms per part of each DP15 pipeline stage, only")
    add_compare_args(ap)
    args = ap.parse_args()
    tmp = None
    if args.dp15 is None:
        tmp = Path(tempfile.mkdtemp(prefix="rig-bench-dp15-"))
        args.dp15 = render_dp15(tmp / "dp15", args.dp15_trials, args.spp)
    try:
        if args.compare:
            argv = [a for a in child_argv(sys.argv[1:]) if a != "--timings-only"]
            if tmp is not None:  # both sides time the same images
                argv += ["--dp15", str(args.dp15)]
            return compare(__file__, [*argv, "--timings-only"], args.compare, args.repeats)
        if args.profile:
            for name, ms in stage_profile(args.dp15).items():
                print(f"{name:24s} {ms:7.2f} CPU ms per part")
            return 0
        if args.timings_only:
            measured = timings(args, args.dp15)
            write_timings(args.timings_out, measured)
            for name, sec in measured.items():
                print(f"{name}: {sec * 1e3:.3f} ms")
            return 0
        return accuracy(args)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def accuracy(args) -> int:
    rig = load_rig(args.rig)
    cells = {}
    checks = []
    for n_pins in range(2, 9):
        component = load_component(f"table1-{n_pins}pin")
        names = [p.name for p in component.pins]
        estimators = ESTIMATORS if n_pins in (2, 4, 8) else ("noniterative", "iterative")
        for amp in AMPLITUDES:
            scenario = Scenario.from_specs(component, rig, angle_error_deg=amp)
            row = {}
            for est in estimators:
                start = time.perf_counter()
                summary = run_cell(scenario, est, args.trials, args.seed).summary(names)
                summary["cell_s"] = time.perf_counter() - start
                row[est] = summary
                cells[f"{n_pins}pin/{amp}/{est}"] = summary
            text = "  ".join(f"{e} {row[e]['max_error_mm'] * 1e3:7.2f}" for e in estimators)
            print(f"{n_pins} pins  A={amp:<4}  {text}   (um)", flush=True)
            it = row["iterative"]["max_error_mm"]
            checks.append((f"iterative <= 0.018 mm, {n_pins} pins, {amp} deg", it <= 0.018, f"{it:.4f}"))
            if "map" in row:
                best = min(row["noniterative"]["max_error_mm"], it)
                m = row["map"]["max_error_mm"]
                checks.append(
                    (
                        f"map <= 1.05 x min(noniterative, iterative), {n_pins} pins, {amp} deg",
                        m <= 1.05 * best,
                        f"{m:.4f} vs {best:.4f} (ratio {m / best:.3f})",
                    )
                )
            if amp == 0.5 and "joint" in row:
                j = row["joint"]["max_error_mm"]
                checks.append(
                    (
                        f"joint within 5 % of iterative at 0.5 deg, {n_pins} pins",
                        abs(j - it) <= 0.05 * it,
                        f"{j:.4f} vs {it:.4f} ({(j / it - 1) * 100:+.1f} %)",
                    )
                )
        non = [cells[f"{n_pins}pin/{a}/noniterative"]["max_error_mm"] for a in AMPLITUDES]
        slope = np.polyfit(AMPLITUDES, non, 1)
        checks.append(
            (
                f"noniterative grows with the amplitude, {n_pins} pins",
                bool(np.all(np.diff(non) > 0)),
                f"{', '.join(f'{v:.4f}' for v in non)} mm; slope {slope[0]:.4f} mm/deg, intercept {slope[1]:.4f} mm",
            )
        )
    timing = {}
    for est in ESTIMATORS:
        timing[est] = cells[f"8pin/0.5/{est}"]["ms_per_solve"]
    checks.append(("iterative M=10 8x8 median <= 3 ms", timing["iterative"] <= 3.0, f"{timing['iterative']:.3f} ms"))
    checks.append(("joint 8x8 median <= 1 ms", timing["joint"] <= 1.0, f"{timing['joint']:.3f} ms"))
    checks.append(("map 8x8 median <= 1 ms", timing["map"] <= 1.0, f"{timing['map']:.3f} ms"))
    slowest = max(cells.values(), key=lambda c: c["cell_s"])
    checks.append(
        (
            f"one {args.trials}-trial cell <= 10 s (slowest cell)",
            slowest["cell_s"] <= 10.0,
            f"{slowest['cell_s']:.2f} s",
        )
    )
    measured = timings(args, args.dp15)
    print()
    for name, sec in measured.items():
        print(f"{name}: {sec * 1e3:.3f} ms")
    print()
    for name, ok, value in checks:
        print(f"{'met   ' if ok else 'MISSED'}  {name}: {value}")
    if args.json:
        write_json_atomic(
            args.json,
            {
                "trials": args.trials,
                "seed": args.seed,
                "cells": cells,
                "ms_per_solve_8x8": timing,
                "timings_ms": {k: v * 1e3 for k, v in measured.items()},
                "checks": [{"target": n, "met": ok, "value": v} for n, ok, v in checks],
                "software": software_versions(),
            },
        )
        print(f"wrote {args.json}")
    return 0 if all(ok for _, ok, _ in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
