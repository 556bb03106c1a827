"""A sweep's tables, rebuilt from its results files: the tidy trial table and the per-cell summaries.

``trials``: one row per (cell, trial, method) (columns in docs/commands/sweep.md);
``cells``: per (cell, method) the papers' statistic over the ok trials (max over pins of |mean| +
3 std in x and z, and in y), the failures and their reasons, median times, and for the envelope
the statistics of |e| = |k - pitch|.
"""

from __future__ import annotations

import json
from collections import Counter

import numpy as np

from rig.core import json_line
from rig.evaluate import abs_stats, max_error_statistic, nan_bounds

from ._spec import Sweep

__all__ = ["TIMING_COLUMNS", "INT_AXES", "trial_table", "bound_statistic", "cell_summaries", "cells_frame"]

TIMING_COLUMNS = ("render_s", "features_ms", "fit_ms", "envelope_ms", "task_s", "worker")


INT_AXES = ("bit_depth", "spp", "pins", "views")


def _axis_columns(sweep: Sweep) -> list[str]:
    """The override axes that get a column of their own (component, pins and method always have one)."""
    return [a for a in sweep.axes if a not in ("method", "pins", "component")]


def _json_or_empty(value) -> str:
    return "" if value is None else json_line(value)


def trial_table(sweep: Sweep, results: dict):
    """The tidy table of every results file's rows, sorted by cell, trial and the cell's method order.

    Parameters
    ----------
    results : (cell, trial) -> the trial's result (one of :func:`rig.sweep._task.run_trials`)

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd  # deferred: 0.4 s to import, only the tables need it

    axes = _axis_columns(sweep)
    records = []
    for cell in sweep.cells:
        values = cell.axis_values()
        for t in range(sweep.spec.trials):
            result = results.get((cell.index, t))
            if result is None:
                continue
            by_method = {r["method"]: r for r in result["rows"]}
            for method in cell.methods:
                r = by_method[method]
                records.append(
                    {
                        "cell": cell.index,
                        "cell_key": cell.key,
                        **{a: values[a] for a in axes},
                        "component": values["component"],
                        "pins": values["pins"],
                        "method": method,
                        "mode": sweep.spec.mode,
                        "trial": t,
                        "status": r["status"],
                        "error": r["error"] or "",
                        "reason": r.get("reason") or "",
                        "max_abs_error_xz_mm": r["max_abs_error_xz_mm"],
                        "max_abs_error_y_mm": r["max_abs_error_y_mm"],
                        "errors_mm": _json_or_empty(r["errors_mm"]),
                        "pitch_errors_mm": _json_or_empty(r["pitch_errors_mm"]),
                        "render_s": r["render_s"],
                        "features_ms": r["features_ms"],
                        "fit_ms": r["fit_ms"],
                        "envelope_ms": r["envelope_ms"],
                        "task_s": result["task_s"],
                        "worker": result["worker"],
                    }
                )
    columns = [
        "cell",
        "cell_key",
        *axes,
        "component",
        "pins",
        "method",
        "mode",
        "trial",
        "status",
        "error",
        "reason",
        "max_abs_error_xz_mm",
        "max_abs_error_y_mm",
        "errors_mm",
        "pitch_errors_mm",
        *TIMING_COLUMNS,
    ]
    table = pd.DataFrame.from_records(records, columns=columns)
    for name in ("cell", "trial", *[a for a in INT_AXES if a in table.columns]):
        table[name] = table[name].astype("int64")
    for name in (
        "max_abs_error_xz_mm",
        "max_abs_error_y_mm",
        "render_s",
        "features_ms",
        "fit_ms",
        "envelope_ms",
        "task_s",
    ):
        table[name] = table[name].astype("float64")
    return table


def bound_statistic(errors_mm: np.ndarray) -> tuple[float | None, float | None]:
    """The papers' statistic over trials, NaN-aware: per pin and coordinate |mean| + 3 std (ddof 1)
    over the trials that have that value (at least 2); the largest in x and z, and in y (None when
    none is defined).

    Parameters
    ----------
    errors_mm : (T, N, 3) per-pin errors, frame R, mm (NaN where a trial has no value)
    """
    e = np.asarray(errors_mm, float)
    if np.isfinite(e).all() and len(e) >= 2:  # the very numbers of rig simulate and rig score
        s = max_error_statistic(e)
        return s["max_error_mm"], s["max_error_y_mm"]
    bound = nan_bounds(e)[2]
    xz, y = bound[:, [0, 2]], bound[:, 1]
    return (
        float(np.nanmax(xz)) if np.isfinite(xz).any() else None,
        float(np.nanmax(y)) if np.isfinite(y).any() else None,
    )


def _reasons(failed) -> dict:
    """Failure reason -> count: the estimator's failure code where it gives one, else the error message."""
    return dict(Counter(r if r else e for r, e in zip(failed["reason"], failed["error"])))


def _median(values) -> float | None:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if len(v) else None


def cell_summaries(sweep: Sweep, table) -> list[dict]:
    """Per (cell, method) of the table: the fields of ``cells.json`` (docs/commands/sweep.md)."""
    axes = _axis_columns(sweep)
    out = []
    for cell in sweep.cells:
        values = cell.axis_values()
        for method in cell.methods:
            rows = table[(table["cell"] == cell.index) & (table["method"] == method)]
            ok = rows[rows["status"] == "ok"]
            entry = {
                "cell": cell.index,
                "cell_key": cell.key,
                **{a: values[a] for a in axes},
                "component": values["component"],
                "pins": values["pins"],
                "method": method,
                "trials": int(len(rows)),
                "ok": int(len(ok)),
                "failures": int(len(rows) - len(ok)),
                "failure_reasons": _reasons(rows[rows["status"] != "ok"]),
            }
            if len(ok) >= 2:
                errors = np.array(
                    [[[np.nan if x is None else x for x in pin] for pin in json.loads(s)] for s in ok["errors_mm"]],
                    float,
                )
                entry["max_error_mm"], entry["max_error_y_mm"] = bound_statistic(errors)
            else:
                entry["max_error_mm"] = entry["max_error_y_mm"] = None
            entry["median_task_s"] = _median(rows["task_s"])
            entry["median_fit_ms"] = _median(rows["fit_ms"])
            if method == "envelope":
                e = [abs(x) for s in ok["pitch_errors_mm"] if s for x in json.loads(s) if x is not None]
                entry["abs_pitch_error_mm"] = abs_stats(np.asarray(e, float))
            out.append(entry)
    return out


def cells_frame(summaries: list[dict]):
    """``cells.csv``: the summaries with the failure reasons and pitch statistics as JSON strings."""
    import pandas as pd  # deferred: 0.4 s to import, only the tables need it

    flat = [
        {
            **s,
            "failure_reasons": json_line(s["failure_reasons"]),
            **({"abs_pitch_error_mm": json_line(s["abs_pitch_error_mm"])} if "abs_pitch_error_mm" in s else {}),
        }
        for s in summaries
    ]
    return pd.DataFrame.from_records(flat)
