"""Motion models and the analytic simulator: bounds, statistics, determinism, the CLI's JSON."""

import json

import numpy as np
import pytest

from rig.cli import main
from rig.core import ShaftSpec, load_component
from rig.evaluate import max_error_statistic
from rig.harness import run_cell
from rig.sim import Scenario, angle_error_prior, draw_grip, draw_runout, shaft_angle_errors, simulate_trial, trial_rng

CMD = np.deg2rad(np.arange(8) * 45.0)


def _errors(spec, draws=20000, seed=0, commanded=CMD):
    rng = np.random.default_rng(seed)
    return np.array([shaft_angle_errors(spec, commanded, rng) for _ in range(draws)])


def test_uniform_errors_within_amplitude_first_absorbed():
    e = _errors(ShaftSpec(model="uniform", amplitude_deg=0.5))
    assert np.all(e[:, 0] == 0)
    assert np.abs(e).max() <= np.deg2rad(0.5)
    assert e[:, 1:].std() == pytest.approx(np.deg2rad(0.5) / np.sqrt(3), rel=0.02)


def test_normal_errors_are_a_third_of_the_amplitude():
    e = _errors(ShaftSpec(model="normal", amplitude_deg=0.3))
    assert e[:, 1:].std() == pytest.approx(np.deg2rad(0.3) / 3, rel=0.02)


@pytest.mark.parametrize("commanded_deg", [np.arange(8) * 45.0, [0.0, 90.0, 180.0, 90.0, 0.0]])
def test_belt_prior_matches_its_draws(commanded_deg):
    spec = ShaftSpec(model="belt", amplitude_deg=0.5)
    cmd = np.deg2rad(np.asarray(commanded_deg))
    e = _errors(spec, commanded=cmd)
    mean, sigma = angle_error_prior(spec, cmd)
    assert e.mean(axis=0) == pytest.approx(mean, abs=np.deg2rad(0.005))
    assert e.std(axis=0) == pytest.approx(sigma, rel=0.03, abs=1e-6)


def test_belt_windup_grows_with_travel_and_backlash_on_reversal():
    spec = ShaftSpec(model="belt", amplitude_deg=0.5)
    mean, _ = angle_error_prior(spec, CMD)
    assert np.all(np.diff(mean) < 0)  # lags more the further it has travelled
    back, _ = angle_error_prior(spec, np.deg2rad([0.0, 90.0, 45.0]))
    lag_only = -spec.belt.windup_per_rev * np.deg2rad(0.5) * 45.0 / 360
    assert back[2] - lag_only == pytest.approx(spec.belt.backlash * np.deg2rad(0.5))


def test_runout_and_grip_bounds(default_rig):
    rng = np.random.default_rng(1)
    runout = draw_runout(default_rig.runout, 20000, rng)
    distance = np.hypot(runout[:, 0], runout[:, 1])
    assert distance.max() <= 5e-3 and distance.max() > 4.99e-3
    assert np.histogram(distance, bins=5, range=(0, 5e-3))[0] == pytest.approx(np.full(5, 4000), rel=0.06)
    assert runout.std(axis=0) == pytest.approx(np.full(2, 5e-3 / np.sqrt(6)), rel=0.03)
    grips = [draw_grip(default_rig.grip, rng) for _ in range(5000)]
    dx = np.array([g.offset_x_mm for g in grips])
    assert dx.std() == pytest.approx(1.0 / 3, rel=0.05)  # paper 000: amplitude x normrnd(0, 1/3)


def test_same_seed_same_numbers(default_rig):
    scenario = Scenario.from_specs(load_component("table1-4pin"), default_rig)
    a, b = simulate_trial(scenario, trial_rng(7, 3)), simulate_trial(scenario, trial_rng(7, 3))
    c = simulate_trial(scenario, trial_rng(8, 3))
    assert np.array_equal(a.observations_uv, b.observations_uv)
    assert np.array_equal(a.true_view_angles_rad, b.true_view_angles_rad)
    assert not np.array_equal(a.observations_uv, c.observations_uv)


def test_simulated_observation_noise_is_the_papers(default_rig):
    scenario = Scenario.from_specs(load_component("table1-2pin"), default_rig)
    trials = [simulate_trial(scenario, trial_rng(0, t)) for t in range(3000)]
    noise = np.array([t.observations_uv - t.exact_uv for t in trials])
    expected = np.hypot(1.2 / 3 / 4.8, 0.2 / 3)  # noise 1.2 um and 1/5 px, each amplitude x N(0, 1/3)
    assert noise.std() == pytest.approx(expected, rel=0.02)


def test_max_error_statistic_by_hand():
    errors = np.zeros((4, 2, 3))
    errors[:, 0, 0] = [1.0, 2.0, 3.0, 4.0]  # mean 2.5, std 1.29099
    errors[:, 1, 1] = [0.0, 0.0, 0.0, 8.0]  # y only
    out = max_error_statistic(errors)
    assert out["max_error_mm"] == pytest.approx(2.5 + 3 * np.std([1, 2, 3, 4], ddof=1))
    assert out["max_error_y_mm"] == pytest.approx(2.0 + 3 * np.std([0, 0, 0, 8], ddof=1))


def test_iterative_beats_noniterative_at_large_angle_error(default_rig):
    scenario = Scenario.from_specs(load_component("table1-4pin"), default_rig, angle_error_deg=0.5)
    names = [p.name for p in scenario.component.pins]
    non = run_cell(scenario, "noniterative", 200, 5).summary(names)["max_error_mm"]
    it = run_cell(scenario, "iterative", 200, 5).summary(names)["max_error_mm"]
    assert it < 0.5 * non


def test_simulate_json_is_reproducible(tmp_path, capsys):
    paths = [tmp_path / "a.json", tmp_path / "b.json"]
    for path in paths:
        assert (
            main(
                [
                    "simulate",
                    "--component",
                    "table1-2pin",
                    "--trials",
                    "40",
                    "--estimator",
                    "joint",
                    "--angle-error-deg",
                    "0.3",
                    "--seed",
                    "11",
                    "--json",
                    str(path),
                ]
            )
            == 0
        )
    a, b = (json.loads(p.read_text()) for p in paths)
    for key in (
        "component",
        "estimator",
        "trials",
        "angle_error_deg",
        "max_error_mm",
        "max_error_y_mm",
        "per_pin",
        "ms_per_solve",
    ):
        assert key in a
    a.pop("ms_per_solve"), b.pop("ms_per_solve")
    assert a == b
    assert a["angle_error_deg"] == 0.3 and a["trials"] == 40 and len(a["per_pin"]) == 2
    assert "max_error_mm" in capsys.readouterr().out


def test_a_lens_left_out_of_the_calibration_moves_the_analytic_observations_as_opencv_distorts_them(default_rig):
    import cv2

    part, lens = load_component("table1-2pin"), (-0.1, 0.05, 0.0, 0.0, 0.0)

    def trial(**sensor):
        rig = default_rig.model_copy(update={"sensor": default_rig.sensor.model_copy(update=sensor)})
        return simulate_trial(Scenario.from_specs(part, rig), trial_rng(4, 0))

    pinhole = trial()
    # a calibrated lens equal to the true one is undone exactly: the pinhole's observations, bit for bit
    assert np.array_equal(trial(distortion=lens).observations_uv, pinhole.observations_uv)
    omitted = trial(distortion=lens, calibration_includes_distortion=False)
    # the pipeline is told of no lens: it sees the points where OpenCV's model images them
    f, (cx, cy) = 16.0 / 0.0048, default_rig.camera.principal_point_px
    rays = np.column_stack(((pinhole.exact_uv.reshape(-1, 2) - (cx, cy)) / f, np.ones(pinhole.exact_uv[..., 0].size)))
    k = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    distorted = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k, np.array(lens))[0].reshape(pinhole.exact_uv.shape)
    shift = distorted - pinhole.exact_uv
    assert np.abs(shift).max() > 0.1  # px: the lens matters here
    assert omitted.observations_uv - pinhole.observations_uv == pytest.approx(shift, abs=1e-9)
