"""The shaft's motion and error models against values worked out by hand, and their draws against
the distributions they name (sample moments over many draws, tolerances of several standard
errors)."""

import numpy as np
import pytest

from rig.core import GripSpec, RunoutSpec, ShaftSpec, load_component
from rig.sim import (
    GripPose,
    angle_error_prior,
    draw_grip,
    draw_runout,
    points_at_views,
    shaft_angle_errors,
    tips_in_axis_frame,
)

DRAWS = 20000
A_DEG = 0.5
A_RAD = np.deg2rad(A_DEG)


def _belt(**terms):
    """A belt with only the given terms (the others zero)."""
    zero = {"windup_per_rev": 0.0, "windup_spread": 0.0, "backlash": 0.0, "tooth_amplitude": 0.0, "noise": 0.0}
    belt = ShaftSpec().belt.model_copy(update={**zero, **terms})
    return ShaftSpec(model="belt", amplitude_deg=A_DEG).model_copy(update={"belt": belt})


@pytest.mark.parametrize("model, std_of_bound", [("normal", 1 / 3), ("uniform", 1 / np.sqrt(3))])
def test_grip_draws_follow_their_model(model, std_of_bound):
    spec = GripSpec(offset_mm=0.8, rotation_deg=2.0, model=model)
    rng = np.random.default_rng(1)
    grips = [draw_grip(spec, rng) for _ in range(DRAWS // 4)]
    dx, dz, rot = (np.array([getattr(g, f) for g in grips]) for f in ("offset_x_mm", "offset_z_mm", "rotation_rad"))
    for values, bound in ((dx, 0.8), (dz, 0.8), (rot, np.deg2rad(2.0))):
        assert abs(values.mean()) < 4 * bound * std_of_bound / np.sqrt(len(values))
        assert values.std() == pytest.approx(bound * std_of_bound, rel=0.05)
        if model == "uniform":
            assert np.abs(values).max() <= bound
    assert abs(np.corrcoef(dx, dz)[0, 1]) < 0.06  # x and z drawn independently


def test_runout_is_a_uniform_distance_in_a_uniform_direction():
    runout = draw_runout(RunoutSpec(amplitude_um=4.0), DRAWS, np.random.default_rng(2))
    assert runout.shape == (DRAWS, 2)
    distance = np.hypot(*runout.T)
    assert distance.max() <= 0.004
    # uniform on [0, A]: mean A / 2, std A / sqrt(12)
    assert distance.mean() == pytest.approx(0.002, rel=0.02)
    assert distance.std() == pytest.approx(0.004 / np.sqrt(12), rel=0.03)
    direction = np.arctan2(runout[:, 0], runout[:, 1])  # uniform on the circle: each quadrant a quarter
    counts = np.histogram(direction, bins=4, range=(-np.pi, np.pi))[0]
    assert counts == pytest.approx(np.full(4, DRAWS / 4), rel=0.05)


@pytest.mark.parametrize("model, std", [("uniform", A_RAD / np.sqrt(3)), ("normal", A_RAD / 3)])
def test_independent_angle_errors_follow_their_model(model, std):
    cmd = np.deg2rad([0.0, 45.0, 90.0, 135.0])
    rng = np.random.default_rng(3)
    errors = np.array([shaft_angle_errors(ShaftSpec(model=model, amplitude_deg=A_DEG), cmd, rng) for _ in range(5000)])
    assert np.all(errors[:, 0] == 0)
    assert errors[:, 1:].std(axis=0) == pytest.approx(np.full(3, std), rel=0.05)
    assert np.abs(errors[:, 1:].mean(axis=0)).max() < 4 * std / np.sqrt(5000)
    if model == "uniform":
        assert np.abs(errors).max() <= A_RAD
    mean, sigma = angle_error_prior(ShaftSpec(model=model, amplitude_deg=A_DEG), cmd)
    np.testing.assert_array_equal(mean, 0.0)
    assert sigma == pytest.approx([0.0, std, std, std])


def test_amplitude_argument_replaces_the_specs():
    cmd = np.deg2rad([0.0, 45.0, 90.0])
    spec = ShaftSpec(model="uniform", amplitude_deg=A_DEG)
    wide = shaft_angle_errors(spec, cmd, np.random.default_rng(4), amplitude_deg=2 * A_DEG)
    assert wide == pytest.approx(2 * shaft_angle_errors(spec, cmd, np.random.default_rng(4)))
    assert angle_error_prior(spec, cmd, amplitude_deg=2 * A_DEG)[1] == pytest.approx(
        2 * angle_error_prior(spec, cmd)[1]
    )


def test_belt_windup_and_backlash_by_hand():
    # views at 0, 90 and 45 deg: travel 0, 1/4 and 1/8 rev, the last move backwards (backlash open);
    # wind-up -0.6 A per rev of travel, backlash 0.2 A after the reversal
    cmd = np.deg2rad([0.0, 90.0, 45.0])
    spec = _belt(windup_per_rev=0.6, backlash=0.2)
    expected = np.array([0.0, -0.6 * A_RAD / 4, -0.6 * A_RAD / 8 + 0.2 * A_RAD])
    assert shaft_angle_errors(spec, cmd, np.random.default_rng(5)) == pytest.approx(expected, abs=1e-15)
    mean, sigma = angle_error_prior(spec, cmd)
    assert mean == pytest.approx(expected, abs=1e-15)
    assert sigma == pytest.approx(np.zeros(3), abs=1e-15)
    # a repeated angle keeps the direction of the move before it: the backlash stays open
    cmd = np.deg2rad([0.0, 90.0, 45.0, 45.0])
    assert shaft_angle_errors(spec, cmd, np.random.default_rng(5))[3] == pytest.approx(expected[2], abs=1e-15)
    # a first view approached backwards is still the reference: moving forwards closes nothing
    cmd = np.deg2rad([90.0, 180.0])
    assert shaft_angle_errors(spec, cmd, np.random.default_rng(5)) == pytest.approx([0.0, -0.6 * A_RAD / 4])


def test_belt_windup_spread_by_hand():
    # the wind-up's gain is 1 + 0.3 U(-1, 1) per trial: one full revolution of travel has error
    # -0.6 A (1 + 0.3 u), variance (0.6 A)^2 0.3^2 / 3
    cmd = np.deg2rad([0.0, 180.0, 360.0])
    spec = _belt(windup_per_rev=0.6, windup_spread=0.3)
    rng = np.random.default_rng(6)
    errors = np.array([shaft_angle_errors(spec, cmd, rng) for _ in range(DRAWS // 4)])
    assert np.abs(errors[:, 2] / (-0.6 * A_RAD) - 1).max() <= 0.3
    assert errors[:, 2].mean() == pytest.approx(-0.6 * A_RAD, rel=0.01)
    assert errors[:, 2].std() == pytest.approx(0.6 * A_RAD * 0.3 / np.sqrt(3), rel=0.05)
    mean, sigma = angle_error_prior(spec, cmd)
    assert mean == pytest.approx([0.0, -0.3 * A_RAD, -0.6 * A_RAD])
    assert sigma == pytest.approx([0.0, 0.3 * A_RAD * 0.3 / np.sqrt(3), 0.6 * A_RAD * 0.3 / np.sqrt(3)])


def test_belt_tooth_term_is_periodic_with_a_random_phase():
    # tooth_amplitude A sin(2 pi theta / period + phase), relative to the first view: a view one
    # tooth period (9 deg) on has no error, half a period on it is -2 x 0.15 A sin(phase), a third of
    # a period on sin(2 pi / 3 + phase) - sin(phase)
    cmd = np.deg2rad([0.0, 3.0, 9.0, 4.5, 18.0])
    spec = _belt(tooth_amplitude=0.15)
    rng = np.random.default_rng(7)
    errors = np.array([shaft_angle_errors(spec, cmd, rng) for _ in range(DRAWS // 4)])
    assert np.abs(errors[:, [2, 4]]).max() < 1e-15
    assert np.abs(errors[:, 3]).max() <= 2 * 0.15 * A_RAD
    # var of A_t (sin(d + phase) - sin(phase)) over a uniform phase = A_t^2 (1 - cos d)
    delta = 2 * np.pi * np.array([0.0, 3.0, 9.0, 4.5, 18.0]) / 9.0
    expected_std = 0.15 * A_RAD * np.sqrt(1 - np.cos(delta))
    assert errors[:, [1, 3]].std(axis=0) == pytest.approx(expected_std[[1, 3]], rel=0.03)
    _, sigma = angle_error_prior(spec, cmd)
    assert sigma == pytest.approx(expected_std, abs=1e-15)
    # the prior is relative to the first view, whatever the order of the later ones
    _, sigma = angle_error_prior(spec, np.deg2rad([0.0, 4.5, 3.0]))
    assert sigma == pytest.approx(0.15 * A_RAD * np.sqrt(1 - np.cos([0.0, np.pi, 2 * np.pi / 3])), abs=1e-15)


def test_belt_noise_by_hand():
    # per-view noise 0.05 A N(0, 1), relative to the first view's: variance 2 (0.05 A)^2
    cmd = np.deg2rad([0.0, 120.0, 240.0])
    spec = _belt(noise=0.05)
    rng = np.random.default_rng(8)
    errors = np.array([shaft_angle_errors(spec, cmd, rng) for _ in range(DRAWS // 4)])
    assert errors[:, 1:].std(axis=0) == pytest.approx(np.full(2, np.sqrt(2) * 0.05 * A_RAD), rel=0.05)
    # the two later views share the first view's noise: correlation 1/2
    assert np.corrcoef(errors[:, 1], errors[:, 2])[0, 1] == pytest.approx(0.5, abs=0.05)
    assert angle_error_prior(spec, cmd)[1] == pytest.approx([0.0, *np.full(2, np.sqrt(2) * 0.05 * A_RAD)])


def test_tips_and_points_at_views_by_hand():
    part = load_component("table1-2pin")  # pins at (6, 8) and (-4.5, 8)
    # a quarter turn takes (x, z) to (z, -x), then the offset (0.25, -0.5)
    tips = tips_in_axis_frame(part, GripPose(0.25, -0.5, np.pi / 2), -4.0)
    assert tips == pytest.approx(np.array([[8.25, -4.0, -6.5], [8.25, -4.0, 4.0]]), abs=1e-12)
    # half a turn takes (x, z) to (-x, -z); each view then moves by its runout (x, z)
    at = points_at_views(tips, [0.0, np.pi], [[0.001, -0.002], [0.003, 0.004]])
    assert at.shape == (2, 2, 3)
    assert at[0] == pytest.approx(tips + [0.001, 0.0, -0.002], abs=1e-12)
    assert at[1] == pytest.approx(np.array([[-8.247, -4.0, 6.504], [-8.247, -4.0, -3.996]]), abs=1e-12)
