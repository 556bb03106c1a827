"""Benchmark of the foundation issue's targets (analytic mode, default rig).

    python benchmarks/foundation.py [--trials 2000] [--json outputs/bench-foundation.json]

Prints max_error_mm per part, amplitude and estimator, checks each target and reports met/missed.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from rig.core import load_component, load_rig, software_versions, write_json_atomic
from rig.evaluate import ESTIMATORS
from rig.harness import run_cell
from rig.sim import Scenario

AMPLITUDES = (0.05, 0.1, 0.2, 0.3, 0.5)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rig", default="default")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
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
                "checks": [{"target": n, "met": ok, "value": v} for n, ok, v in checks],
                "software": software_versions(),
            },
        )
        print(f"wrote {args.json}")
    return 0 if all(ok for _, ok, _ in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
