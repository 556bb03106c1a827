"""One trial's draws: the grip pose, the shaft's angle errors and the runout, from the trial's generator.

Every mode draws a trial through :func:`draw_trial` (analytic mode in :func:`rig.sim.simulate_trial`,
rendered datasets, sweeps and the envelope study), in one order: grip, angle errors, runout.  So
trial t of a seed is the same trial in every mode by construction.  A trial's generator is
:func:`trial_rng` of the run's seed and the trial's index, independent of which process draws it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig.core import ComponentSpec, RigSpec

from ._motion import GripPose, draw_grip, draw_runout, points_at_views, shaft_angle_errors, tips_in_axis_frame

__all__ = ["TrialDraw", "draw_trial", "trial_rng"]


def trial_rng(seed: int, trial: int) -> np.random.Generator:
    """The generator of one trial, derived from the run's seed (independent of worker layout)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(trial,)))


@dataclass(frozen=True)
class TrialDraw:
    """The mechanical draws of one trial and the true pose they give.

    Angles in rad, lengths in mm; views in commanded order.
    """

    commanded_rad: np.ndarray  # (K,) what the machine commanded
    grip: GripPose  # how the gripper holds the part
    angle_errors_rad: np.ndarray  # (K,) true minus commanded shaft angle, relative to the first view
    runout_mm: np.ndarray  # (K, 2) radial runout of the rotation centre per view, (x, z)
    gripped_tips_mm: np.ndarray  # (N, 3) true tips in frame R at shaft angle 0

    @property
    def true_angles_rad(self) -> np.ndarray:
        """(K,) true shaft angle of each view from the first view."""
        return self.commanded_rad - self.commanded_rad[0] + self.angle_errors_rad

    @property
    def shaft_angles_rad(self) -> np.ndarray:
        """(K,) absolute true shaft angle of each view (the shaft stands at the first commanded angle)."""
        return self.commanded_rad[0] + self.true_angles_rad

    @property
    def tips_mm(self) -> np.ndarray:
        """(N, 3) true tips in frame R at the first view's true pose (the truth's frame)."""
        return points_at_views(self.gripped_tips_mm, self.commanded_rad[:1], np.zeros((1, 2)))[0]


def draw_trial(
    component: ComponentSpec,
    rig: RigSpec,
    commanded_rad: np.ndarray,
    rng: np.random.Generator,
    angle_error_deg: float | None = None,
) -> TrialDraw:
    """Draw one trial's grip, shaft angle errors and runout from ``rng``, in that order.

    Parameters
    ----------
    component, rig : specs
    commanded_rad : (K,) commanded shaft angles, rad
    rng : the trial's generator (:func:`trial_rng`); analytic mode goes on drawing its image errors from it
    angle_error_deg : shaft angle error amplitude A, deg (default: the rig's)

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> d = draw_trial(load_component("table1-2pin"), load_rig("default"), np.deg2rad([0.0, 45.0]), trial_rng(0, 0))
    >>> d.runout_mm.shape
    (2, 2)
    """
    commanded_rad = np.asarray(commanded_rad, float)
    grip = draw_grip(rig.grip, rng)
    errors = shaft_angle_errors(rig.shaft, commanded_rad, rng, angle_error_deg)
    runout = draw_runout(rig.runout, len(commanded_rad), rng)
    gripped = tips_in_axis_frame(component, grip, rig.grip.tip_y_mm)
    return TrialDraw(commanded_rad, grip, errors, runout, gripped)
