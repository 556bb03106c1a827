"""Scoring estimates against ground truth: the papers' error statistic.

Every score compares an estimate with the pins' **tips** (truth.json's ``tips_mm``, the end-face
centres), the points the machine puts into the board's holes, for the pose methods and the
envelope alike.  For a bent pin the tip is not below where the pin crosses plane A (truth.json's
``plane_a_crossings_mm``, what line L sees): a method that measures at plane A is charged the
lean's offset, |y_tip| tan(tilt) (docs/specs.md, "Bent pins").
"""

from __future__ import annotations

import numpy as np

from pipeline.envelope import Layout

__all__ = ["max_error_statistic", "nan_bounds", "pitch_errors", "abs_stats"]


def max_error_statistic(errors_mm: np.ndarray, pin_names: list[str] | None = None) -> dict:
    """The papers' statistic over repeated trials.

    For each pin and coordinate, |mean| + 3 std of the error over the trials; ``max_error_mm`` is
    the largest over pins of the horizontal coordinates x and z, ``max_error_y_mm`` that of y.

    Parameters
    ----------
    errors_mm : array_like, shape (T, N, 3)
        Estimated minus true tip (x, y, z) of N pins over T >= 2 trials, mm (the tips, not the
        plane-A crossings, also for bent pins).
    pin_names : list of str, optional
        The N pins' names (default ``P1``, ``P2``, ...).

    Returns
    -------
    dict
        ``max_error_mm``: the largest |mean| + 3 std over pins of x and z, mm; ``max_error_y_mm``:
        that of y, mm; ``per_pin``: per pin ``pin`` (its name), ``mean_mm``, ``std_mm`` (ddof 1) and
        ``bound_mm`` (|mean| + 3 std), each a list (x, y, z), mm.

    Raises
    ------
    ValueError
        ``errors_mm`` is not (T, N, 3) with T >= 2 (the spread needs two trials).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.evaluate import max_error_statistic
    >>> errors = np.array([[[0.01, 0.002, -0.02]], [[-0.01, 0.0, 0.0]], [[0.0, 0.001, 0.02]]])  # 3 trials, 1 pin
    >>> stats = max_error_statistic(errors, ["P1"])
    >>> stats["max_error_mm"], stats["max_error_y_mm"]  # z: |0| + 3 * 0.02; y: 0.001 + 3 * 0.001
    (0.06, 0.004)
    >>> stats["per_pin"][0]["bound_mm"]
    [0.03, 0.004, 0.06]
    """
    errors = np.asarray(errors_mm, float)
    if errors.ndim != 3 or errors.shape[2] != 3 or errors.shape[0] < 2:
        raise ValueError(f"errors must be (T >= 2, N, 3), got {errors.shape}")
    mean = errors.mean(axis=0)
    std = errors.std(axis=0, ddof=1)
    bound = np.abs(mean) + 3 * std
    names = pin_names or [f"P{i + 1}" for i in range(errors.shape[1])]
    return {
        "max_error_mm": float(bound[:, [0, 2]].max()),
        "max_error_y_mm": float(bound[:, 1].max()),
        "per_pin": [
            {"pin": name, "mean_mm": m.tolist(), "std_mm": s.tolist(), "bound_mm": b.tolist()}
            for name, m, s, b in zip(names, mean, std, bound)
        ],
    }


def nan_bounds(errors_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pin and coordinate mean, std (ddof 1) and |mean| + 3 std over the trials that have the
    value (NaN where a trial has none); NaN where fewer than 2 trials have it.

    Parameters
    ----------
    errors_mm : array_like, shape (T, N, C)
        Errors of N pins in C coordinates over T trials, mm; NaN for missing values.

    Returns
    -------
    mean, std, bound : ndarray, shape (N, C) each
        Mean, standard deviation (ddof 1) and |mean| + 3 std over the finite values, mm.

    Examples
    --------
    The second coordinate has a value in one trial only, too few for a spread:

    >>> import numpy as np
    >>> from rig.evaluate import nan_bounds
    >>> mean, std, bound = nan_bounds([[[0.01, np.nan]], [[-0.01, 0.02]], [[0.0, np.nan]]])
    >>> std, bound
    (array([[0.01,  nan]]), array([[0.03,  nan]]))
    """
    e = np.asarray(errors_mm, float)
    mean, std = np.full(e.shape[1:], np.nan), np.full(e.shape[1:], np.nan)
    for j, i in np.ndindex(*e.shape[1:]):
        v = e[:, j, i][np.isfinite(e[:, j, i])]
        if len(v) >= 2:
            mean[j, i], std[j, i] = v.mean(), v.std(ddof=1)
    return mean, std, np.abs(mean) + 3 * std


def pitch_errors(layout: Layout, centres_xz: np.ndarray, pitch_mm: float, rtol: float = 1e-3) -> np.ndarray:
    """e = k - pitch over every pair of pins adjacent in a row (same nominal z, nominal distance
    equal to the pitch); NaN where a pin has no estimate.

    Parameters
    ----------
    layout : pipeline.envelope.Layout
        The nominal layout (:func:`rig.evaluate.layout_of`): which pins are adjacent in a row.
    centres_xz : ndarray, shape (N, 2)
        Estimated pin centres (x, z), mm; NaN for a pin without an estimate.
    pitch_mm : float
        The row pitch, mm (:func:`rig.evaluate.row_pitch_mm`).
    rtol : float, optional
        Relative tolerance of "nominal distance equal to the pitch".

    Returns
    -------
    ndarray, shape (P,)
        k - pitch, mm, for each of the P adjacent pairs (in the order of the pairs' indices), where k
        is the estimated distance between the pair's centres.

    Examples
    --------
    The 2-pin part's pins share a row 10.5 mm apart; one centre is found 10 um off along x:

    >>> import numpy as np
    >>> from rig.core import load_component
    >>> from rig.evaluate import layout_of, pitch_errors
    >>> layout = layout_of(load_component("table1-2pin"))
    >>> np.round(pitch_errors(layout, np.array([[6.01, 8.0], [-4.5, 8.0]]), 10.5), 6)
    array([0.01])
    """
    p = layout.centres_xz
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    same_row = np.isclose(p[:, None, 1], p[None, :, 1])
    i, j = np.nonzero(np.triu(same_row & np.isclose(d, pitch_mm, rtol=rtol), 1))
    return np.linalg.norm(centres_xz[i] - centres_xz[j], axis=1) - pitch_mm


def abs_stats(values: np.ndarray) -> dict:
    """mean, std (ddof 0), max, min and n of the finite values; ``{"n": 0}`` when there are none.

    The values are taken as given (signed): pass ``np.abs(values)`` for statistics of magnitudes.

    Parameters
    ----------
    values : array_like
        Any shape; NaN and inf are left out.

    Returns
    -------
    dict
        ``mean``, ``std``, ``max``, ``min`` (float, in the values' unit) and ``n`` (int, the count of
        finite values); only ``n`` when it is 0.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.evaluate import abs_stats
    >>> abs_stats([0.5, -1.5, np.nan])
    {'mean': -0.5, 'std': 1.0, 'max': 0.5, 'min': -1.5, 'n': 2}
    >>> abs_stats([np.nan])
    {'n': 0}
    """
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return {"n": 0}
    return {
        "mean": float(v.mean()),
        "std": float(v.std()),
        "max": float(v.max()),
        "min": float(v.min()),
        "n": int(len(v)),
    }
