"""Analytic Monte-Carlo cells: many simulated trials, one estimator run on batches of them and timed
(:func:`solve_trials`, also a ``rig sweep`` analytic task's solve)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from rig.core import UsageError, load_component, load_rig, progress_bar, software_versions
from rig.evaluate import ESTIMATORS, max_error_statistic, run_estimator
from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

__all__ = ["BATCH_TRIALS", "CellResult", "run_cell", "solve_trials", "simulate_payload"]

BATCH_TRIALS = 250  # trials solved together: large enough to amortise numpy's per-call overhead


@dataclass
class CellResult:
    """The trials of one cell: each trial's tip errors, solve time and convergence."""

    errors_mm: np.ndarray  # (T, N, 3)
    solve_ms: np.ndarray  # (T,) the wall time of each trial's batch over its trials
    converged: np.ndarray  # (T,) bool

    def summary(self, pin_names) -> dict:
        """The papers' statistic (:func:`rig.evaluate.max_error_statistic`), the median solve time
        per trial (batched) and the fraction of converged fits."""
        out = max_error_statistic(self.errors_mm, pin_names)
        out["ms_per_solve"] = float(np.median(self.solve_ms))
        out["converged_fraction"] = float(self.converged.mean())
        return out


def run_cell(
    scenario: Scenario, estimator: str, trials: int, seed: int, outer_iterations: int = 10, progress=None
) -> CellResult:
    """Monte-Carlo cell: ``trials`` independent trials, the estimator solving :data:`BATCH_TRIALS` at a time.

    ``progress`` is called with the number of trials completed since its last call.  Trial t is
    :func:`rig.sim.simulate_trial` of ``trial_rng(seed, t)``, so a cell's errors do not depend on
    the process or the order it runs in; a batched solve gives each trial the answer it gets alone
    (to round-off).  The estimator runs once on trial 0 before the timed runs, to warm its caches;
    each trial's solve time is its batch's wall time over the batch's trials (the single-solve
    latency is ``rig bench``'s).

    Parameters
    ----------
    scenario : rig.sim.Scenario
        The component on the rig with the study's overrides (:meth:`rig.sim.Scenario.from_specs`).
    estimator : str
        One of :data:`rig.evaluate.ESTIMATORS`.
    trials : int
        Number of trials T, at least 2.
    seed : int
        The run's seed.
    outer_iterations : int, optional
        Outer iterations M of the ``iterative`` fit (default 10).
    progress : callable, optional
        ``progress(n)``, called with the number of trials finished since its last call (after each
        batch).

    Returns
    -------
    CellResult
        ``errors_mm`` (T, N, 3): estimated minus true tips, mm; ``solve_ms`` (T,): each trial's
        share of its batch's wall time, ms; ``converged`` (T,) bool.  ``summary(pin_names)`` gives the papers' statistic
        (:func:`rig.evaluate.max_error_statistic`), ``ms_per_solve`` and ``converged_fraction``.

    Raises
    ------
    rig.core.UsageError
        Fewer than 2 trials (the statistic needs a spread), or an unknown estimator.
    ValueError
        A trial that cannot be fitted (:mod:`pipeline.pose`).

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.harness import run_cell
    >>> from rig.sim import Scenario
    >>> scenario = Scenario.from_specs(load_component("table1-2pin"), load_rig("default"))
    >>> cell = run_cell(scenario, "noniterative", trials=3, seed=0)
    >>> cell.errors_mm.shape, cell.converged.tolist()
    ((3, 2, 3), [True, True, True])
    >>> sorted(cell.summary(["P1", "P2"]))
    ['converged_fraction', 'max_error_mm', 'max_error_y_mm', 'ms_per_solve', 'per_pin']
    """
    if trials < 2:
        raise UsageError(f"trials must be at least 2, got {trials}")
    calibration = rig_calibration(scenario.rig)
    n_pins = len(scenario.component.pins)
    errors = np.empty((trials, n_pins, 3))
    solve_ms = np.empty(trials)
    converged = np.empty(trials, bool)
    first = simulate_trial(scenario, trial_rng(seed, 0))
    try:  # warm caches before timing; every trial of a cell has the first one's shape
        run_estimator(estimator, scenario, first.observations_uv, scenario.commanded_rad, calibration, outer_iterations)
    except ValueError as exc:  # too few views for the pins, say: no trial of the cell can be fitted
        raise UsageError(f"the {estimator} fit cannot solve this cell: {exc}") from exc
    for start in range(0, trials, BATCH_TRIALS):
        batch = range(start, min(start + BATCH_TRIALS, trials))
        sims = [simulate_trial(scenario, trial_rng(seed, t)) for t in batch]
        fits, solve_s = solve_trials(scenario, estimator, sims, calibration, outer_iterations)
        solve_ms[batch] = solve_s * 1e3 / len(batch)
        if not fits.ok.all():
            fits[int(np.argmin(fits.ok))]  # raises that trial's ValueError
        errors[batch] = fits.tips_mm - np.stack([sim.tips_mm for sim in sims])
        converged[batch] = fits.converged
        if progress is not None:
            progress(len(batch))
    return CellResult(errors, solve_ms, converged)


def solve_trials(scenario: Scenario, estimator: str, sims, calibration, outer_iterations: int = 10):
    """Fit simulated trials of one cell together: one batched solve of the estimator, timed.

    The one way analytic trials are fitted: :func:`run_cell` (``rig simulate``, ``rig validate``'s
    analytic cells) calls it on each batch of :data:`BATCH_TRIALS` trials, a ``rig sweep`` task on
    its trials.  Each trial gets the answer it gets alone (to round-off, :class:`pipeline.pose.PoseFits`).

    Parameters
    ----------
    scenario : rig.sim.Scenario
        The cell's component on its rig.
    estimator : str
        One of :data:`rig.evaluate.ESTIMATORS`.
    sims : sequence of rig.sim.AnalyticTrial
        At least one trial of the scenario (:func:`rig.sim.simulate_trial`), all of one shape.
    calibration : pipeline.camera.Calibration
        What the machine knows of its camera and axis (:func:`rig.sim.rig_calibration`).
    outer_iterations : int, optional
        Outer iterations M of the ``iterative`` fit (default 10).

    Returns
    -------
    fits : pipeline.pose.PoseFits
        One fit per trial (``tips_mm`` (T, N, 3), mm, NaN where ``failures`` names why it failed).
    solve_s : float
        Wall time of the batched solve, s.

    Raises
    ------
    rig.core.UsageError
        An unknown estimator.
    ValueError
        Trials of different shapes (a single trial's failure is recorded in ``fits.failures``).

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.harness import solve_trials
    >>> from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng
    >>> scenario = Scenario.from_specs(load_component("table1-2pin"), load_rig("default"))
    >>> sims = [simulate_trial(scenario, trial_rng(0, t)) for t in range(3)]
    >>> fits, solve_s = solve_trials(scenario, "joint", sims, rig_calibration(scenario.rig))
    >>> fits.tips_mm.shape, fits.ok.tolist()
    ((3, 2, 3), [True, True, True])
    """
    tic = time.perf_counter()
    fits = run_estimator(
        estimator,
        scenario,
        np.stack([sim.observations_uv for sim in sims]),
        np.stack([sim.commanded_rad for sim in sims]),
        calibration,
        outer_iterations,
    )
    return fits, time.perf_counter() - tic


def simulate_payload(
    component_name,
    rig_name,
    estimator,
    trials,
    seed,
    *,
    angle_error_deg=None,
    outer_iterations=10,
    views=None,
    noise_um=None,
    resolution_px=None,
    progress=True,
) -> dict:
    """Run one analytic Monte-Carlo cell and return the JSON payload of ``rig simulate``.

    Parameters
    ----------
    component_name : str
        A component name in scenes/components (``table1-4pin``) or a path to its TOML.
    rig_name : str
        A rig name in scenes/rigs (``default``) or a path.
    estimator : str
        One of :data:`rig.evaluate.ESTIMATORS`.
    trials : int
        Monte-Carlo trials, at least 2.
    seed : int
        The run's seed.
    angle_error_deg : float, optional
        Shaft angle error amplitude A, deg (default: the rig's).
    outer_iterations : int, optional
        Outer iterations M of the ``iterative`` fit (default 10).
    views : int, optional
        K views spread evenly over 360 deg (default: the rig's commanded angles).
    noise_um : float, optional
        Image noise amplitude at the sensor, um (default: the rig's).
    resolution_px : float, optional
        Edge quantisation, px (default: the rig's).
    progress : bool, optional
        Show a progress bar of the trials on stderr (default true).

    Returns
    -------
    dict
        The scenario (``component``, ``rig``, ``estimator``, ``outer_iterations`` (iterative only),
        ``trials``, ``seed``, ``angle_error_deg``, ``angle_error_model``, ``views``,
        ``commanded_deg``, ``noise_um``, ``resolution_px``), the statistic (``max_error_mm``,
        ``max_error_y_mm``, ``per_pin``; mm), ``ms_per_solve`` (median, ms), ``converged_fraction``
        and ``software``.

    Raises
    ------
    rig.core.SpecError
        A spec that cannot be loaded.
    rig.core.UsageError
        An unknown estimator, fewer than 1 outer iteration or 2 trials, or a scenario override out
        of range (:meth:`rig.sim.Scenario.from_specs`).

    Examples
    --------
    ``rig simulate --component table1-2pin --estimator map --trials 2000`` runs it; a few trials:

    >>> from rig.harness import simulate_payload
    >>> payload = simulate_payload("table1-2pin", "default", "map", trials=3, seed=0, progress=False)
    >>> payload["views"], payload["angle_error_deg"], payload["noise_um"], payload["resolution_px"]
    (8, 0.5, 1.2, 0.2)
    >>> bool(payload["max_error_mm"] < 0.1)
    True
    """

    if estimator not in ESTIMATORS:
        raise UsageError(f"unknown estimator '{estimator}' (choose from {', '.join(ESTIMATORS)})")
    if outer_iterations < 1:
        raise UsageError(f"outer iterations must be at least 1, got {outer_iterations}")
    component = load_component(component_name)
    rig = load_rig(rig_name)
    scenario = Scenario.from_specs(
        component,
        rig,
        angle_error_deg=angle_error_deg,
        views=views,
        noise_um=noise_um,
        quantisation_px=resolution_px,
    )
    if trials < 2:  # before the progress bar starts
        raise UsageError(f"trials must be at least 2, got {trials}")
    with progress_bar(trials, f"{component.name} {estimator}", enabled=progress) as bar:
        cell = run_cell(scenario, estimator, trials, seed, outer_iterations, progress=bar.update)
    summary = cell.summary([p.name for p in component.pins])
    return {
        "component": component.name,
        "rig": rig.name,
        "estimator": estimator,
        "outer_iterations": outer_iterations if estimator == "iterative" else None,
        "trials": trials,
        "seed": seed,
        "angle_error_deg": scenario.angle_error_deg,
        "angle_error_model": rig.shaft.model,
        "views": len(scenario.commanded_deg),
        "commanded_deg": list(scenario.commanded_deg),
        "noise_um": scenario.noise_um,
        "resolution_px": scenario.quantisation_px,
        **summary,
        "software": software_versions(),
    }
