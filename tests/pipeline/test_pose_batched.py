"""Batched fits: a batch of trials gives each trial the answer it gets alone, failures stay per trial."""

import numpy as np
import pytest

from pipeline.pose import IterativeOptions, JointOptions, fit_iterative, fit_joint, fit_map, fit_noniterative
from rig.core import load_component, load_rig
from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

SAME_MM = 1e-9


@pytest.fixture(scope="module")
def batch():
    rig = load_rig("default")
    scenario = Scenario.from_specs(load_component("table1-8pin"), rig, angle_error_deg=1.0)
    trials = [simulate_trial(scenario, trial_rng(5, t)) for t in range(12)]
    obs = np.stack([t.observations_uv for t in trials])
    commanded = np.stack([t.commanded_rad for t in trials])
    return scenario, rig_calibration(rig), obs, commanded


def _fits(scenario):
    prior = scenario.angle_prior()
    runout = JointOptions(runout_sigma_mm=scenario.runout_sigma_mm(), obs_sigma_px=scenario.image_sigma_px())
    return {
        "noniterative": lambda cal, obs, cmd, valid=None: fit_noniterative(cal, obs, cmd, valid),
        "iterative": lambda cal, obs, cmd, valid=None: fit_iterative(cal, obs, cmd, valid),
        "iterative-M3": lambda cal, obs, cmd, valid=None: fit_iterative(cal, obs, cmd, valid, IterativeOptions(3)),
        "joint": lambda cal, obs, cmd, valid=None: fit_joint(cal, obs, cmd, valid),
        "joint-runout": lambda cal, obs, cmd, valid=None: fit_joint(cal, obs, cmd, valid, runout),
        "map": lambda cal, obs, cmd, valid=None: fit_map(cal, obs, cmd, prior, valid),
        "map-runout": lambda cal, obs, cmd, valid=None: fit_map(cal, obs, cmd, prior, valid, runout),
    }


@pytest.mark.parametrize(
    "name", ["noniterative", "iterative", "iterative-M3", "joint", "joint-runout", "map", "map-runout"]
)
def test_a_batch_gives_each_trial_its_own_answer(batch, name):
    scenario, cal, obs, commanded = batch
    fit = _fits(scenario)[name]
    fits = fit(cal, obs, commanded)
    assert len(fits) == len(obs) and fits.ok.all()
    for t in range(len(obs)):
        alone = fit(cal, obs[t], commanded[t])
        assert np.abs(fits.tips_mm[t] - alone.tips_mm).max() < SAME_MM
        assert np.abs(fits.view_angles_rad[t] - alone.view_angles_rad).max() < 1e-12
        assert fits[t].converged == alone.converged and fits[t].iterations == alone.iterations
        assert fits[t].rms_px == pytest.approx(alone.rms_px, rel=1e-9)


@pytest.mark.parametrize("name", ["noniterative", "iterative", "joint", "map"])
def test_a_failed_trial_fails_alone_with_the_single_fits_message(batch, name):
    scenario, cal, obs, commanded = batch
    fit = _fits(scenario)[name]
    obs = obs.copy()
    valid = np.ones(obs.shape[:3], bool)
    obs[2, 4, 3] = np.nan  # trial 2: a NaN where the observation is valid
    valid[5, :, 1] = False  # trial 5: pin 1 never seen
    valid[5, :2, 1] = True
    valid[5, 1, 1] = False
    fits = fit(cal, obs, commanded, valid)
    assert fits.ok.tolist() == [t not in (2, 5) for t in range(len(obs))]
    for t in (2, 5):
        with pytest.raises(ValueError) as single:
            fit(cal, obs[t], commanded[t], valid[t])
        assert fits.failures[t] == str(single.value)
        assert np.isnan(fits.tips_mm[t]).all() and not fits.converged[t]
        with pytest.raises(ValueError) as indexed:
            fits[t]
        assert str(indexed.value) == str(single.value)
    for t in (0, 7):
        assert np.abs(fits.tips_mm[t] - fit(cal, obs[t], commanded[t]).tips_mm).max() < SAME_MM


def test_a_malformed_batch_is_refused_whole(batch):
    _, cal, obs, commanded = batch
    with pytest.raises(ValueError, match="commanded angles must have shape"):
        fit_joint(cal, obs, commanded[:, :-1])
    with pytest.raises(ValueError, match="valid must have shape"):
        fit_joint(cal, obs, commanded, np.ones((3, 8, 8), bool))
