"""Paper 000's simulation study (its section 3) in analytic mode, with our estimators and the CRB.

The study is a set of Monte-Carlo cells.  A cell is one scenario (pins, views, image noise, edge
quantisation, angle error); every estimator of the cell runs on the same simulated trials, so
the curves of one figure differ by the estimators and not by sampling noise.  Every cell uses the
run's seed for its per-trial generators (:func:`rig.sim.trial_rng`): cells are independent of
the order and the process they run in, and the default scenario is one cell shared by Figs. 4-8.

The estimators are named by their series labels (:func:`run_series`): ``noniterative`` and
``iterative-M<m>`` (``iterative`` is M = 10) are the paper's; ``joint`` and ``map`` are ours, run with
the rig's runout modelled as a per-view nuisance (``model_runout=True`` of
:func:`rig.evaluate.run_estimator`): runout moves every pin of a view together, so it is correlated
noise, and weighting it properly is what lets the fits reach the Cramer-Rao bound; the machine knows
its runout amplitude from calibration as it knows its drive's angle-error model (the MAP prior).

Beside the estimators each cell carries three bounds on the tip covariance
(:func:`pipeline.bounds.tip_crb`), averaged over the true geometries of its first trials:
``crb-joint`` (view angles free: what the joint fit can reach), ``crb-map`` (the Bayesian bound with
the angle prior that the MAP fit uses) and ``crb-known`` (angles known exactly).
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from multiprocessing import get_context

import numpy as np

from pipeline.bounds import tip_crb
from pipeline.pose import PoseFit, PoseFits
from rig.core import (
    TABLE2_PINS,
    TABLE2_VIEWS,
    Interrupted,
    load_component,
    load_rig,
    progress_bar,
)
from rig.evaluate import max_error_statistic, run_estimator
from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

from ._bench import time_solves

__all__ = [
    "FIG4_ANGLE_ERRORS",
    "ANGLE_ERRORS",
    "ITERATIONS",
    "BASE_ESTIMATORS",
    "FIG4_ESTIMATORS",
    "BOUNDS",
    "BOUND_TRIALS",
    "FigureSpec",
    "FIGURES",
    "CellSpec",
    "DEFAULT_CELL",
    "Plan",
    "reduced_plan",
    "scenario_of",
    "run_series",
    "run_study_cell",
    "run_plan",
]

FIG4_ANGLE_ERRORS = tuple(round(0.05 * k, 2) for k in range(1, 11))


ANGLE_ERRORS = (0.05, 0.2, 0.35, 0.5)


ITERATIONS = (2, 3, 5)  # M of Fig. 4 besides 1 (non-iterative) and 10 (the default)


BASE_ESTIMATORS = ("noniterative", "iterative", "joint", "map")


FIG4_ESTIMATORS = ("noniterative",) + tuple(f"iterative-M{m}" for m in ITERATIONS) + ("iterative", "joint", "map")


BOUNDS = ("crb-joint", "crb-map", "crb-known")


BOUND_TRIALS = 64  # trial geometries the bounds are averaged over


BATCH_TRIALS = 250  # trials each estimator solves together (pipeline.pose batches)


@dataclass(frozen=True)
class FigureSpec:
    """One figure of the study: a parameter swept over levels, each against the angle error."""

    name: str
    title: str
    parameter: str | None  # field of CellSpec swept (None: Fig. 4, the angle error only)
    label: str  # axis label of the parameter, with its unit
    levels: tuple
    estimators: tuple[str, ...] = BASE_ESTIMATORS


FIGURES = (
    FigureSpec("fig4", "Fig. 4: outer iterations M", None, "", (None,), FIG4_ESTIMATORS),
    FigureSpec("fig5", "Fig. 5: image noise", "noise_um", "image noise amplitude (µm)", (0.3, 0.6, 1.2, 2.4)),
    FigureSpec("fig6", "Fig. 6: edge quantisation", "quantisation_px", "edge quantisation (px)", (0.1, 0.2, 0.5, 1.0)),
    FigureSpec("fig7", "Fig. 7: pin count", "pins", "pins", (2, 3, 4, 5, 6, 7, 8)),
    FigureSpec("fig8", "Fig. 8: views", "views", "views over 360°", (4, 6, 8, 12)),
)


@dataclass(frozen=True)
class CellSpec:
    """A scenario of the study (paper 000, Table 1 defaults)."""

    pins: int = 4
    views: int = 8
    noise_um: float = 1.2
    quantisation_px: float = 0.2
    angle_error_deg: float = 0.5

    @property
    def key(self) -> str:
        return (
            f"{self.pins}pin-{self.views}view-noise{self.noise_um:g}-q{self.quantisation_px:g}"
            f"-A{self.angle_error_deg:g}"
        )


DEFAULT_CELL = CellSpec()


@dataclass(frozen=True)
class Plan:
    """What one run of the experiment computes.

    Parameters
    ----------
    trials : int, optional
        Monte-Carlo trials per cell (default 2000, as the paper).
    seed : int, optional
        The run's seed, shared by every cell.
    timing_trials : int, optional
        Solves timed per Table-2 cell.
    rig : str, optional
        A rig name in scenes/rigs or a path.
    fig4_angle_errors : tuple of float, optional
        Angle error amplitudes A of Fig. 4, deg.
    angle_errors : tuple of float, optional
        Angle error amplitudes A of Figs. 5-8, deg.
    levels : dict, optional
        Figure name -> the levels of its parameter (noise in um, quantisation in px, pins, views).
    table2_pins, table2_views : tuple of int, optional
        The pin and view counts of Table 2.

    Examples
    --------
    >>> from rig.experiments import FIGURES, Plan
    >>> plan = Plan()
    >>> plan.trials, len(plan.cells())  # distinct cells over Figs. 4-8
    (2000, 70)
    >>> [level for level, angle, cell in plan.figure_cells(FIGURES[3]) if angle == 0.5]  # Fig. 7: pins
    [2, 3, 4, 5, 6, 7, 8]
    """

    trials: int = 2000
    seed: int = 0
    timing_trials: int = 200
    rig: str = "default"
    fig4_angle_errors: tuple[float, ...] = FIG4_ANGLE_ERRORS
    angle_errors: tuple[float, ...] = ANGLE_ERRORS
    levels: dict = field(default_factory=lambda: {f.name: f.levels for f in FIGURES})
    table2_pins: tuple[int, ...] = TABLE2_PINS
    table2_views: tuple[int, ...] = TABLE2_VIEWS

    def figure_angle_errors(self, figure: FigureSpec) -> tuple[float, ...]:
        return self.fig4_angle_errors if figure.parameter is None else self.angle_errors

    def figure_cells(self, figure: FigureSpec):
        """(level, angle error, CellSpec) of every point of a figure."""
        for level in self.levels[figure.name]:
            for angle in self.figure_angle_errors(figure):
                cell = replace(DEFAULT_CELL, angle_error_deg=angle)
                if figure.parameter is not None:
                    cell = replace(cell, **{figure.parameter: level})
                yield level, angle, cell

    def cells(self) -> dict[CellSpec, tuple[str, ...]]:
        """Every distinct cell with the union of the estimators its figures need."""
        out: dict[CellSpec, set] = {}
        for figure in FIGURES:
            for _, _, cell in self.figure_cells(figure):
                out.setdefault(cell, set()).update(figure.estimators)
        order = {name: i for i, name in enumerate(FIG4_ESTIMATORS)}
        return {cell: tuple(sorted(names, key=order.get)) for cell, names in out.items()}


def reduced_plan(trials: int = 20, seed: int = 0, timing_trials: int = 5) -> Plan:
    """A smoke run: every figure at its default level only and two angle errors (two cells).

    Parameters
    ----------
    trials : int, optional
        Monte-Carlo trials per cell.
    seed : int, optional
        The run's seed.
    timing_trials : int, optional
        Solves timed per Table-2 cell (2 and 8 pins, 3 and 8 views).

    Returns
    -------
    Plan

    Examples
    --------
    ``rig experiment paper-000 --out DIR --reduced`` runs this plan:

    >>> from rig.experiments import reduced_plan
    >>> plan = reduced_plan(trials=20)
    >>> [cell.key for cell in plan.cells()]
    ['4pin-8view-noise1.2-q0.2-A0.05', '4pin-8view-noise1.2-q0.2-A0.5']
    >>> plan.table2_pins, plan.table2_views
    ((2, 8), (3, 8))
    """
    levels = {f.name: (None,) if f.parameter is None else (getattr(DEFAULT_CELL, f.parameter),) for f in FIGURES}
    return Plan(
        trials=trials,
        seed=seed,
        timing_trials=timing_trials,
        fig4_angle_errors=(0.05, 0.5),
        angle_errors=(0.05, 0.5),
        levels=levels,
        table2_pins=(2, 8),
        table2_views=(3, 8),
    )


def scenario_of(cell: CellSpec, rig_name: str = "default") -> Scenario:
    return Scenario.from_specs(
        load_component(f"table1-{cell.pins}pin"),
        load_rig(rig_name),
        angle_error_deg=cell.angle_error_deg,
        views=cell.views,
        noise_um=cell.noise_um,
        quantisation_px=cell.quantisation_px,
    )


def run_series(label: str, scenario: Scenario, observations_uv, commanded_rad, calibration) -> PoseFit | PoseFits:
    """The estimator of a series label on one trial, or on a batch (``(T, K, N, 2)`` observations):
    ``iterative-M<m>`` is the paper's loop with M = m, any other label
    :func:`rig.evaluate.run_estimator`'s estimator of that name with the runout modelled."""
    if label.startswith("iterative-M"):
        m = int(label.removeprefix("iterative-M"))
        return run_estimator("iterative", scenario, observations_uv, commanded_rad, calibration, outer_iterations=m)
    return run_estimator(label, scenario, observations_uv, commanded_rad, calibration, model_runout=True)


def _error_stats(errors: np.ndarray) -> dict:
    stats = max_error_statistic(errors)
    std = errors.std(axis=0, ddof=1)
    rms = np.sqrt(np.mean(errors**2, axis=0))
    return {
        "max_error_mm": stats["max_error_mm"],
        "max_std_mm": float(std[:, [0, 2]].max()),
        "max_rms_mm": float(rms[:, [0, 2]].max()),
        "mean_mm": errors.mean(axis=0).tolist(),
        "std_mm": std.tolist(),
        "rms_mm": rms.tolist(),
    }


def run_study_cell(
    cell: CellSpec, estimators: tuple[str, ...], trials: int, seed: int, rig_name: str = "default"
) -> dict:
    """Run every estimator on the same ``trials`` trials of a cell and compute its bounds.

    The trials are simulated and solved :data:`BATCH_TRIALS` at a time (each estimator's batched
    solve gives every trial the answer it gets alone, to round-off).

    Returns
    -------
    dict with ``estimators`` (label -> error statistics, mm) and ``bounds`` (name -> per-pin sigma
    (N, 3) and 3 sigma of the worst pin and horizontal coordinate, mm); no timings, so that a
    rerun gives identical numbers.
    """
    scenario = scenario_of(cell, rig_name)
    calibration = rig_calibration(scenario.rig)
    n_pins = len(scenario.component.pins)
    errors = {label: np.empty((trials, n_pins, 3)) for label in estimators}
    sigma_px, runout_mm = scenario.image_sigma_px(), scenario.runout_sigma_mm()
    prior_sigma = scenario.angle_prior().sigma_rad
    covariances = {name: np.zeros((n_pins, 3, 3)) for name in BOUNDS}
    n_bound = min(trials, BOUND_TRIALS)
    for start in range(0, trials, BATCH_TRIALS):
        batch = range(start, min(start + BATCH_TRIALS, trials))
        sims = [simulate_trial(scenario, trial_rng(seed, t)) for t in batch]
        observations = np.stack([sim.observations_uv for sim in sims])
        commanded = np.stack([sim.commanded_rad for sim in sims])
        true_tips = np.stack([sim.tips_mm for sim in sims])
        for label in estimators:
            fits = run_series(label, scenario, observations, commanded, calibration)
            if not fits.ok.all():
                fits[int(np.argmin(fits.ok))]  # raises that trial's ValueError
            errors[label][batch] = fits.tips_mm - true_tips
        for t, sim in zip(batch, sims):
            if t < n_bound:
                geometry = (calibration, sim.tips_mm, sim.true_view_angles_rad, sigma_px)
                covariances["crb-joint"] += tip_crb(*geometry, None, runout_mm)
                covariances["crb-map"] += tip_crb(*geometry, prior_sigma, runout_mm)
                covariances["crb-known"] += tip_crb(*geometry, 0.0, runout_mm)
    bounds = {}
    for name, cov in covariances.items():
        sigma = np.sqrt(np.diagonal(cov / n_bound, axis1=1, axis2=2))
        bounds[name] = {
            "sigma_mm": sigma.tolist(),
            "max_sigma_mm": float(sigma[:, [0, 2]].max()),
            "three_sigma_mm": float(3 * sigma[:, [0, 2]].max()),
        }
    return {
        "cell": cell.__dict__ | {"key": cell.key},
        "trials": trials,
        "seed": seed,
        "obs_sigma_px": sigma_px,
        "runout_sigma_mm": runout_mm,
        "estimators": {label: _error_stats(e) for label, e in errors.items()},
        "bounds": bounds,
    }


def _task(kind: str, args: tuple):
    """Entry point of a worker process."""
    if kind == "cell":
        return run_study_cell(*args)
    return time_solves(*args)


def _cost(kind: str, args) -> float:
    """Rough relative cost of a task, to start the longest first."""
    if kind == "cell":
        cell, estimators, trials = args[:3]
        per_trial = sum(2.0 if e.startswith("iterative") else 1.0 for e in estimators)
        return trials * per_trial * (0.5 + cell.pins * cell.views / 64)
    pins, views, trials = args[:3]
    return trials * 5.0 * (0.5 + pins * views / 64)


def run_plan(plan: Plan, workers: int | None = None, progress: bool = False) -> dict:
    """Compute every cell and the Table-2 timings of a plan, in parallel processes.

    Parameters
    ----------
    plan : Plan
        What to compute.
    workers : int, optional
        Processes (default: every core); 1 runs in this process.
    progress : bool, optional
        Show a progress bar of the trials on stderr (when it is a terminal).

    Returns
    -------
    dict
        ``cells`` (key -> :func:`run_study_cell` result: ``estimators``, label -> error statistics,
        mm; ``bounds``, name -> per-pin sigma, mm), ``table2`` ("PxV" -> estimator -> solve-time
        spread, ms), ``wall_s`` and ``workers``.

    Raises
    ------
    rig.core.SpecError
        The plan's rig cannot be loaded.

    Examples
    --------
    :func:`run_paper000` (``rig experiment paper-000``) computes its plan this way; a tiny one, in
    this process:

    >>> from rig.experiments import reduced_plan, run_plan
    >>> run = run_plan(reduced_plan(trials=2, timing_trials=1), workers=1)
    >>> sorted(run["cells"]), sorted(run["table2"])
    (['4pin-8view-noise1.2-q0.2-A0.05', '4pin-8view-noise1.2-q0.2-A0.5'], ['2x3', '2x8', '8x3', '8x8'])
    >>> cell = run["cells"]["4pin-8view-noise1.2-q0.2-A0.5"]
    >>> sorted(cell["bounds"]), len(cell["estimators"])
    (['crb-joint', 'crb-known', 'crb-map'], 7)
    """
    workers = workers or os.cpu_count() or 1
    tasks = [
        ("cell", (cell, estimators, plan.trials, plan.seed, plan.rig)) for cell, estimators in plan.cells().items()
    ]
    tasks.sort(key=lambda t: -_cost(*t))
    tasks += [
        ("timing", (p, v, plan.timing_trials, plan.seed, plan.rig)) for p in plan.table2_pins for v in plan.table2_views
    ]
    cells, table2 = {}, {}
    start = time.perf_counter()
    bar = progress_bar(sum(t[1][2] for t in tasks), "paper-000", enabled=progress)

    def collect(task, result):
        kind, args = task
        if kind == "cell":
            cells[args[0].key] = result
        else:
            table2[f"{args[0]}x{args[1]}"] = result
        bar.update(args[2])

    with bar:
        if workers == 1:
            for task in tasks:
                collect(task, _task(*task))
        else:
            pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"))
            try:
                futures = {pool.submit(_task, *task): task for task in tasks}
                for future in as_completed(futures):
                    collect(futures[future], future.result())
            except Interrupted:
                # a stop signal: no waiting for the cells in flight (the command ends the processes)
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown()
    return {"cells": cells, "table2": table2, "wall_s": time.perf_counter() - start, "workers": workers}
