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
    """Where the gripper holds the part: offset in x and z (mm) and rotation about the axis (rad).

    The part's pin centres are Rot(rotation) . nominal + offset (Rot the shaft rotation about +Y,
    paper 000 eq. 2): :func:`tips_in_axis_frame`.

    Parameters
    ----------
    offset_x_mm, offset_z_mm : float
        The part's shift from the axis in frame R's x and z, mm.
    rotation_rad : float
        Its rotation about the axis (+Y), rad.

    Examples
    --------
    >>> from dataclasses import asdict
    >>> from rig.sim import GripPose
    >>> asdict(GripPose(0.25, -0.5, 0.0))
    {'offset_x_mm': 0.25, 'offset_z_mm': -0.5, 'rotation_rad': 0.0}
    """

    offset_x_mm: float
    offset_z_mm: float
    rotation_rad: float


def _bounded(rng: np.random.Generator, bound: float, model: str, size=None):
    if model == "normal":  # paper 000: amplitude x normrnd(0, 1/3)
        return bound * rng.normal(0.0, 1.0 / 3.0, size)
    return rng.uniform(-bound, bound, size)


def draw_grip(spec: GripSpec, rng: np.random.Generator) -> GripPose:
    """A coarse-grip pose within the spec's bounds.

    Draws the x and z offsets, then the rotation: ``normal``: bound x N(0, 1/3) each (the bound
    is 3 sigma, as in paper 000); ``uniform``: on [-bound, bound].

    Parameters
    ----------
    spec : GripSpec
        ``offset_mm`` (mm), ``rotation_deg`` (deg) and ``model``.
    rng : numpy.random.Generator
        The trial's generator.

    Returns
    -------
    GripPose
        Offsets in mm, rotation in rad.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import GripSpec
    >>> from rig.sim import draw_grip
    >>> grip = draw_grip(GripSpec(model="uniform"), np.random.default_rng(0))
    >>> abs(grip.offset_x_mm) <= 1.0, abs(grip.offset_z_mm) <= 1.0, abs(grip.rotation_rad) <= float(np.deg2rad(1.0))
    (True, True, True)
    >>> grip == draw_grip(GripSpec(model="uniform"), np.random.default_rng(0))
    True
    """
    dx, dz = _bounded(rng, spec.offset_mm, spec.model, 2)
    rot = _bounded(rng, np.deg2rad(spec.rotation_deg), spec.model)
    return GripPose(float(dx), float(dz), float(rot))


def draw_runout(spec: RunoutSpec, n_views: int, rng: np.random.Generator) -> np.ndarray:
    """(K, 2) offsets (x, z) of the rotation centre per view, mm.

    Radial runout of amplitude A: the centre moves by at most A, in a uniformly random direction,
    by a distance uniform on [0, A] (paper 000 draws its runout from a uniform distribution).

    Parameters
    ----------
    spec : RunoutSpec
        ``amplitude_um``, A in µm.
    n_views : int
        K.
    rng : numpy.random.Generator
        The trial's generator (draws the K distances, then the K directions).

    Returns
    -------
    (K, 2) ndarray
        (x, z) displacement of each view's rotation centre, mm.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import RunoutSpec
    >>> from rig.sim import draw_runout
    >>> runout = draw_runout(RunoutSpec(amplitude_um=5.0), 8, np.random.default_rng(0))
    >>> runout.shape, bool(np.hypot(*runout.T).max() <= 0.005)
    ((8, 2), True)
    >>> bool(np.all(draw_runout(RunoutSpec(amplitude_um=0.0), 3, np.random.default_rng(0)) == 0))
    True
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

    Parameters
    ----------
    spec : ShaftSpec
        The model, its amplitude A (``amplitude_deg``) and the belt's terms.
    commanded_rad : (K,) array_like
        Commanded shaft angles in shooting order, rad (the belt's travel and reversals follow it).
    rng : numpy.random.Generator
        The trial's generator.
    amplitude_deg : float, optional
        A, deg, in place of the spec's.

    Returns
    -------
    (K,) ndarray
        Angle errors, rad; entry 0 is 0.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import ShaftSpec
    >>> from rig.sim import shaft_angle_errors
    >>> errors = shaft_angle_errors(ShaftSpec(), np.deg2rad([0.0, 45.0, 90.0]), np.random.default_rng(0))
    >>> float(errors[0]), bool(np.all(np.abs(errors) <= np.deg2rad(0.5)))
    (0.0, True)
    >>> shaft_angle_errors(ShaftSpec(), np.deg2rad([0.0, 90.0]), np.random.default_rng(0), amplitude_deg=0.0)
    array([0., 0.])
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

    Parameters
    ----------
    spec : ShaftSpec
        The model, A and the belt's terms.
    commanded_rad : (K,) array_like
        Commanded shaft angles in shooting order, rad.
    amplitude_deg : float, optional
        A, deg, in place of the spec's.

    Returns
    -------
    mean_rad, sigma_rad : (K,) ndarray
        Mean and standard deviation of each view's error, rad; entry 0 is (0, 0).  ``uniform``:
        mean 0, sigma A / sqrt(3); ``normal``: mean 0, sigma A / 3; ``belt``: the deterministic
        wind-up and backlash as the mean, the random terms' spread as sigma.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import ShaftSpec
    >>> from rig.sim import angle_error_prior
    >>> mean, sigma = angle_error_prior(ShaftSpec(model="uniform", amplitude_deg=0.5), np.deg2rad([0.0, 90.0, 180.0]))
    >>> mean, np.round(np.rad2deg(sigma), 6)
    (array([0., 0., 0.]), array([0.      , 0.288675, 0.288675]))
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
    layout turned by the grip's rotation about the axis (paper 000, eq. 2) and shifted by its offset.

    Parameters
    ----------
    component : ComponentSpec
        Its nominal layout (x, z), mm.
    grip : GripPose
    tip_y_mm : float
        Height of the tips, mm (the rig's ``grip.tip_y_mm``).

    Returns
    -------
    (N, 3) ndarray
        (x, tip_y_mm, z) of each pin's end-face centre, mm, in spec order.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component
    >>> from rig.sim import GripPose, tips_in_axis_frame
    >>> part = load_component("table1-2pin")  # pins at (6, 8) and (-4.5, 8)
    >>> tips_in_axis_frame(part, GripPose(0.0, 0.0, 0.0), -5.0)
    array([[ 6. , -5. ,  8. ],
           [-4.5, -5. ,  8. ]])
    >>> np.round(tips_in_axis_frame(part, GripPose(0.5, 0.0, np.pi / 2), -5.0), 12) + 0.0  # (x, z) -> (z, -x)
    array([[ 8.5, -5. , -6. ],
           [ 8.5, -5. ,  4.5]])
    """
    xz = rotate_xz(component.layout_xz_mm, grip.rotation_rad) + (grip.offset_x_mm, grip.offset_z_mm)
    return np.stack((xz[:, 0], np.full_like(xz[:, 0], tip_y_mm), xz[:, 1]), axis=1)


def points_at_views(points_mm: np.ndarray, view_angles_rad: np.ndarray, runout_mm: np.ndarray) -> np.ndarray:
    """(K, ..., 3) positions of part-fixed points (..., 3) at each view: turned about the axis by
    the view's true angle (paper 000, eq. 2) and shifted by that view's runout (x, z).

    Parameters
    ----------
    points_mm : (..., 3) array_like
        Points of the part in frame R at the first view's pose, mm.
    view_angles_rad : (K,) array_like
        True shaft angle of each view from the first, rad.
    runout_mm : (K, 2) array_like
        (x, z) displacement of the rotation centre per view, mm.

    Returns
    -------
    (K, ..., 3) ndarray
        The points at each view, mm.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.sim import points_at_views
    >>> at = points_at_views([[0.0, -5.0, 1.0]], [0.0, np.pi / 2], [[0.0, 0.0], [0.001, 0.0]])
    >>> at.shape
    (2, 1, 3)
    >>> np.round(at[1, 0], 12) + 0.0  # +Z turns to +X, then the runout
    array([ 1.001, -5.   ,  0.   ])
    """
    pts = np.asarray(points_mm, float)
    out = []
    for angle, (rx, rz) in zip(view_angles_rad, runout_mm):
        out.append(pts @ shaft_rotation_matrix(angle).T + np.array([rx, 0.0, rz]))
    return np.stack(out)
