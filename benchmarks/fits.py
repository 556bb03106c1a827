"""Benchmark of the pose fits: single 8 x 8 solves against scipy and bare numpy, batched cells old vs new.

    python benchmarks/fits.py single [--trials 300]
    python benchmarks/fits.py cells --old /path/to/main-worktree [--trials 2000] [--repeats 3] [--paper-trials 200]
        [--timing-trials 5]

``single``: the default rig, the 8-pin part in its 8 views, ``--trials`` simulated parts.  Each part
is solved by every contender in turn (interleaved, so that a load change on a shared machine hits
them alike), each solve timed with ``time.perf_counter``; the medians over the parts are printed
with their ratios.  The contenders solve the same model on the same data from the same start:

* ``joint`` -- :func:`pipeline.pose.fit_joint`; ``scipy-lm joint`` -- ``scipy.optimize.least_squares(
  method="lm")`` on the same (u, v) residuals over the 3N tips and K - 1 view angles with the
  analytic Jacobian, started from the same triangulation; ``bare GN joint`` -- a plain numpy
  Gauss-Newton on the dense Jacobian (no checks, no step control, 30 iterations at most).
* ``map`` -- :func:`pipeline.pose.fit_map` with the rig's angle prior; ``scipy-lm map`` -- the same
  residuals plus the prior rows.
* ``noniterative`` -- :func:`pipeline.pose.fit_noniterative`; ``bare triangulation`` -- the linear
  solve of eq. 4 alone (normalised coordinates, rows, per-pin 3 x 3 normal equations).

``cells``: the tree under test (this one) and ``--old`` run in subprocesses (``PYTHONPATH`` set to
each tree), alternating old, new, old, new... for ``--repeats`` rounds: a ``--trials`` 8-pin cell
(:func:`rig.harness.run_cell`, simulation included) per estimator, and ``rig experiment paper-000
--reduced --trials PAPER_TRIALS --timing-trials TIMING_TRIALS --workers 1`` (its Table-2 timings are
single solves by design, so few of them keep the measurement on the batched cells).  The wall
times' medians and ratios are printed, and the cells' tip errors of old and new are compared
(largest difference, mm).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CELL_ESTIMATORS = ("noniterative", "iterative", "joint", "map")


def _scenario():
    from rig.core import load_component, load_rig
    from rig.sim import Scenario

    return Scenario.from_specs(load_component("table1-8pin"), load_rig("default"))


def _model(calibration, n_views, n_pins):
    """The joint fit's residual model and its analytic Jacobian, for scipy and the bare Gauss-Newton."""
    from pipeline.camera import shaft_rotation_matrix

    rot = calibration.rotation
    fx = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    lz = calibration.axis_distance_mm

    def unpack(x):
        angles = np.concatenate(([0.0], x[3 * n_pins :]))
        return x[: 3 * n_pins].reshape(n_pins, 3), angles

    def residuals(x, obs):
        tips, angles = unpack(x)
        p_c = (tips[None] @ np.swapaxes(shaft_rotation_matrix(angles), 1, 2) + [0.0, 0.0, lz]) @ rot.T
        u = cx + fx * p_c[..., 0] / p_c[..., 2]
        v = cy - fx * p_c[..., 1] / p_c[..., 2]
        return (obs - np.stack((u, v), -1)).reshape(-1)

    def jacobian(x, obs):
        tips, angles = unpack(x)
        mats = shaft_rotation_matrix(angles)
        q = tips[None] @ np.swapaxes(mats, 1, 2)
        p_c = (q + [0.0, 0.0, lz]) @ rot.T
        iz = 1.0 / p_c[..., 2]
        d_proj = np.zeros((n_views, n_pins, 2, 3))
        d_proj[..., 0, 0] = fx * iz
        d_proj[..., 0, 2] = -fx * p_c[..., 0] * iz**2
        d_proj[..., 1, 1] = -fx * iz
        d_proj[..., 1, 2] = fx * p_c[..., 1] * iz**2
        d_q = d_proj @ rot
        jac = np.zeros((n_views, n_pins, 2, 3 * n_pins + n_views - 1))
        pins = np.arange(n_pins)
        jac_tips = jac[..., : 3 * n_pins].reshape(n_views, n_pins, 2, n_pins, 3)
        jac_tips[:, pins, :, pins, :] = np.swapaxes(d_q @ mats[:, None], 0, 1)
        d_angle = np.einsum("kiam,kim->kia", d_q, np.stack((q[..., 2], np.zeros_like(iz), -q[..., 0]), -1))
        views = np.arange(1, n_views)
        jac[views, :, :, 3 * n_pins + views - 1] = d_angle[1:]
        return -jac.reshape(-1, jac.shape[-1])

    return residuals, jacobian


def _with_prior(residuals, jacobian, n_tip, weight, target):
    def res(x, obs):
        return np.concatenate((residuals(x, obs), weight * (target - x[n_tip:])))

    def jac(x, obs):
        return np.vstack((jacobian(x, obs), np.hstack((np.zeros((len(weight), n_tip)), -np.diag(weight)))))

    return res, jac


def _bare_gn(residuals, jacobian, x, obs, iterations=30, tol=1e-11):
    for _ in range(iterations):
        jac = jacobian(x, obs)
        step = np.linalg.solve(jac.T @ jac, -jac.T @ residuals(x, obs))
        x = x + step
        if np.max(np.abs(step)) < tol:
            break
    return x


def _bare_triangulation(calibration, obs, angles):
    from pipeline.camera import shaft_rotation_matrix

    rot = calibration.rotation
    fx = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    ab = np.stack(((obs[..., 0] - cx) / fx, -(obs[..., 1] - cy) / fx), -1)
    rows = rot[:2] - ab[..., None] * rot[2]
    rhs = -calibration.axis_distance_mm * rows[..., 2]
    turned = rows @ shaft_rotation_matrix(angles)[:, None]
    normal = np.einsum("kijm,kijn->imn", turned, turned)
    return np.linalg.solve(normal, np.einsum("kijm,kij->im", turned, rhs)[..., None])[..., 0]


def single(trials: int) -> dict:
    from scipy.optimize import least_squares

    from pipeline.pose import fit_joint, fit_map, fit_noniterative, triangulate
    from rig.sim import rig_calibration, simulate_trial, trial_rng

    scenario = _scenario()
    calibration = rig_calibration(scenario.rig)
    parts = [simulate_trial(scenario, trial_rng(0, t)) for t in range(trials)]
    n_views, n_pins = parts[0].observations_uv.shape[:2]
    n_tip = 3 * n_pins
    residuals, jacobian = _model(calibration, n_views, n_pins)
    prior = scenario.angle_prior()
    weight = prior.obs_sigma_px / prior.sigma_rad[1:]
    commanded = parts[0].commanded_rad - parts[0].commanded_rad[0]
    map_res, map_jac = _with_prior(residuals, jacobian, n_tip, weight, commanded[1:] + prior.mean_offset_rad[1:])

    def start(part):
        return np.concatenate((triangulate(calibration, part.observations_uv, commanded).ravel(), commanded[1:]))

    def scipy_lm(res, jac):
        return lambda part: least_squares(res, start(part), jac, method="lm", args=(part.observations_uv,)).x

    contenders = {
        "joint": lambda part: fit_joint(calibration, part.observations_uv, part.commanded_rad).tips_mm,
        "scipy-lm joint": scipy_lm(residuals, jacobian),
        "bare GN joint": lambda part: _bare_gn(residuals, jacobian, start(part), part.observations_uv),
        "map": lambda part: fit_map(calibration, part.observations_uv, part.commanded_rad, prior).tips_mm,
        "scipy-lm map": scipy_lm(map_res, map_jac),
        "noniterative": lambda part: fit_noniterative(calibration, part.observations_uv, part.commanded_rad).tips_mm,
        "bare triangulation": lambda part: _bare_triangulation(calibration, part.observations_uv, commanded),
    }
    times = {name: np.empty(trials) for name in contenders}
    answers = {name: [] for name in contenders}
    for solve in contenders.values():
        solve(parts[0])  # warm-up
    for t, part in enumerate(parts):
        for name, solve in contenders.items():
            tic = time.perf_counter()
            out = solve(part)
            times[name][t] = (time.perf_counter() - tic) * 1e3
            answers[name].append(np.asarray(out)[:n_tip].reshape(n_pins, 3))
    median = {name: float(np.median(t)) for name, t in times.items()}
    agree = {
        "joint vs scipy-lm joint": float(np.max(np.abs(np.array(answers["joint"]) - answers["scipy-lm joint"]))),
        "map vs scipy-lm map": float(np.max(np.abs(np.array(answers["map"]) - answers["scipy-lm map"]))),
        "joint vs bare GN joint": float(np.max(np.abs(np.array(answers["joint"]) - answers["bare GN joint"]))),
    }
    ratios = {
        "joint / scipy-lm joint": median["joint"] / median["scipy-lm joint"],
        "map / scipy-lm map": median["map"] / median["scipy-lm map"],
        "joint / bare GN joint": median["joint"] / median["bare GN joint"],
        "noniterative / bare triangulation": median["noniterative"] / median["bare triangulation"],
    }
    return {"trials": trials, "median_ms": median, "ratios": ratios, "tip_agreement_mm": agree}


def _cell_child(trials: int, out: str) -> None:
    """In a subprocess of one tree: time a cell per estimator, store the tip errors."""
    from rig.harness import run_cell

    scenario = _scenario()
    result, errors = {}, {}
    for name in CELL_ESTIMATORS:
        tic = time.perf_counter()
        cell = run_cell(scenario, name, trials, 0)
        result[name] = time.perf_counter() - tic
        errors[name] = cell.errors_mm
    np.savez(out, **errors)
    print(json.dumps(result))


def cells(old: str, trials: int, repeats: int, paper_trials: int, timing_trials: int) -> dict:
    new = str(Path(__file__).resolve().parents[1])
    trees = {"old": old, "new": new}
    walls = {tree: {name: [] for name in (*CELL_ESTIMATORS, "paper-000 --reduced")} for tree in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            for tree, root in trees.items():
                env = dict(os.environ, PYTHONPATH=root)
                npz = f"{tmp}/{tree}.npz"
                cmd = [sys.executable, __file__, "_cell", "--trials", str(trials), "--npz", npz]
                done = subprocess.run(cmd, env=env, cwd=root, check=True, capture_output=True, text=True)
                for name, wall in json.loads(done.stdout.splitlines()[-1]).items():
                    walls[tree][name].append(wall)
                paper = [
                    *("rig", "experiment", "paper-000", "--out", f"{tmp}/p{tree}{r}", "--reduced"),
                    *("--trials", str(paper_trials), "--timing-trials", str(timing_trials), "--workers", "1"),
                ]
                tic = time.perf_counter()
                subprocess.run(paper, env=env, cwd=root, check=True, capture_output=True)
                walls[tree]["paper-000 --reduced"].append(time.perf_counter() - tic)
                print(f"round {r + 1} {tree} done", file=sys.stderr, flush=True)
        old_err, new_err = np.load(f"{tmp}/old.npz"), np.load(f"{tmp}/new.npz")
        same = {name: float(np.max(np.abs(old_err[name] - new_err[name]))) for name in CELL_ESTIMATORS}
        figures = {}
        for f in ("fig4", "fig5", "fig6", "fig7", "fig8"):
            a, b = (np.genfromtxt(f"{tmp}/p{t}0/{f}.csv", delimiter=",", skip_header=1) for t in trees)
            rel = np.abs(a - b) / np.maximum(np.abs(a), 1e-300)
            figures[f] = float(np.nanmax(np.where(np.isnan(a) & np.isnan(b), 0.0, rel)))
    median = {tree: {name: float(np.median(w)) for name, w in walls[tree].items()} for tree in trees}
    speedup = {name: median["old"][name] / median["new"][name] for name in median["old"]}
    return {
        "trials": trials,
        "repeats": repeats,
        "paper_trials": paper_trials,
        "paper_timing_trials": timing_trials,
        "median_s": median,
        "speedup_old_over_new": speedup,
        "cell_tip_errors_max_diff_mm": same,
        "figure_csv_max_rel_diff": figures,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("single", "cells", "_cell"))
    ap.add_argument("--trials", type=int, default=None)
    ap.add_argument("--old", default=None, help="a worktree of main (cells)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--paper-trials", type=int, default=200)
    ap.add_argument("--timing-trials", type=int, default=5, help="paper-000's Table-2 single solves per cell")
    ap.add_argument("--npz", default=None)
    args = ap.parse_args()
    if args.mode == "_cell":
        _cell_child(args.trials, args.npz)
        return 0
    if args.mode == "single":
        result = single(args.trials or 300)
    else:
        if not args.old:
            ap.error("cells needs --old, a worktree of main")
        result = cells(args.old, args.trials or 2000, args.repeats, args.paper_trials, args.timing_trials)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
