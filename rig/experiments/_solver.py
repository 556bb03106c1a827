"""The estimators as the experiments and the benchmark run them.

``noniterative`` and ``iterative-M<m>`` (``iterative`` is M = 10) are the paper's, as in
:func:`rig.simulate.run_estimator`.  ``joint`` and ``map`` are ours with the rig's runout modelled
as a per-view nuisance (:class:`pipeline.pose.JointOptions`): runout moves every pin of a view
together, so it is correlated noise, and weighting it properly is what lets the fits reach the
Cramer-Rao bound; the machine knows its runout amplitude from calibration as it knows its drive's
angle-error model (the MAP prior).
"""

from __future__ import annotations

from pipeline.pose import PoseFit
from rig.evaluate import run_estimator
from rig.sim import Scenario


class Solver:
    """Runs the named estimators on one scenario's observations (joint and map with the runout
    modelled, ``iterative-M<m>`` for the paper's loop with M = m)."""

    def __init__(self, scenario: Scenario, calibration):
        self.scenario, self.calibration = scenario, calibration

    def __call__(self, label: str, observations_uv, commanded_rad) -> PoseFit:
        if label.startswith("iterative-M"):
            return run_estimator(
                "iterative",
                self.scenario,
                observations_uv,
                commanded_rad,
                self.calibration,
                outer_iterations=int(label.removeprefix("iterative-M")),
            )
        return run_estimator(label, self.scenario, observations_uv, commanded_rad, self.calibration, model_runout=True)
