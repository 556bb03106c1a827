"""The MAP fit's angle prior: the rig's shaft model at the angles the dataset's machine commanded."""

import numpy as np

from rig.core import load_component


def test_the_map_prior_follows_the_datasets_commanded_angles_not_the_rigs():
    """A dataset shot at angles other than its rig's (``rig render --angles``): the MAP fit's prior
    is the shaft model at the angles the machine commanded.  With a belt-driven shaft the prior's
    mean depends on them (wind-up grows with the angle turned), so the rig's 8 angles would give
    another prior and another fit."""
    from dataclasses import replace

    from pipeline.pose import fit_map
    from rig.core import load_rig
    from rig.evaluate import fit_trial, part_model
    from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

    rig = load_rig("default")
    rig = rig.model_copy(update={"shaft": rig.shaft.model_copy(update={"model": "belt"})})
    component = load_component("table1-2pin")
    scenario = Scenario.from_specs(component, rig)  # the rig's angles, as estimate_dataset builds it
    commanded_deg = np.array([0.0, 30.0, 80.0, 150.0, 200.0, 250.0, 290.0, 340.0])
    assert len(commanded_deg) == len(scenario.commanded_deg) and not np.allclose(commanded_deg, scenario.commanded_deg)
    shot = replace(scenario, commanded_deg=tuple(commanded_deg))
    trial = simulate_trial(shot, trial_rng(5, 0))
    calibration, valid = rig_calibration(rig), np.ones((8, 2), bool)
    ours, theirs = shot.angle_prior(), scenario.angle_prior()
    assert np.abs(np.rad2deg(ours.mean_offset_rad - theirs.mean_offset_rad)).max() > 0.01  # the two priors differ

    record = fit_trial(
        "map", scenario, trial.observations_uv, valid, commanded_deg, calibration, part_model(component, rig)
    )
    expected = fit_map(calibration, trial.observations_uv, np.deg2rad(commanded_deg), ours, valid)
    wrong = fit_map(calibration, trial.observations_uv, np.deg2rad(commanded_deg), theirs, valid)
    assert np.abs(record["tips_mm"] - expected.tips_mm).max() < 1e-12
    assert np.abs(record["view_angles_rad"] - expected.view_angles_rad).max() < 1e-12
    assert np.abs(wrong.view_angles_rad - expected.view_angles_rad).max() > 1e-4
