"""Scoring estimates against ground truth: the papers' error statistic."""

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
    errors_mm : (T, N, 3) errors of N pins over T trials

    Returns
    -------
    dict with max_error_mm, max_error_y_mm and per_pin (mean_mm, std_mm, bound_mm per x, y, z)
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
    errors_mm : (T, N, C) errors, mm, NaN for missing values

    Returns
    -------
    mean, std, bound : (N, C) each, mm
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
    equal to the pitch); NaN where a pin has no estimate."""
    p = layout.centres_xz
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    same_row = np.isclose(p[:, None, 1], p[None, :, 1])
    i, j = np.nonzero(np.triu(same_row & np.isclose(d, pitch_mm, rtol=rtol), 1))
    return np.linalg.norm(centres_xz[i] - centres_xz[j], axis=1) - pitch_mm


def abs_stats(values: np.ndarray) -> dict:
    """mean, std (ddof 0), max, min and n of the finite values; ``{"n": 0}`` when there are none."""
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
