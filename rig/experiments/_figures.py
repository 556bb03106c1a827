"""Outputs of the paper-000 experiment: figure PNG/CSV/JSON, Table 2, and the checked claims.

Every file is written atomically (:func:`rig.core.write_bytes_atomic`).  The figure files hold no timings, so a rerun
with the same seed writes them byte for byte identical whatever the number of workers.
"""

from __future__ import annotations

import csv
import io

import numpy as np

from rig.core import PAPER_TABLE2_MS, TABLE2_VIEWS, figure_png, pyplot, write_bytes_atomic, write_json_atomic

from ._paper000 import BOUNDS, FigureSpec, Plan

__all__ = [
    "SERIES_LABELS",
    "PLOTTED_BOUNDS",
    "TOLERANCE",
    "FigureData",
    "bound_checks",
    "write_figure",
    "table2_rows",
    "write_table2",
]

SERIES_LABELS = {
    "noniterative": "non-iterative (M=1)",
    "iterative-M2": "iterative M=2",
    "iterative-M3": "iterative M=3",
    "iterative-M5": "iterative M=5",
    "iterative": "iterative M=10 (paper)",
    "joint": "joint (ours)",
    "map": "MAP (ours)",
    "crb-joint": "CRB, angles free (3σ)",
    "crb-map": "Bayesian CRB, angle prior (3σ)",
    "crb-known": "CRB, angles known (3σ)",
}


PLOTTED_BOUNDS = ("crb-joint", "crb-map")


TOLERANCE = 0.05  # the 5 %


class FigureData:
    """The points of one figure: series x level x angle error, from the computed cells."""

    def __init__(self, plan: Plan, figure: FigureSpec, cells: dict):
        self.figure = figure
        self.levels = list(plan.levels[figure.name])
        self.angles = list(plan.figure_angle_errors(figure))
        self.cells = {(level, angle): cells[cell.key] for level, angle, cell in plan.figure_cells(figure)}
        self.series = list(figure.estimators) + list(BOUNDS)

    def cell(self, level, angle) -> dict:
        return self.cells[(level, angle)]

    def value(self, series: str, level, angle) -> float:
        """The plotted value, mm: |m| + 3 sigma for an estimator, 3 sigma for a bound."""
        cell = self.cell(level, angle)
        if series in BOUNDS:
            return cell["bounds"][series]["three_sigma_mm"]
        return cell["estimators"][series]["max_error_mm"]

    def curve(self, series: str, level) -> np.ndarray:
        return np.array([self.value(series, level, a) for a in self.angles])

    def across_levels(self, series: str, angle) -> np.ndarray:
        return np.array([self.value(series, level, angle) for level in self.levels])

    def rows(self) -> list[dict]:
        out = []
        for level in self.levels:
            for angle in self.angles:
                cell = self.cell(level, angle)
                for series in self.series:
                    if series in BOUNDS:
                        b = cell["bounds"][series]
                        value, spread, rms = b["three_sigma_mm"], b["max_sigma_mm"], ""
                    else:
                        e = cell["estimators"][series]
                        value, spread, rms = e["max_error_mm"], e["max_std_mm"], e["max_rms_mm"]
                    out.append(
                        {
                            "figure": self.figure.name,
                            "parameter": self.figure.parameter or "",
                            "level": "" if level is None else level,
                            "angle_error_deg": angle,
                            "series": series,
                            "max_error_mm": value,
                            "max_std_mm": spread,
                            "max_rms_mm": rms,
                        }
                    )
        return out


def bound_checks(data: FigureData) -> list[dict]:
    """Per point: joint std vs the CRB, MAP rms vs its Bayesian bound, MAP vs the paper's estimators.

    ``joint_ratio`` compares the worst std over pins and x, z with the worst bound sigma (the
    plotted quantities); ``joint_worst_element_ratio`` is the largest std / sigma of any single pin
    and coordinate (stricter, and noisier: a std from 2000 trials scatters by about 1.6 %).
    """
    out = []
    for level in data.levels:
        for angle in data.angles:
            cell = data.cell(level, angle)
            est, bnd = cell["estimators"], cell["bounds"]
            joint_sigma = np.asarray(bnd["crb-joint"]["sigma_mm"])[:, [0, 2]]
            map_sigma = np.asarray(bnd["crb-map"]["sigma_mm"])[:, [0, 2]]
            joint_std = np.asarray(est["joint"]["std_mm"])[:, [0, 2]]
            map_rms = np.asarray(est["map"]["rms_mm"])[:, [0, 2]]
            best_paper = min(est["noniterative"]["max_error_mm"], est["iterative"]["max_error_mm"])
            out.append(
                {
                    "level": level,
                    "angle_error_deg": angle,
                    "joint_ratio": est["joint"]["max_std_mm"] / bnd["crb-joint"]["max_sigma_mm"],
                    "joint_worst_element_ratio": float((joint_std / joint_sigma).max()),
                    "map_ratio": est["map"]["max_rms_mm"] / bnd["crb-map"]["max_sigma_mm"],
                    "map_worst_element_ratio": float((map_rms / map_sigma).max()),
                    "map_over_best_paper": est["map"]["max_error_mm"] / best_paper,
                }
            )
    return out


def _plot(data: FigureData) -> bytes:
    plt = pyplot()
    fig = data.figure
    styles = {"crb-joint": dict(color="black", ls="--"), "crb-map": dict(color="grey", ls=":")}
    colours = dict(zip(fig.estimators, plt.cm.tab10.colors))
    if fig.parameter is None:
        figure, ax = plt.subplots(figsize=(7, 4.5))
        axes = [ax]
        for series in list(fig.estimators) + list(PLOTTED_BOUNDS):
            ax.plot(
                data.angles,
                data.curve(series, None) * 1e3,
                marker="x" if series in BOUNDS else "o",
                ms=3,
                label=SERIES_LABELS[series],
                **styles.get(series, dict(color=colours.get(series))),
            )
        ax.set_xlabel("angle error amplitude A (deg)")
    else:
        figure, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        level_colours = plt.cm.viridis(np.linspace(0, 0.9, len(data.levels)))
        for level, colour in zip(data.levels, level_colours):
            axes[0].plot(
                data.angles,
                data.curve("iterative", level) * 1e3,
                color=colour,
                marker="o",
                ms=3,
                label=f"iterative, {fig.label} = {level:g}",
            )
            axes[0].plot(
                data.angles,
                data.curve("noniterative", level) * 1e3,
                color=colour,
                ls="--",
                label=f"non-iterative, {fig.label} = {level:g}",
            )
        axes[0].set_xlabel("angle error amplitude A (deg)")
        axes[0].set_title("(a) against the angle error")
        angle = data.angles[-1]
        for series in list(fig.estimators) + list(PLOTTED_BOUNDS):
            axes[1].plot(
                data.levels,
                data.across_levels(series, angle) * 1e3,
                marker="x" if series in BOUNDS else "o",
                ms=3,
                label=SERIES_LABELS[series],
                **styles.get(series, dict(color=colours.get(series))),
            )
        axes[1].set_xlabel(fig.label)
        axes[1].set_title(f"(b) against the {fig.label.split(' (')[0]} at A = {angle:g}°")
    for ax in axes:
        ax.set_ylabel("max error |m| + 3σ over pins, x and z (µm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_ylim(bottom=0)
    figure.suptitle(f"Paper 000 {fig.title} (analytic mode, default rig)")
    figure.tight_layout()
    return figure_png(figure, dpi=110, tight=False)


def _csv(rows: list[dict]) -> bytes:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue().encode()


def write_figure(out_dir, data: FigureData, plan: Plan) -> list:
    fig = data.figure
    rows = data.rows()
    payload = {
        "figure": fig.name,
        "title": fig.title,
        "parameter": fig.parameter,
        "levels": data.levels,
        "angle_errors_deg": data.angles,
        "trials": plan.trials,
        "seed": plan.seed,
        "statistic": "estimators: max over pins and x, z of |mean| + 3 std of the tip error over the trials; "
        "bounds: 3 x the largest sigma over pins and x, z",
        "series": {s: {str(level): data.curve(s, level).tolist() for level in data.levels} for s in data.series},
        "bound_checks": bound_checks(data),
        "cells": [data.cell(level, angle) for level in data.levels for angle in data.angles],
    }
    return [
        write_bytes_atomic(out_dir / f"{fig.name}.png", _plot(data)),
        write_bytes_atomic(out_dir / f"{fig.name}.csv", _csv(rows)),
        write_json_atomic(out_dir / f"{fig.name}.json", payload),
    ]


def table2_rows(table2: dict, plan: Plan) -> list[dict]:
    rows = []
    for pins in plan.table2_pins:
        for views in plan.table2_views:
            paper = PAPER_TABLE2_MS.get(pins)
            paper_ms = paper[TABLE2_VIEWS.index(views)] if paper and views in TABLE2_VIEWS else ""
            for estimator, stats in table2[f"{pins}x{views}"].items():
                rows.append(
                    {
                        "pins": pins,
                        "views": views,
                        "estimator": estimator,
                        "median_ms": stats["median"],
                        "p10_ms": stats["p10"],
                        "p90_ms": stats["p90"],
                        "paper_iterative_ms": paper_ms,
                    }
                )
    return rows


def _plot_table2(rows: list[dict], plan: Plan) -> bytes:
    plt = pyplot()
    figure, ax = plt.subplots(figsize=(7, 4.5))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(plan.table2_pins)))
    for pins, colour in zip(plan.table2_pins, colours):
        for estimator, ls in (("iterative", "-"), ("joint", "--")):
            pts = [(r["views"], r["median_ms"]) for r in rows if r["pins"] == pins and r["estimator"] == estimator]
            ax.plot(*zip(*pts), color=colour, ls=ls, marker="o", ms=3, label=f"{estimator}, {pins} pins")
        paper = [
            (r["views"], r["paper_iterative_ms"])
            for r in rows
            if r["pins"] == pins and r["estimator"] == "iterative" and r["paper_iterative_ms"] != ""
        ]
        if paper:
            ax.plot(*zip(*paper), color=colour, ls=":", label=f"paper (MATLAB), {pins} pins")
    ax.set_yscale("log")
    ax.set_xlabel("views")
    ax.set_ylabel("median time per solve (ms)")
    ax.set_title("Paper 000 Table 2: time per solve")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    figure.tight_layout()
    return figure_png(figure, dpi=110, tight=False)


def write_table2(out_dir, table2: dict, plan: Plan, machine: dict) -> list:
    rows = table2_rows(table2, plan)
    return [
        write_bytes_atomic(out_dir / "table2.csv", _csv(rows)),
        write_json_atomic(
            out_dir / "table2.json", {"timing_trials": plan.timing_trials, "rows": rows, "machine": machine}
        ),
        write_bytes_atomic(out_dir / "table2.png", _plot_table2(rows, plan)),
    ]
