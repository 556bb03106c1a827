"""Pose-fit behaviours that mutation testing found unpinned (docs/mutation.md, sample of 80)."""

import numpy as np
import pytest

from pipeline.pose import fit_noniterative, fit_shared_centre_circles
from rig.core import load_component
from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng


def test_noniterative_fit_from_three_views(quiet_rig):
    # three views are the fewest the non-iterative fit accepts (a circle through three points)
    scenario = Scenario.from_specs(load_component("table1-2pin"), quiet_rig, angle_error_deg=0.0)
    trial = simulate_trial(scenario, trial_rng(3, 0))
    fit = fit_noniterative(rig_calibration(quiet_rig), trial.exact_uv[:3], trial.commanded_rad[:3])
    assert np.abs(fit.tips_mm - trial.tips_mm).max() < 1e-9


def test_shared_centre_circles_without_weight_is_a_value_error():
    # every observation weighted 0: no circle, and the error is a ValueError naming why
    points = np.tile([[1.0, 2.0], [3.0, -1.0]], (5, 1, 1))
    with pytest.raises(ValueError, match="degenerate"):
        fit_shared_centre_circles(points, np.zeros((5, 2)))
