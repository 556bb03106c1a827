"""The pose estimators of :mod:`pipeline.pose` by name, with the settings a scenario implies."""

from __future__ import annotations

from pipeline.pose import (
    IterativeOptions,
    JointOptions,
    PoseFit,
    PoseFits,
    fit_iterative,
    fit_joint,
    fit_map,
    fit_noniterative,
)
from rig.core import UsageError
from rig.sim import Scenario

__all__ = ["ESTIMATORS", "run_estimator"]

ESTIMATORS = ("noniterative", "iterative", "joint", "map")


def run_estimator(
    name: str,
    scenario: Scenario,
    observations_uv,
    commanded_rad,
    calibration,
    outer_iterations: int = 10,
    valid=None,
    model_runout: bool = False,
) -> PoseFit | PoseFits:
    """Run one of :data:`ESTIMATORS` with the settings the scenario implies.

    ``model_runout``: the joint and MAP fits estimate each view's runout as a nuisance with the
    rig's runout spread (:class:`pipeline.pose.JointOptions`), weighting the image rows by the image
    errors alone; otherwise the runout is taken as independent image noise.

    Parameters
    ----------
    name : str
        The estimator, one of :data:`ESTIMATORS`: ``noniterative``, ``iterative`` (paper 000),
        ``joint`` or ``map`` (ours).
    scenario : rig.sim.Scenario
        The component on the rig (:meth:`rig.sim.Scenario.from_specs`): the MAP prior's angle-error
        model and, with ``model_runout``, the runout spread (mm) and image noise (px).
    observations_uv : array_like, shape (K, N, 2) or (T, K, N, 2)
        Tip image coordinates (u, v) of N pins in K views, px; with a leading axis, a batch of T
        trials solved together (:class:`pipeline.pose.PoseFits`).
    commanded_rad : array_like, shape (K,) or (T, K)
        Commanded shaft angle of each view, rad.
    calibration : pipeline.camera.Calibration
        What the machine knows of its camera and axis (:func:`rig.sim.rig_calibration`).
    outer_iterations : int, optional
        Outer iterations M of the ``iterative`` fit (default 10; the other estimators ignore it).
    valid : array_like of bool, shape (K, N) or (T, K, N), optional
        Observations that may enter the fit (default: all).
    model_runout : bool, optional
        ``joint`` and ``map`` only: estimate each view's runout as a nuisance (see above).

    Returns
    -------
    pipeline.pose.PoseFit or pipeline.pose.PoseFits
        ``tips_mm`` (N, 3): the pin tips in frame R at the first view's pose, mm;
        ``view_angles_rad`` (K,): each view's shaft angle from the first, rad; ``residuals_px``
        (K, N, 2); ``converged``, ``iterations`` and ``method``.  For a batch, the same with a
        leading T axis, and ``failures`` (why each trial failed, ``""`` where it did not).

    Raises
    ------
    rig.core.UsageError
        ``name`` is not one of :data:`ESTIMATORS`.
    ValueError
        The observations cannot be fitted (a pin seen in fewer than 2 views, too few equations,
        non-finite values where ``valid`` is true; :mod:`pipeline.pose`); for a batch, only
        malformed shapes raise, each trial's failure is recorded in ``failures``.

    Examples
    --------
    One simulated trial of the 2-pin part on the default rig, fitted with the MAP estimator:

    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.evaluate import run_estimator
    >>> from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng
    >>> scenario = Scenario.from_specs(load_component("table1-2pin"), load_rig("default"))
    >>> trial = simulate_trial(scenario, trial_rng(0, 0))
    >>> trial.observations_uv.shape  # 8 views of 2 pins
    (8, 2, 2)
    >>> fit = run_estimator("map", scenario, trial.observations_uv, trial.commanded_rad,
    ...                     rig_calibration(scenario.rig))
    >>> fit.tips_mm.shape
    (2, 3)
    >>> bool(np.abs(fit.tips_mm - trial.tips_mm).max() < 0.05)  # within 50 um of the truth
    True

    A batch of trials is solved together, with the same answers as one at a time:

    >>> trials = [simulate_trial(scenario, trial_rng(0, t)) for t in range(3)]
    >>> fits = run_estimator("map", scenario, np.stack([t.observations_uv for t in trials]),
    ...                      trials[0].commanded_rad, rig_calibration(scenario.rig))
    >>> fits.tips_mm.shape, bool(np.allclose(fits.tips_mm[0], fit.tips_mm, atol=1e-12, rtol=0))
    ((3, 2, 3), True)

    An unknown name is refused:

    >>> run_estimator("lsq", scenario, trial.observations_uv, trial.commanded_rad,
    ...               rig_calibration(scenario.rig))  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    rig.core.UsageError: unknown estimator 'lsq' (choose from noniterative, iterative, joint, map)
    """
    if name == "noniterative":
        return fit_noniterative(calibration, observations_uv, commanded_rad, valid)
    if name == "iterative":
        return fit_iterative(
            calibration, observations_uv, commanded_rad, valid, IterativeOptions(outer_iterations=outer_iterations)
        )
    if name in ("joint", "map"):
        options = (
            JointOptions(runout_sigma_mm=scenario.runout_sigma_mm(), obs_sigma_px=scenario.image_sigma_px())
            if model_runout
            else JointOptions()
        )
        if name == "joint":
            return fit_joint(calibration, observations_uv, commanded_rad, valid, options)
        prior = scenario.angle_prior(scenario.image_sigma_px() if model_runout else None)
        return fit_map(calibration, observations_uv, commanded_rad, prior, valid, options)
    raise UsageError(f"unknown estimator '{name}' (choose from {', '.join(ESTIMATORS)})")
