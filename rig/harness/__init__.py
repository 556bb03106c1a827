"""Harness layer: jobs built from rendering and evaluation: validate, regress, the render and
edge checks, analytic cells, occlusion jobs and the envelope study.
"""

from ._analytic import BATCH_TRIALS, run_cell, simulate_payload, solve_trials
from ._check_edges import check_edges
from ._check_render import SHINY_ROUGHNESS, area_sum_edge, check_render, check_shiny, measure
from ._envelope_study import line_edges_from_truth, run_study
from ._occlusion import occlusion_payload, polar_plot_png, render_check
from ._regress import (
    METHODS,
    Tolerance,
    baseline_payload,
    load_baseline,
    make_baseline,
    metrics,
    regress,
)
from ._validate import format_tables, validate_payload

__all__ = [
    "BATCH_TRIALS",
    "run_cell",
    "solve_trials",
    "simulate_payload",
    "check_edges",
    "area_sum_edge",
    "measure",
    "check_render",
    "SHINY_ROUGHNESS",
    "check_shiny",
    "line_edges_from_truth",
    "run_study",
    "occlusion_payload",
    "polar_plot_png",
    "render_check",
    "METHODS",
    "Tolerance",
    "make_baseline",
    "baseline_payload",
    "load_baseline",
    "metrics",
    "regress",
    "validate_payload",
    "format_tables",
]
