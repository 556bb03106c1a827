"""Sweep layer: a grid of cells and trials run on a Dask cluster, and its tables; the error budget."""

from ._budget import (
    SOURCES,
    Source,
    budget_chart_png,
    budget_metrics,
    ideal_specs,
    run_budget,
    source_specs,
    stated_specs,
    toml_text,
)
from ._run import run_sweep
from ._spec import load_sweep
from ._tables import TIMING_COLUMNS

__all__ = [
    "run_sweep",
    "load_sweep",
    "TIMING_COLUMNS",
    "Source",
    "SOURCES",
    "ideal_specs",
    "stated_specs",
    "source_specs",
    "toml_text",
    "budget_metrics",
    "run_budget",
    "budget_chart_png",
]
