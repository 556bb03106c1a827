"""One trial's draws: the grip pose, the shaft's angle errors and the runout, from the trial's generator.

Every mode draws a trial through :func:`draw_trial` (analytic mode in :func:`rig.sim.simulate_trial`,
rendered datasets, sweeps and the envelope study), in one order: grip, angle errors, runout.  So
trial t of a seed is the same trial in every mode by construction.  A trial's generator is
:func:`trial_rng` of the run's seed and the trial's index, independent of which process draws it.

A part whose pins deviate (a pin spec's ``tilt_bound_deg``, ``diameter_tolerance_mm`` or
``out_of_round_ratio``) draws its pins (:class:`PinDraw`) from a child stream of the trial's seed
sequence (:func:`pin_rng`), never from the trial's generator itself: the grip, the angles, the
runout and analytic mode's image errors are the same draws with the pins bent as straight.

A drawn pin is an affine image of the nominal one (:func:`pin_frames`): in the component frame it
keeps its root at ``(x_mm, tip_y_mm + length_mm, z_mm)`` and its length along its own axis, and a
point ``v`` of the straight, round pin of the drawn diameter (tip centre at the origin, axis +Y)
lies at ``tip + M v`` with ``M = R S``: ``S`` stretches the cross-section into the ellipse (axes
``2 q / (1 + q)`` and ``2 / (1 + q)`` of the radius for ``q = out_of_round_ratio``, the major axis
at ``ellipse_angle_rad`` about the pin's axis) and ``R`` turns +Y to the leaning axis, so the end
face stays square to the pin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.camera import shaft_rotation_matrix
from rig.core import ComponentSpec, RigSpec

from ._motion import GripPose, draw_grip, draw_runout, points_at_views, shaft_angle_errors, tips_in_axis_frame

__all__ = ["PIN_STREAM", "PinDraw", "pin_rng", "draw_pins", "pin_frames", "TrialDraw", "draw_trial", "trial_rng"]

PIN_STREAM = 0x70696E73  # spawn-key word of the pins' child stream ("pins"): no trial index reaches it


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


def pin_rng(rng: np.random.Generator) -> np.random.Generator:
    """The pins' child stream of a trial's generator: its seed sequence extended by :data:`PIN_STREAM`.

    Derived from the seed sequence, not drawn from ``rng``: the trial's own stream is untouched.

    Parameters
    ----------
    rng : numpy.random.Generator
        The trial's generator (:func:`trial_rng`), built from a ``numpy.random.SeedSequence``.

    Returns
    -------
    numpy.random.Generator

    Examples
    --------
    >>> from rig.sim import pin_rng, trial_rng
    >>> pin_rng(trial_rng(0, 3)).random() == pin_rng(trial_rng(0, 3)).random()
    True
    >>> rng = trial_rng(0, 3)
    >>> _ = pin_rng(rng)
    >>> rng.random() == trial_rng(0, 3).random()  # the trial's stream is where it was
    True
    """
    seq = rng.bit_generator.seed_seq
    return np.random.default_rng(np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, PIN_STREAM)))


@dataclass(frozen=True)
class PinDraw:
    """One part's pins as drawn: each pin's lean, diameter and cross-section (component frame).

    Attributes
    ----------
    tilt_rad : (N,) ndarray
        Angle between the pin's axis and the part's +Y, rad.
    azimuth_rad : (N,) ndarray
        Direction the tip moves in (x, z), from +Z toward +X, rad.
    diameters_mm : (N,) ndarray
        True (mean) diameter, mm.
    out_of_round_ratio : (N,) ndarray
        Largest over smallest diameter (1: round).
    ellipse_angle_rad : (N,) ndarray
        Direction of the major axis about the pin's axis, from +Z toward +X before the lean, rad.

    Examples
    --------
    >>> from rig.core import load_component
    >>> from rig.sim import PinDraw
    >>> PinDraw.nominal(load_component("table1-2pin")).diameters_mm
    array([0.6, 0.6])
    """

    tilt_rad: np.ndarray
    azimuth_rad: np.ndarray
    diameters_mm: np.ndarray
    out_of_round_ratio: np.ndarray
    ellipse_angle_rad: np.ndarray

    @classmethod
    def nominal(cls, component: ComponentSpec) -> PinDraw:
        """The part's pins as specified: straight, round, of the nominal diameter."""
        n = len(component.pins)
        return cls(np.zeros(n), np.zeros(n), component.diameters_mm, np.ones(n), np.zeros(n))

    def as_json(self, component: ComponentSpec) -> list[dict]:
        """Per pin its ``pin`` name, ``tilt_deg``, ``azimuth_deg``, ``diameter_mm``,
        ``out_of_round_ratio`` and ``ellipse_angle_deg`` (truth.json's ``pin_draws``)."""
        return [
            {
                "pin": p.name,
                "tilt_deg": float(np.rad2deg(self.tilt_rad[i])),
                "azimuth_deg": float(np.rad2deg(self.azimuth_rad[i])),
                "diameter_mm": float(self.diameters_mm[i]),
                "out_of_round_ratio": float(self.out_of_round_ratio[i]),
                "ellipse_angle_deg": float(np.rad2deg(self.ellipse_angle_rad[i])),
            }
            for i, p in enumerate(component.pins)
        ]


def draw_pins(component: ComponentSpec, rng: np.random.Generator) -> PinDraw:
    """Draw each pin's lean, diameter and ellipse orientation within its spec's bounds.

    Per pin, in this order, all pins at once: the lean's direction uniform over the cone of
    half-angle ``tilt_bound_deg`` about +Y (cos tilt uniform on [cos bound, 1], azimuth uniform
    on [0, 2 pi)), the diameter ``diameter_mm`` + U[-tol, tol], the major axis's direction uniform
    on [0, pi).  A pin with a zero bound keeps exactly its nominal value whatever is drawn.

    Parameters
    ----------
    component : ComponentSpec
        Its pins' ``tilt_bound_deg``, ``diameter_tolerance_mm`` and ``out_of_round_ratio``.
    rng : numpy.random.Generator
        The pins' stream (:func:`pin_rng`).

    Returns
    -------
    PinDraw

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component
    >>> from rig.sim import draw_pins
    >>> part = load_component("table1-2pin")
    >>> bent = part.model_copy(update={"pins": [p.model_copy(update={"tilt_bound_deg": 1.0}) for p in part.pins]})
    >>> pins = draw_pins(bent, np.random.default_rng(0))
    >>> bool(np.all(np.rad2deg(pins.tilt_rad) <= 1.0)), pins.diameters_mm
    (True, array([0.6, 0.6]))
    """
    n = len(component.pins)
    bound = np.deg2rad([p.tilt_bound_deg for p in component.pins])
    tol = np.array([p.diameter_tolerance_mm for p in component.pins])
    cos_tilt = 1.0 - rng.uniform(0.0, 1.0, n) * (1.0 - np.cos(bound))  # uniform over the cone's solid angle
    azimuth = rng.uniform(0.0, 2 * np.pi, n)
    offset = rng.uniform(-1.0, 1.0, n) * tol
    ellipse = rng.uniform(0.0, np.pi, n)
    ratio = np.array([p.out_of_round_ratio for p in component.pins])
    return PinDraw(
        np.where(bound > 0, np.arccos(np.clip(cos_tilt, -1.0, 1.0)), 0.0),
        np.where(bound > 0, azimuth, 0.0),
        component.diameters_mm + offset,
        ratio,
        np.where(ratio > 1, ellipse, 0.0),
    )


def pin_frames(component: ComponentSpec, tip_y_mm: float, pins: PinDraw | None = None):
    """Each pin's tip and linear map in the component frame: a point v of the straight round pin
    of the drawn diameter (tip centre at the origin, axis +Y) is at ``tips + maps @ v``.

    Parameters
    ----------
    component : ComponentSpec
    tip_y_mm : float
        Height of the nominal tips, mm; the roots are at ``tip_y_mm + length_mm``.
    pins : PinDraw, optional
        The part's draw (default the nominal pins: the maps are exactly the identity).

    Returns
    -------
    tips_mm : (N, 3) ndarray
        End-face centres, mm.
    maps : (N, 3, 3) ndarray
        ``R S`` of the module notes; column 1 is the pin's unit axis from tip to root.

    Examples
    --------
    A pin 8 mm long bent by 1 deg toward +X: its tip moves 8 sin(1 deg) = 0.13962 mm in x and
    rises 8 (1 - cos(1 deg)) = 1.2 um.

    >>> import numpy as np
    >>> from rig.core import load_component
    >>> from rig.sim import PinDraw, pin_frames
    >>> part = load_component("table1-2pin")
    >>> pins = PinDraw(np.deg2rad([1.0, 0.0]), np.deg2rad([90.0, 0.0]), part.diameters_mm, np.ones(2), np.zeros(2))
    >>> tips, maps = pin_frames(part, -5.0, pins)
    >>> np.round(tips[0] - (6.0, -5.0, 8.0), 7) + 0.0
    array([0.1396193, 0.0012184, 0.       ])
    >>> np.array_equal(maps[1], np.eye(3))
    True
    """
    pins = PinDraw.nominal(component) if pins is None else pins
    length = np.array([p.length_mm for p in component.pins])
    s_t, c_t = np.sin(pins.tilt_rad), np.cos(pins.tilt_rad)
    s_a, c_a = np.sin(pins.azimuth_rad), np.cos(pins.azimuth_rad)
    # the tip's move from the nominal one: root + length (s_t s_a, -c_t, s_t c_a) - nominal tip
    shift = np.stack((length * s_t * s_a, length * (1.0 - c_t), length * s_t * c_a), axis=1)
    xz = component.layout_xz_mm
    tips = np.stack((xz[:, 0], np.full(len(xz), float(tip_y_mm)), xz[:, 1]), axis=1) + shift
    # R: Rodrigues about k = (-cos a, 0, sin a), +Y -> (-s_t s_a, c_t, -s_t c_a); exactly I untilted
    k = np.stack((-c_a, np.zeros_like(c_a), s_a), axis=1)
    cross = np.zeros((len(k), 3, 3))
    cross[:, 0, 1], cross[:, 0, 2] = -k[:, 2], k[:, 1]
    cross[:, 1, 0], cross[:, 1, 2] = k[:, 2], -k[:, 0]
    cross[:, 2, 0], cross[:, 2, 1] = -k[:, 1], k[:, 0]
    rot = np.eye(3) + s_t[:, None, None] * cross + (1.0 - c_t)[:, None, None] * (cross @ cross)
    # S: I + (q' - 1) e e^T + (q'' - 1) f f^T, e the major axis (x, z), f square to it; exactly I round
    q = pins.out_of_round_ratio
    s_e, c_e = np.sin(pins.ellipse_angle_rad), np.cos(pins.ellipse_angle_rad)
    e = np.stack((s_e, np.zeros_like(s_e), c_e), axis=1)
    f = np.stack((c_e, np.zeros_like(c_e), -s_e), axis=1)
    major, minor = 2 * q / (1 + q) - 1.0, 2 / (1 + q) - 1.0
    stretch = np.eye(3) + major[:, None, None] * e[:, :, None] * e[:, None, :]
    stretch = stretch + minor[:, None, None] * f[:, :, None] * f[:, None, :]
    return tips, rot @ stretch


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
    pins : PinDraw or None
        The pins' draw when the part's pins deviate, else None (the nominal pins).
    gripped_axes : (N, 3) ndarray or None
        The pins' unit axes (tip to root) in frame R at shaft angle 0; None: all +Y.
    axes : (N, 3) ndarray
        The pins' unit axes at the first view's true pose (property).
    plane_a_crossings_mm : (N, 3) ndarray
        Where each pin's axis crosses plane A (y = 0) at the first view's true pose, mm
        (property): the tip itself moved up to y = 0 for a straight pin, not for a bent one.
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
    pins: PinDraw | None = None  # None: the nominal pins
    gripped_axes: np.ndarray | None = None  # (N, 3) pin axes at shaft angle 0; None: +Y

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

    @property
    def axes(self) -> np.ndarray:
        """(N, 3) the pins' unit axes (tip to root) at the first view's true pose."""
        if self.gripped_axes is None:
            return np.tile([0.0, 1.0, 0.0], (len(self.gripped_tips_mm), 1))
        return points_at_views(self.gripped_axes, self.commanded_rad[:1], np.zeros((1, 2)))[0]

    @property
    def plane_a_crossings_mm(self) -> np.ndarray:
        """(N, 3) where each pin's axis crosses plane A (y = 0) at the first view's true pose, mm."""
        tips, axes = self.tips_mm, self.axes
        out = tips - (tips[:, 1] / axes[:, 1])[:, None] * axes
        out[:, 1] = 0.0
        return out


def draw_trial(
    component: ComponentSpec,
    rig: RigSpec,
    commanded_rad: np.ndarray,
    rng: np.random.Generator,
    angle_error_deg: float | None = None,
) -> TrialDraw:
    """Draw one trial's grip, shaft angle errors and runout from ``rng``, in that order, and the
    pins from their own stream (:func:`pin_rng`) when the part's pins deviate.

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
    if not any(p.deviates for p in component.pins):
        return TrialDraw(commanded_rad, grip, errors, runout, gripped)
    pins = draw_pins(component, pin_rng(rng))
    tips, maps = pin_frames(component, rig.grip.tip_y_mm, pins)
    nominal, _ = pin_frames(component, rig.grip.tip_y_mm)
    turn = shaft_rotation_matrix(grip.rotation_rad)
    bent = gripped + (tips - nominal) @ turn.T
    return TrialDraw(commanded_rad, grip, errors, runout, bent, pins, maps[:, :, 1] @ turn.T)
