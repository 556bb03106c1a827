"""Experiments layer: the paper reproductions (paper 000's figures and Table 2) and the solve-time bench."""

from ._bench import run_bench
from ._paper000 import BOUNDS, FIGURES, Plan, reduced_plan, run_plan
from ._run import run_paper000

__all__ = ["run_bench", "BOUNDS", "FIGURES", "Plan", "reduced_plan", "run_plan", "run_paper000"]
