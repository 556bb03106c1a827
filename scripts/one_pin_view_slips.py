"""The iterative fit on a view with one valid pin: the figures of issue 17's mirror-solution item.

Usage: ``python scripts/one_pin_view_slips.py`` (about a minute).  Prints, first, the constructed
case of ``tests/pipeline/test_pose.py`` (the 2-pin part in 5 views, view 3 slipped by 0.5 to 6 deg
either way with its second pin hidden; its ray grazes pin 0's circle 3.39 deg past the commanded
angle): per slip, noise level (0, 0.01 and 0.05 px; 5 draws with noise) and outer iterations (10
and 80), the iterative fit's worst angle error of view 3, how many draws it refused and how many
came out with the wrong sign, beside the joint fit's worst error.  Then, on the default rig's 2-
and 4-pin parts (20 simulated trials each) with all but the first pin hidden in one view, the
iterative fit's refusals and worst angle error at M = 10 and 80 beside the joint fit's.
"""

from __future__ import annotations

import numpy as np

from pipeline.camera import Calibration, project, rotate_about_axis
from pipeline.pose import IterativeOptions, fit_iterative, fit_joint
from rig.core import load_component, load_rig
from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

TIPS = np.array([[6.0, -5.0, 8.0], [-4.5, -5.0, 8.0]])
COMMANDED = np.deg2rad([0.0, 45.0, 135.0, 225.0, 315.0])
SLIPS_DEG = [-6.0, -5.0, -3.5, -3.0, -2.0, -1.0, -0.5, 0.5, 1.0, 2.0, 3.0, 3.5, 5.0, 6.0]


def outcome(fit, *args, view: int, true_rad: float):
    """View ``view``'s angle error, deg, or NaN where the fit refused."""
    try:
        return np.rad2deg(fit(*args).view_angles_rad[view] - true_rad)
    except ValueError:
        return np.nan


def constructed() -> None:
    cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    valid = np.ones((5, 2), bool)
    valid[3, 1] = False
    print("slip_deg noise_px M   iter_max_err_deg refused wrong_sign  joint_max_err_deg")
    for outer in (10, 80):
        options = IterativeOptions(outer_iterations=outer)
        for noise in (0.0, 0.01, 0.05):
            for slip in SLIPS_DEG:
                true = COMMANDED + np.deg2rad([0.0, 3.0, -2.5, slip, 2.0])
                exact = project(cal, rotate_about_axis(TIPS[None], true[:, None]))
                it, jo = [], []
                for seed in range(5 if noise else 1):
                    obs = exact + noise * np.random.default_rng(seed).standard_normal(exact.shape)
                    obs[3, 1] = np.nan
                    args = (cal, obs, COMMANDED, valid)
                    it.append(outcome(fit_iterative, *args, options, view=3, true_rad=true[3]))
                    jo.append(outcome(fit_joint, *args, view=3, true_rad=true[3]))
                it, jo = np.array(it), np.array(jo)
                answered = it[np.isfinite(it)]
                worst = f"{np.abs(answered).max():.3f}" if answered.size else "-"
                wrong = int(np.sum(np.sign(answered + slip) != np.sign(slip)))
                refused, joint_worst = int(np.isnan(it).sum()), np.abs(jo).max()
                print(
                    f"{slip:+8.1f} {noise:8.2f} {outer:<3d} {worst:>16} {refused:7d} {wrong:10d}  {joint_worst:17.3f}"
                )


def ordinary() -> None:
    rig = load_rig("default")
    cal = rig_calibration(rig)
    print("\npins lone_view  refused_M10 refused_M80  iter_max_err_deg_M10 M80  joint_max_err_deg")
    for n_pins, view in ((2, 1), (2, 3), (2, 5), (4, 5)):
        scenario = Scenario.from_specs(load_component(f"table1-{n_pins}pin"), rig)
        n_views = len(scenario.commanded_rad)
        valid = np.ones((n_views, n_pins), bool)
        valid[view, 1:] = False
        errors = {10: [], 80: [], "joint": []}
        for t in range(20):
            trial = simulate_trial(scenario, trial_rng(7, t))
            obs = trial.observations_uv.copy()
            obs[view, 1:] = np.nan
            args = (cal, obs, trial.commanded_rad, valid)
            true = trial.true_view_angles_rad[view]
            for outer in (10, 80):
                options = IterativeOptions(outer_iterations=outer)
                errors[outer].append(outcome(fit_iterative, *args, options, view=view, true_rad=true))
            errors["joint"].append(outcome(fit_joint, *args, view=view, true_rad=true))
        e = {k: np.abs(np.array(v)) for k, v in errors.items()}
        print(
            f"{n_pins:4d} {view:9d}  {int(np.isnan(e[10]).sum()):11d} {int(np.isnan(e[80]).sum()):11d}  "
            f"{np.nanmax(e[10]):20.3f} {np.nanmax(e[80]):.3f}  {np.nanmax(e['joint']):17.3f}"
        )


if __name__ == "__main__":
    constructed()
    ordinary()
