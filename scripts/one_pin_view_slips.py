"""The iterative fit on a view with one valid pin: the figures of issue 17's mirror-solution item.

Usage: ``python scripts/one_pin_view_slips.py`` (about 20 s).  Prints, first, the constructed
case of ``tests/pipeline/test_pose.py`` (the 2-pin part in 5 views, view 3 slipped by 0.5 to 6 deg
either way with its second pin hidden; its ray grazes pin 0's circle 3.39 deg past the commanded
angle): per slip, noise level (0, 0.01 and 0.05 px; 5 draws with noise) and outer iterations (10
and 80), the iterative fit's worst angle error of view 3, how many draws it refused and how many
came out with the wrong sign or on the far side of the tangent from the true angle (the mirror's
side), beside the joint fit's worst error.  Then, at M = 80 and 0.05 px, 300 draws per slip: the
spread of view 3's angle error and the wrong-sign and wrong-side counts of both fits (the sign of a
slip within twice a fit's spread is noise's to decide).  Last, on the default rig's 2- and 4-pin
parts (20 simulated trials each) with all but the first pin hidden in one view, the iterative
fit's refusals and worst angle error at M = 10 and 80 beside the joint fit's.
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
TANGENT_DEG = 3.39  # view 3's ray grazes pin 0's circle this far past the commanded angle
CAL = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)


def outcome(fit, *args, view: int, true_rad: float):
    """View ``view``'s angle error, deg, or NaN where the fit refused."""
    try:
        return np.rad2deg(fit(*args).view_angles_rad[view] - true_rad)
    except ValueError:
        return np.nan


def wrong(error_deg: np.ndarray, slip_deg: float) -> tuple[int, int]:
    """How many answers (angle errors, deg) have the slip's sign wrong, and how many lie on the far
    side of the tangent from the true angle."""
    fitted = error_deg + slip_deg
    sign = int(np.sum(np.sign(fitted) != np.sign(slip_deg)))
    side = int(np.sum(np.sign(fitted - TANGENT_DEG) != np.sign(slip_deg - TANGENT_DEG)))
    return sign, side


def constructed() -> None:
    cal = CAL
    valid = np.ones((5, 2), bool)
    valid[3, 1] = False
    print("slip_deg noise_px M   iter_max_err_deg refused wrong_sign wrong_side  joint_max_err_deg")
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
                sign, side = wrong(answered, slip)
                refused, joint_worst = int(np.isnan(it).sum()), np.abs(jo).max()
                print(
                    f"{slip:+8.1f} {noise:8.2f} {outer:<3d} {worst:>16} {refused:7d} {sign:10d} {side:10d}  "
                    f"{joint_worst:17.3f}"
                )


def spread(draws: int = 300) -> None:
    valid = np.ones((5, 2), bool)
    valid[3, 1] = False
    print(f"\nM = 80, 0.05 px, {draws} draws (seeded 1)")
    print("slip_deg  iter: refused sd_deg wrong_sign wrong_side  joint: sd_deg wrong_sign wrong_side")
    for slip in (-1.0, -0.5, 0.5, 1.0, 2.0, 3.0, 5.0):
        true = COMMANDED + np.deg2rad([0.0, 3.0, -2.5, slip, 2.0])
        exact = project(CAL, rotate_about_axis(TIPS[None], true[:, None]))
        obs = exact + 0.05 * np.random.default_rng(1).standard_normal((draws, *exact.shape))
        obs[:, 3, 1] = np.nan
        it = fit_iterative(CAL, obs, COMMANDED, valid, IterativeOptions(outer_iterations=80))
        jo = fit_joint(CAL, obs, COMMANDED, valid)
        e_it, e_jo = ((np.rad2deg(f.view_angles_rad[f.ok, 3] - true[3]) + 180) % 360 - 180 for f in (it, jo))
        print(
            f"{slip:+8.1f}  {int((~it.ok).sum()):13d} {e_it.std():6.3f} {wrong(e_it, slip)[0]:10d} "
            f"{wrong(e_it, slip)[1]:10d}  {e_jo.std():13.3f} {wrong(e_jo, slip)[0]:10d} {wrong(e_jo, slip)[1]:10d}"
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
    spread()
    ordinary()
