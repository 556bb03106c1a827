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
    """The generator of one trial, derived from the run's seed (independent of worker layout).

    Parameters
    ----------
    seed : int
        The run's seed (non-negative).
    trial : int
        The trial's index (non-negative); the generator is SeedSequence(seed, spawn_key=(trial,)).

    Returns
    -------
    numpy.random.Generator
        A fresh generator: the same (seed, trial) always gives the same stream.

    Examples
    --------
    >>> from rig.sim import trial_rng
    >>> trial_rng(0, 3).random() == trial_rng(0, 3).random()
    True
    >>> trial_rng(0, 3).random() == trial_rng(0, 4).random()
    False
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(trial,)))


@dataclass(frozen=True)
class TrialDraw:
    """The mechanical draws of one trial and the true pose they give.

    Angles in rad, lengths in mm; views in commanded order.

    Attributes
    ----------
    commanded_rad : (K,) ndarray
        What the machine commanded, rad.
    grip : GripPose
        How the gripper holds the part.
    angle_errors_rad : (K,) ndarray
        True minus commanded shaft angle, relative to the first view (entry 0 is 0), rad.
    runout_mm : (K, 2) ndarray
        Radial runout of the rotation centre per view, (x, z), mm.
    gripped_tips_mm : (N, 3) ndarray
        True tips in frame R at shaft angle 0, mm.
    true_angles_rad, shaft_angles_rad : (K,) ndarray
        True shaft angle of each view from the first view, and absolute (properties).
    tips_mm : (N, 3) ndarray
        True tips in frame R at the first view's true pose (property; the truth's frame).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import draw_trial, trial_rng
    >>> d = draw_trial(load_component("table1-2pin"), load_rig("default"), np.deg2rad([90.0, 180.0]), trial_rng(0, 0))
    >>> float(d.true_angles_rad[0]), float(d.shaft_angles_rad[0]) == np.pi / 2
    (0.0, True)
    >>> bool(np.allclose(d.true_angles_rad, [0.0, np.pi / 2] + d.angle_errors_rad))
    True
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
    component, rig : ComponentSpec, RigSpec
        The part; the rig's ``[grip]``, ``[shaft]`` and ``[runout]`` models and tip height.
    commanded_rad : (K,) array_like
        Commanded shaft angles, rad.
    rng : numpy.random.Generator
        The trial's generator (:func:`trial_rng`); analytic mode goes on drawing its image errors
        from it.
    angle_error_deg : float, optional
        Shaft angle error amplitude A, deg (default: the rig's).

    Returns
    -------
    TrialDraw

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import draw_trial, trial_rng
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> d = draw_trial(part, rig, np.deg2rad([0.0, 45.0]), trial_rng(0, 0))
    >>> d.runout_mm.shape, d.tips_mm.shape, float(d.angle_errors_rad[0])
    ((2, 2), (2, 3), 0.0)
    >>> np.array_equal(d.tips_mm, draw_trial(part, rig, np.deg2rad([0.0, 45.0]), trial_rng(0, 0)).tips_mm)
    True
    """
    commanded_rad = np.asarray(commanded_rad, float)
    grip = draw_grip(rig.grip, rng)
    errors = shaft_angle_errors(rig.shaft, commanded_rad, rng, angle_error_deg)
    runout = draw_runout(rig.runout, len(commanded_rad), rng)
    gripped = tips_in_axis_frame(component, grip, rig.grip.tip_y_mm)
    return TrialDraw(commanded_rad, grip, errors, runout, gripped)
