"""Sweep layer: a grid of cells and trials run on a Dask cluster, and its tables."""

from ._run import run_sweep
from ._spec import load_sweep
from ._tables import TIMING_COLUMNS

__all__ = ["run_sweep", "load_sweep", "TIMING_COLUMNS"]
