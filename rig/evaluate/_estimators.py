"""The pose estimators of :mod:`pipeline.pose` by name, with the settings a scenario implies."""

from __future__ import annotations

from pipeline.pose import IterativeOptions, JointOptions, PoseFit, fit_iterative, fit_joint, fit_map, fit_noniterative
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
) -> PoseFit:
    """Run one of :data:`ESTIMATORS` with the settings the scenario implies.

    ``model_runout``: the joint and MAP fits estimate each view's runout as a nuisance with the
    rig's runout spread (:class:`pipeline.pose.JointOptions`), weighting the image rows by the image
    errors alone; otherwise the runout is taken as independent image noise.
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
