"""The scoring statistics against values worked out by hand (|mean| + 3 std, ddof 1 unless noted).

Each case is built from values whose mean and spread are whole numbers: [-1, 1, 3] has mean 1,
deviations -2, 0, 2, variance (4 + 0 + 4) / 2 = 4, std 2 and bound 1 + 3 * 2 = 7.
"""

import numpy as np
import pytest

from pipeline.envelope import Layout
from rig.evaluate import abs_stats, max_error_statistic, nan_bounds, pitch_errors

NAN, INF = np.nan, np.inf


def test_nan_bounds_by_hand():
    # (T=4 trials, N=2 pins, C=2 coordinates); NaN and inf are missing values
    errors = np.array(
        [
            [[-1.0, 0.5], [2.0, -4.0]],
            [[1.0, NAN], [2.0, 0.0]],
            [[3.0, NAN], [2.0, NAN]],
            [[INF, NAN], [2.0, -2.0]],
        ]
    )
    mean, std, bound = nan_bounds(errors)
    # pin 0: x from [-1, 1, 3]; the second coordinate has one value, too few for a spread
    # pin 1: x [2, 2, 2, 2] (no spread); z [-4, 0, -2]: mean -2, deviations -2, 2, 0, std 2, bound 2 + 6
    np.testing.assert_array_equal(mean, [[1.0, NAN], [2.0, -2.0]])
    np.testing.assert_array_equal(std, [[2.0, NAN], [0.0, 2.0]])
    np.testing.assert_array_equal(bound, [[7.0, NAN], [2.0, 8.0]])


def test_nan_bounds_needs_two_values_and_scales_with_three_std():
    mean, std, bound = nan_bounds(np.array([[[0.0]], [[2.0]]]))  # [0, 2]: mean 1, std sqrt(2)
    assert (mean[0, 0], std[0, 0]) == pytest.approx((1.0, np.sqrt(2.0)))
    assert bound[0, 0] == pytest.approx(1.0 + 3.0 * np.sqrt(2.0))
    assert np.isnan(nan_bounds(np.array([[[5.0]]]))[2]).all()


def test_max_error_statistic_by_hand():
    # (T=3, N=2, 3): pin P1 x [-1, 1, 3] (bound 7), y constant, z [1, 1, 1] (bound 1);
    # pin P2 y [1, 2, 3] (mean 2, std 1, bound 5), z [-3, -6, -9] (mean -6, std 3, bound 15)
    errors = np.array(
        [
            [[-1.0, 0.0, 1.0], [0.0, 1.0, -3.0]],
            [[1.0, 0.0, 1.0], [0.0, 2.0, -6.0]],
            [[3.0, 0.0, 1.0], [0.0, 3.0, -9.0]],
        ]
    )
    stats = max_error_statistic(errors, ["A", "B"])
    assert stats["max_error_mm"] == pytest.approx(15.0)  # the largest of x and z over pins
    assert stats["max_error_y_mm"] == pytest.approx(5.0)
    a, b = stats["per_pin"]
    assert (a["pin"], b["pin"]) == ("A", "B")
    assert a["mean_mm"] == pytest.approx([1.0, 0.0, 1.0]) and b["mean_mm"] == pytest.approx([0.0, 2.0, -6.0])
    assert a["std_mm"] == pytest.approx([2.0, 0.0, 0.0]) and b["std_mm"] == pytest.approx([0.0, 1.0, 3.0])
    assert a["bound_mm"] == pytest.approx([7.0, 0.0, 1.0]) and b["bound_mm"] == pytest.approx([0.0, 5.0, 15.0])
    # the y bound is not a horizontal one: with P2's z made small, x of P1 is the maximum
    errors[:, 1, 2] = 0.0
    assert max_error_statistic(errors)["max_error_mm"] == pytest.approx(7.0)
    assert [p["pin"] for p in max_error_statistic(errors)["per_pin"]] == ["P1", "P2"]


def test_max_error_statistic_of_two_trials():
    # [-1, 1]: mean 0, std sqrt(2), bound 3 sqrt(2)
    stats = max_error_statistic(np.array([[[-1.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]]]))
    assert stats["max_error_mm"] == pytest.approx(3 * np.sqrt(2))


@pytest.mark.parametrize("shape", [(1, 2, 3), (3, 2, 2), (3, 6)])
def test_max_error_statistic_refuses_what_has_no_spread(shape):
    with pytest.raises(ValueError, match="errors must be"):
        max_error_statistic(np.zeros(shape))


def test_abs_stats_by_hand():
    # finite values 3 and -1: mean 1, population std 2 (ddof 0), max 3, min -1
    assert abs_stats([3.0, NAN, -1.0, INF, -INF]) == {"mean": 1.0, "std": 2.0, "max": 3.0, "min": -1.0, "n": 2}
    assert abs_stats([NAN, INF]) == {"n": 0}


def test_pitch_errors_of_pins_adjacent_in_a_row():
    # a row of three pins 2.54 mm apart at z = 1, a fourth pin in another row right below the first
    layout = Layout(np.array([[0.0, 1.0], [2.54, 1.0], [5.08, 1.0], [0.0, -1.54]]), np.full(4, 0.6))
    found = np.array([[0.0, 1.0], [2.58, 1.03], [5.08, 1.0], [0.0, -1.54]])
    # pairs (0, 1) and (1, 2) only: (0, 2) is two pitches apart, (0, 3) is 2.54 mm apart but not in a row
    expected = [np.hypot(2.58, 0.03) - 2.54, np.hypot(2.50, 0.03) - 2.54]
    assert pitch_errors(layout, found, 2.54) == pytest.approx(expected, abs=1e-12)
    found[2] = NAN  # no estimate for the third pin
    got = pitch_errors(layout, found, 2.54)
    assert got[0] == pytest.approx(expected[0]) and np.isnan(got[1])


def test_pitch_pairs_are_taken_at_a_relative_tolerance_of_1e_3():
    # nominal distances 2.541 (4e-4 off the pitch: a pitch pair) and 2.55 (4e-3 off: not one)
    layout = Layout(np.array([[0.0, 0.0], [2.541, 0.0], [5.091, 0.0]]), np.full(3, 0.6))
    found = layout.centres_xz + [[0.0, 0.0], [0.01, 0.0], [0.0, 0.0]]
    assert pitch_errors(layout, found, 2.54) == pytest.approx([2.551 - 2.54], abs=1e-12)
