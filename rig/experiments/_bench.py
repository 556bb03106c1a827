"""Solve-time benchmark of the pose estimators (paper 000, Table 2) and the machine it ran on.

Times are wall-clock per solve of one part (all pins, all views), measured in this process with
``time.perf_counter`` on simulated trials of the default rig; the simulation itself is not timed.
The estimators run as in the experiments: :func:`rig.evaluate.run_estimator` with ``model_runout=True``
(joint and MAP with the rig's runout modelled as a per-view nuisance).
"""

from __future__ import annotations

import time

import numpy as np

from rig.core import PAPER_TABLE2_MS, TABLE2_PINS, TABLE2_VIEWS, load_component, load_rig, machine_info, progress_bar
from rig.evaluate import ESTIMATORS, run_estimator
from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng

__all__ = ["spread", "time_solves", "monte_carlo_cell", "run_bench"]


def spread(samples_ms: np.ndarray) -> dict:
    """Median and spread of a set of solve times (ms)."""
    s = np.asarray(samples_ms, float)
    p10, p25, p50, p75, p90 = np.percentile(s, [10, 25, 50, 75, 90])
    return {
        "median": float(p50),
        "mean": float(s.mean()),
        "p10": float(p10),
        "p90": float(p90),
        "iqr": float(p75 - p25),
        "n": int(s.size),
    }


def time_solves(
    n_pins: int,
    n_views: int,
    trials: int = 200,
    seed: int = 0,
    rig_name: str = "default",
    estimators=ESTIMATORS,
    angle_error_deg: float | None = None,
) -> dict:
    """Time each estimator on the same ``trials`` simulated parts of ``n_pins`` pins in ``n_views`` views.

    Returns
    -------
    dict estimator -> :func:`spread` of its solve times, ms
    """
    rig = load_rig(rig_name)
    scenario = Scenario.from_specs(
        load_component(f"table1-{n_pins}pin"), rig, views=n_views, angle_error_deg=angle_error_deg
    )
    calibration = rig_calibration(rig)
    parts = [simulate_trial(scenario, trial_rng(seed, t)) for t in range(trials)]
    out = {}
    for name in estimators:
        first = parts[0]  # warm-up
        run_estimator(name, scenario, first.observations_uv, first.commanded_rad, calibration, model_runout=True)
        times = np.empty(trials)
        for t, part in enumerate(parts):
            start = time.perf_counter()
            run_estimator(name, scenario, part.observations_uv, part.commanded_rad, calibration, model_runout=True)
            times[t] = (time.perf_counter() - start) * 1e3
        out[name] = spread(times)
    return out


def monte_carlo_cell(scenario: Scenario, name: str, trials: int, seed: int) -> dict:
    """Wall time of one Monte-Carlo cell (simulation and solves) and the spread of its solve times."""
    calibration = rig_calibration(scenario.rig)
    times = np.empty(trials)
    start = time.perf_counter()
    for t in range(trials):
        part = simulate_trial(scenario, trial_rng(seed, t))
        tic = time.perf_counter()
        run_estimator(name, scenario, part.observations_uv, part.commanded_rad, calibration, model_runout=True)
        times[t] = (time.perf_counter() - tic) * 1e3
    return {"cell_s": time.perf_counter() - start, "solve_ms": spread(times)}


def run_bench(
    trials: int = 200, cell_trials: int = 2000, seed: int = 0, rig_name: str = "default", progress: bool = False
) -> dict:
    """The Table-2 grid for every estimator, then one Monte-Carlo cell (8 pins, 8 views) per estimator.

    ``progress``: a bar on stderr over the measurements, naming the one under way.

    Parameters
    ----------
    trials : int, optional
        Solves timed per grid cell (pins x views of :data:`rig.core.TABLE2_PINS` and
        :data:`rig.core.TABLE2_VIEWS`), at least 1.
    cell_trials : int, optional
        Trials of the Monte-Carlo cell (the 8-pin part, the rig's views).
    seed : int, optional
        Seed of the simulated trials.
    rig_name : str, optional
        A rig name in scenes/rigs or a path.
    progress : bool, optional
        Show the progress bar.

    Returns
    -------
    dict
        The JSON of ``rig bench``: ``trials_per_grid_cell``, ``seed``, ``rig``, ``solve_ms``
        (estimator -> ``"PxV"`` -> median, mean, p10, p90, iqr and n of the solve times, ms),
        ``monte_carlo_cell`` (component, views, angle_error_deg, trials and per estimator
        ``cell_s``, the cell's wall time, s, and ``solve_ms``), ``paper_table2_ms`` (``"PxV"`` -> the
        paper's ms) and ``machine`` (before and after).

    Raises
    ------
    rig.core.SpecError
        A rig that cannot be loaded.

    Examples
    --------
    ``rig bench --json outputs/bench.json`` runs it with 200 solves per cell and a 2000-trial cell;
    one solve each here (the times themselves vary from run to run):

    >>> from rig.experiments import run_bench
    >>> bench = run_bench(trials=1, cell_trials=2)
    >>> sorted(bench["solve_ms"]), len(bench["solve_ms"]["map"])  # 4 pin counts x 5 view counts
    (['iterative', 'joint', 'map', 'noniterative'], 20)
    >>> sorted(bench["solve_ms"]["map"]["8x8"])
    ['iqr', 'mean', 'median', 'n', 'p10', 'p90']
    """
    machine_before = machine_info()
    solve_ms = {name: {} for name in ESTIMATORS}
    measurements = len(TABLE2_PINS) * len(TABLE2_VIEWS) + len(ESTIMATORS)
    with progress_bar(measurements, "bench", unit="measurement", enabled=progress) as bar:
        for n_pins in TABLE2_PINS:
            for n_views in TABLE2_VIEWS:
                bar.set_postfix_str(f"{n_pins} pins x {n_views} views")
                for name, stats in time_solves(n_pins, n_views, trials, seed, rig_name).items():
                    solve_ms[name][f"{n_pins}x{n_views}"] = stats
                bar.update(1)
        rig = load_rig(rig_name)
        scenario = Scenario.from_specs(load_component("table1-8pin"), rig)
        cell = {}
        for name in ESTIMATORS:
            bar.set_postfix_str(f"{cell_trials}-trial cell, {name}")
            cell[name] = monte_carlo_cell(scenario, name, cell_trials, seed)
            bar.update(1)
    return {
        "trials_per_grid_cell": trials,
        "seed": seed,
        "rig": rig_name,
        "solve_ms": solve_ms,
        "monte_carlo_cell": {
            "component": "table1-8pin",
            "views": len(scenario.commanded_deg),
            "angle_error_deg": scenario.angle_error_deg,
            "trials": cell_trials,
            "estimators": cell,
        },
        "paper_table2_ms": {f"{p}x{v}": ms for p, row in PAPER_TABLE2_MS.items() for v, ms in zip(TABLE2_VIEWS, row)},
        "machine": {"before": machine_before, "after": machine_info()},
    }
