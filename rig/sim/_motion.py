"""Shaft motion and mechanical errors: true view angles, radial runout and the grip pose.

Angles are radians in the API.  Every draw comes from the ``numpy.random.Generator`` passed in.
View angles are measured from the first view: the first view's own angle error is absorbed into
the reference pose (frame R is defined by the part at the first view), so the first true angle is
always 0 and later views carry the error relative to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.camera import rotate_xz, shaft_rotation_matrix
from rig.core import ComponentSpec, GripSpec, RunoutSpec, ShaftSpec

__all__ = [
    "TWO_PI",
    "GripPose",
    "draw_grip",
    "draw_runout",
    "shaft_angle_errors",
    "angle_error_prior",
    "tips_in_axis_frame",
    "points_at_views",
]

TWO_PI = 2 * np.pi


@dataclass(frozen=True)
class GripPose:
    """Where the gripper holds the part: offset in x and z (mm) and rotation about the axis (rad)."""

    offset_x_mm: float
    offset_z_mm: float
    rotation_rad: float


def _bounded(rng: np.random.Generator, bound: float, model: str, size=None):
    if model == "normal":  # paper 000: amplitude x normrnd(0, 1/3)
        return bound * rng.normal(0.0, 1.0 / 3.0, size)
    return rng.uniform(-bound, bound, size)


def draw_grip(spec: GripSpec, rng: np.random.Generator) -> GripPose:
    """A coarse-grip pose within the spec's bounds."""
    dx, dz = _bounded(rng, spec.offset_mm, spec.model, 2)
    rot = _bounded(rng, np.deg2rad(spec.rotation_deg), spec.model)
    return GripPose(float(dx), float(dz), float(rot))


def draw_runout(spec: RunoutSpec, n_views: int, rng: np.random.Generator) -> np.ndarray:
    """(K, 2) offsets (x, z) of the rotation centre per view, mm.

    Radial runout of amplitude A: the centre moves by at most A, in a uniformly random direction,
    by a distance uniform on [0, A] (paper 000 draws its runout from a uniform distribution).
    """
    distance = rng.uniform(0.0, spec.amplitude_um * 1e-3, n_views)
    direction = rng.uniform(0.0, TWO_PI, n_views)
    return np.stack((distance * np.sin(direction), distance * np.cos(direction)), axis=1)


def _belt_terms(spec: ShaftSpec, commanded_rad: np.ndarray, amplitude_rad: float):
    """Deterministic parts of the belt error and the reversal flags."""
    belt = spec.belt
    travel = commanded_rad - commanded_rad[0]
    moves = np.diff(commanded_rad, prepend=commanded_rad[0])
    # the first view is approached in the + direction; a later - move leaves the backlash open
    direction = np.sign(moves)
    direction[0] = 1.0
    for k in range(1, len(direction)):
        if direction[k] == 0:
            direction[k] = direction[k - 1]
    reversed_ = direction < 0
    windup = -belt.windup_per_rev * amplitude_rad * travel / TWO_PI
    backlash = belt.backlash * amplitude_rad * reversed_
    return windup, backlash


def shaft_angle_errors(
    spec: ShaftSpec, commanded_rad: np.ndarray, rng: np.random.Generator, amplitude_deg: float | None = None
) -> np.ndarray:
    """True minus commanded angle of each view, relative to the first view (entry 0 is 0).

    Models (``spec.model``):
    * ``uniform``: each later view's error uniform on [-A, A] (the paper's "within +-A");
    * ``normal``: A x N(0, 1/3), the paper's normrnd reading;
    * ``belt``: elastic wind-up proportional to travel (its gain varies per trial by
      +-windup_spread), backlash after a reversal, a tooth-periodic term with random phase, and
      per-view noise; each term a fraction of A.
    """
    cmd = np.asarray(commanded_rad, float)
    amp = np.deg2rad(spec.amplitude_deg if amplitude_deg is None else amplitude_deg)
    n = len(cmd)
    errors = np.zeros(n)
    if spec.model == "uniform":
        errors[1:] = rng.uniform(-amp, amp, n - 1)
    elif spec.model == "normal":
        errors[1:] = amp * rng.normal(0.0, 1.0 / 3.0, n - 1)
    else:
        belt = spec.belt
        windup, backlash = _belt_terms(spec, cmd, amp)
        gain = 1.0 + belt.windup_spread * rng.uniform(-1.0, 1.0)
        phase = rng.uniform(0.0, TWO_PI)
        tooth = belt.tooth_amplitude * amp * np.sin(TWO_PI * np.rad2deg(cmd) / belt.tooth_period_deg + phase)
        noise = belt.noise * amp * rng.normal(0.0, 1.0, n)
        absolute = gain * windup + backlash + tooth + noise
        errors = absolute - absolute[0]
    return errors


def angle_error_prior(spec: ShaftSpec, commanded_rad: np.ndarray, amplitude_deg: float | None = None):
    """Mean and standard deviation of each view's relative angle error under the model.

    This is what a calibrated machine may know of its drive (for the MAP estimator's prior).

    Returns
    -------
    mean_rad, sigma_rad : (K,) arrays; entry 0 is (0, 0)
    """
    cmd = np.asarray(commanded_rad, float)
    amp = np.deg2rad(spec.amplitude_deg if amplitude_deg is None else amplitude_deg)
    n = len(cmd)
    mean = np.zeros(n)
    var = np.zeros(n)
    if spec.model == "uniform":
        var[1:] = amp**2 / 3
    elif spec.model == "normal":
        var[1:] = (amp / 3) ** 2
    else:
        belt = spec.belt
        windup, backlash = _belt_terms(spec, cmd, amp)
        mean = windup + backlash - backlash[0]
        tooth_delta = TWO_PI * np.rad2deg(cmd - cmd[0]) / belt.tooth_period_deg
        var = (
            (belt.windup_spread * windup) ** 2 / 3
            + (belt.tooth_amplitude * amp) ** 2 * (1 - np.cos(tooth_delta))
            + 2 * (belt.noise * amp) ** 2
        )
        var[0] = 0.0
    return mean, np.sqrt(var)


def tips_in_axis_frame(component: ComponentSpec, grip: GripPose, tip_y_mm: float) -> np.ndarray:
    """(N, 3) pin tips in frame R at the first view's true pose (centred on the nominal axis): the
    layout turned by the grip's rotation about the axis (paper 000, eq. 2) and shifted by its offset."""
    xz = rotate_xz(component.layout_xz_mm, grip.rotation_rad) + (grip.offset_x_mm, grip.offset_z_mm)
    return np.stack((xz[:, 0], np.full_like(xz[:, 0], tip_y_mm), xz[:, 1]), axis=1)


def points_at_views(points_mm: np.ndarray, view_angles_rad: np.ndarray, runout_mm: np.ndarray) -> np.ndarray:
    """(K, ..., 3) positions of part-fixed points (..., 3) at each view: turned about the axis by
    the view's true angle (paper 000, eq. 2) and shifted by that view's runout (x, z)."""
    pts = np.asarray(points_mm, float)
    out = []
    for angle, (rx, rz) in zip(view_angles_rad, runout_mm):
        out.append(pts @ shaft_rotation_matrix(angle).T + np.array([rx, 0.0, rz]))
    return np.stack(out)
