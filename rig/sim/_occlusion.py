"""Occlusion-free shooting intervals and shooting angles of a component on a rig (degrees).

The rig's side of :mod:`pipeline.occlusion`: it reads the nominal layout, the camera and the
grip and belt error bounds from the specs and reports in degrees.  The belt error bound is the
shaft's ``amplitude_deg`` (for the ``normal`` model that is its 3-sigma value, for ``belt`` the
scale of its terms).  The grip bounds are taken as hard limits, although the rig draws the grip
from a normal law whose 3-sigma they are.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from pipeline import occlusion as occ
from pipeline.bounds import tip_crb
from rig.core import ComponentSpec, RigSpec, UsageError

from ._analytic import Scenario
from ._body import body_mesh
from ._camera import rig_calibration
from ._motion import GripPose, points_at_views, tips_in_axis_frame
from ._truth import rect_corners

__all__ = [
    "DEFAULT_MARGIN_PX",
    "DEFAULT_MIN_SEPARATION_DEG",
    "METHODS",
    "GRIP_SCHEMES",
    "SELECTIONS",
    "OcclusionPlan",
    "focal_length_px",
    "grip_bounds",
    "BODY_BAND_ABOVE_PX",
    "body_occluders_xz",
    "free_intervals",
    "predicted_error_mm",
    "plan_angles",
    "split_at_zero",
]

DEFAULT_MARGIN_PX = 1.0  # least gap between two silhouettes in a planned view


DEFAULT_MIN_SEPARATION_DEG = 5.0  # views closer than this add little baseline to triangulate from


METHODS = ("exact", "tangent")


GRIP_SCHEMES = ("box", "paper", "nominal")


@dataclass(frozen=True)
class OcclusionPlan:
    """Free intervals (deg, [start, end] with start in [0, 360)) before and after the belt shrink.

    What :func:`free_intervals` returns.

    Attributes
    ----------
    method : str
        ``exact`` or ``tangent``.
    grip : str
        The grip scheme (``box``, ``paper`` or ``nominal``).
    margin_px : float
        Least gap between two silhouettes, px.
    belt_deg : float
        The belt angle error bound the intervals were shrunk by, deg.
    free_deg : (M, 2) ndarray
        Commanded angles free of occlusion, deg; an interval through 0 has end > 360.
    usable_deg : (M, 2) ndarray
        ``free_deg`` shrunk by ``belt_deg`` at each end.
    elapsed_ms : float
        Time the computation took, ms.

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import free_intervals
    >>> plan = free_intervals(load_component("table1-2pin"), load_rig("default"))
    >>> plan.method, plan.grip, plan.margin_px, plan.belt_deg
    ('exact', 'box', 1.0, 0.5)
    """

    method: str
    grip: str
    margin_px: float
    belt_deg: float
    free_deg: np.ndarray  # (M, 2); an interval through 0 has end > 360
    usable_deg: np.ndarray  # free_deg shrunk by belt_deg at each end
    elapsed_ms: float


def focal_length_px(rig: RigSpec) -> float:
    """The rig's focal length in pixels, f / pitch.

    Parameters
    ----------
    rig : RigSpec
        Its ``camera.focal_length_mm`` (mm) and ``camera.pixel_pitch_um`` (µm).

    Returns
    -------
    float
        px.

    Examples
    --------
    >>> from rig.core import load_rig
    >>> from rig.sim import focal_length_px
    >>> round(focal_length_px(load_rig("default")), 3)  # 16 mm / 4.8 µm
    3333.333
    """
    return rig.camera.focal_length_mm / (rig.camera.pixel_pitch_um * 1e-3)


def grip_bounds(rig: RigSpec) -> occ.GripBounds:
    """The rig's grip bounds for :mod:`pipeline.occlusion`: offset mm, rotation rad."""
    return occ.GripBounds(rig.grip.offset_mm, float(np.deg2rad(rig.grip.rotation_deg)))


BODY_BAND_ABOVE_PX = 5.0  # rows above line L a body must keep out of: the line-L edges average 4 (pipeline.features)


def body_occluders_xz(component: ComponentSpec, rig: RigSpec) -> list[np.ndarray]:
    """The body's extent in the rows the pipeline measures, as occluders for the planner.

    The pipeline finds the pins in the band of rows from line L (the image of plane A, y = 0)
    down past the tips, and their line-L edges in the rows a few either side of L; a body that
    hangs down into that band (its lowest point below :data:`BODY_BAND_ABOVE_PX` rows above L,
    at Lz) hides or merges with the pins behind and in front of it.  Each connected piece of the
    body mesh (the box, or the spec's mesh placed on the roots at the rig's ``grip.tip_y_mm``)
    gives the (x, z) of its vertices below that height and of its edges' crossings of it: their
    convex hull holds the piece's part in the band, whose image columns at any view span those
    points' (:func:`pipeline.occlusion.occluder_gap_px`).  The camera's tilt is not modelled
    (as for the pins in the planner).

    Parameters
    ----------
    component : ComponentSpec
        Its body and pin lengths.
    rig : RigSpec
        Its ``grip.tip_y_mm``, Lz and focal length.

    Returns
    -------
    list of (K, 2) ndarray
        One per piece that reaches into the band, (x, z) in the component frame, mm; none for a
        body on roots above plane A (every part in scenes/).

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import body_occluders_xz
    >>> body_occluders_xz(load_component("table1-2pin"), load_rig("default"))
    []
    """
    root_y = rig.grip.tip_y_mm + max(p.length_mm for p in component.pins)
    top = BODY_BAND_ABOVE_PX * rig.camera.distance_to_axis_mm / focal_length_px(rig)
    whole = body_mesh(component.body, root_y)
    if whole.bounds[0, 1] >= top:
        return []
    pieces = []
    for piece in whole.split(only_watertight=False):
        v = np.asarray(piece.vertices, float)
        edges = np.asarray(piece.edges_unique)
        ya, yb = v[edges[:, 0], 1] - top, v[edges[:, 1], 1] - top
        across = (ya < 0) != (yb < 0)
        t = ya[across] / (ya[across] - yb[across])
        a, b = v[edges[across, 0]], v[edges[across, 1]]
        points = np.concatenate((v[v[:, 1] <= top], a + t[:, None] * (b - a)))
        if len(points):
            pieces.append(points[:, [0, 2]])
    return pieces


def free_intervals(
    component: ComponentSpec,
    rig: RigSpec,
    *,
    method: str = "exact",
    grip: str = "box",
    margin_px: float = DEFAULT_MARGIN_PX,
    belt_deg: float | None = None,
) -> OcclusionPlan:
    """Free shooting intervals of ``component`` on ``rig``.

    Parameters
    ----------
    component : ComponentSpec
        Its nominal layout and diameters, mm, and its body: a body that hangs into the rows
        below line L is an occluder (:func:`body_occluders_xz`), every pin's silhouette kept
        ``margin_px`` from its.
    rig : RigSpec
        Its camera (Lz, focal length in px) and grip bounds.
    method : {"exact", "tangent"}, optional
        ``exact`` (visual-angle test with ``margin_px``) or ``tangent`` (paper 001, eq. 1-8;
        silhouettes that do not overlap, no margin).
    grip : {"box", "paper", "nominal"}, optional
        ``box`` (every grip pose within the rig's bounds), ``paper`` (the six extremes of
        paper 001) or ``nominal``.
    margin_px : float, optional
        Least gap between two silhouettes, px (default :data:`DEFAULT_MARGIN_PX`); 0 for
        ``tangent``.
    belt_deg : float, optional
        Belt angle error bound, deg (default the rig's shaft amplitude_deg).

    Returns
    -------
    OcclusionPlan
        The free intervals and the usable ones (shrunk by ``belt_deg``), deg.

    Raises
    ------
    UsageError
        An unknown method or grip scheme, a margin with the tangent construction, or the tangent
        construction for a body that hangs into the rows below line L.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import free_intervals
    >>> plan = free_intervals(load_component("table1-2pin"), load_rig("default"))
    >>> np.round(plan.free_deg)  # the second interval runs through 0 deg
    array([[ 99., 261.],
           [271., 449.]])
    >>> np.allclose(plan.usable_deg - plan.free_deg, [0.5, -0.5])
    True
    """
    if method not in METHODS:
        raise UsageError(f"unknown occlusion test '{method}' (choose from {', '.join(METHODS)})")
    if grip not in GRIP_SCHEMES:
        raise UsageError(f"unknown grip scheme '{grip}' (choose from {', '.join(GRIP_SCHEMES)})")
    if method == "tangent" and margin_px != 0:
        raise UsageError(
            f"the tangent construction has no pixel margin (got {margin_px:g} px): use a margin of 0 px "
            f"or the exact test"
        )
    rect = any(p.section == "rect" for p in component.pins)
    if method == "tangent" and rect:
        raise UsageError("the tangent construction is of round pins: use the exact test for square or rect pins")
    belt = rig.shaft.amplitude_deg if belt_deg is None else belt_deg
    layout, diameters, lz = component.layout_xz_mm, component.diameters_mm, rig.camera.distance_to_axis_mm
    start = time.perf_counter()
    occluders = body_occluders_xz(component, rig)
    if method == "tangent" and occluders:
        raise UsageError(
            f"the body of {component.name} hangs into the rows below line L and the tangent construction knows "
            "only pins: use the exact test"
        )
    if method == "tangent":
        free = occ.free_complement(occ.tangent_occluded_arcs(layout, diameters, lz, grip_bounds(rig), grip))
    else:
        corners = rect_corners(component.pins) if rect else None  # prisms: their extreme corners at each angle
        free = occ.exact_free_intervals(
            layout,
            diameters,
            lz,
            focal_length_px(rig),
            grip_bounds(rig),
            margin_px,
            grip,
            occluders_xz_mm=occluders,
            corners_xz_mm=corners,
        )
    usable = occ.shrink_intervals(free, np.deg2rad(belt))
    elapsed = (time.perf_counter() - start) * 1e3
    return OcclusionPlan(method, grip, margin_px, belt, np.rad2deg(free), np.rad2deg(usable), elapsed)


SELECTIONS = ("even", "crb")


def predicted_error_mm(component: ComponentSpec, rig: RigSpec):
    """Objective for :func:`pipeline.occlusion.refine_angles`: the Cramer-Rao bound (1 sigma, mm)
    of the worst pin and horizontal coordinate for the nominal part shot at the given absolute
    angles, view angles free as in the joint fit, with the rig's image noise and runout.

    Parameters
    ----------
    component : ComponentSpec
    rig : RigSpec
        Its calibration, image errors (``[image]``) and runout.

    Returns
    -------
    callable
        ``objective(angles_rad) -> float``: the bound, mm, for the (K,) absolute shaft angles
        (rad, in any order).

    Raises
    ------
    SpecError
        A pin leaves the image (:func:`rig.core.check_fits`).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import predicted_error_mm
    >>> objective = predicted_error_mm(load_component("table1-2pin"), load_rig("default"))
    >>> four, eight = objective(np.deg2rad([0, 90, 180, 270])), objective(np.deg2rad(np.arange(0, 360, 45)))
    >>> bool(0 < eight < four < 0.05)  # more views, a lower bound
    True
    """

    scenario = Scenario.from_specs(component, rig)
    calibration = rig_calibration(rig)
    gripped = tips_in_axis_frame(component, GripPose(0.0, 0.0, 0.0), rig.grip.tip_y_mm)
    sigma_px, runout_mm = scenario.image_sigma_px(), scenario.runout_sigma_mm()

    def objective(angles_rad: np.ndarray) -> float:
        angles = np.sort(angles_rad)
        tips = points_at_views(gripped, angles[:1], np.zeros((1, 2)))[0]
        cov = tip_crb(calibration, tips, angles - angles[0], sigma_px, None, runout_mm)
        return float(np.sqrt(cov[:, [0, 2], [0, 2]].max()))

    return objective


def plan_angles(
    component: ComponentSpec,
    rig: RigSpec,
    k: int = 8,
    *,
    min_separation_deg: float = DEFAULT_MIN_SEPARATION_DEG,
    margin_px: float = DEFAULT_MARGIN_PX,
    method: str = "exact",
    grip: str = "box",
    selection: str = "even",
) -> np.ndarray:
    """K commanded shooting angles (deg, ascending in [0, 360)) free of occlusion at every grip
    pose within the rig's bounds and every true angle within its belt error.

    ``selection``: ``even`` spreads them as evenly as the intervals allow
    (:func:`pipeline.occlusion.choose_angles`); ``crb`` then moves them inside the intervals to
    lower the worst pin's Cramer-Rao bound (:func:`pipeline.occlusion.refine_angles` with
    :func:`predicted_error_mm`).

    Parameters
    ----------
    component : ComponentSpec
    rig : RigSpec
    k : int, optional
        K, the number of views (default 8).
    min_separation_deg : float, optional
        Least gap between two planned angles, deg (default :data:`DEFAULT_MIN_SEPARATION_DEG`).
    margin_px, method, grip
        As for :func:`free_intervals`.
    selection : {"even", "crb"}, optional
        How the angles are placed in the intervals.

    Returns
    -------
    (K,) ndarray
        Commanded shooting angles, deg, ascending in [0, 360).

    Raises
    ------
    UsageError
        An unknown selection (or method or grip scheme, :func:`free_intervals`).
    ValueError
        K such angles at least ``min_separation_deg`` apart do not exist; the message names the
        component and rig and gives the largest feasible K (:func:`commanded_angles` reports it
        as a :class:`UsageError`).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import free_intervals, plan_angles
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> angles = plan_angles(part, rig, 4)
    >>> angles.shape, bool(np.all(np.diff(angles) >= 5.0))
    ((4,), True)
    >>> usable = free_intervals(part, rig).usable_deg
    >>> all(any(s <= a <= e or s <= a + 360 <= e for s, e in usable) for a in angles)
    True
    """
    if selection not in SELECTIONS:
        raise UsageError(f"unknown angle selection '{selection}' (choose from {', '.join(SELECTIONS)})")
    plan = free_intervals(component, rig, method=method, grip=grip, margin_px=margin_px)
    usable = np.deg2rad(plan.usable_deg)
    try:
        angles = occ.choose_angles(usable, k, np.deg2rad(min_separation_deg))
    except ValueError as exc:
        raise ValueError(
            f"{component.name} on {rig.name}: {exc} (margin {margin_px:g} px, "
            f"belt error {plan.belt_deg:g} deg, grip {grip})"
        ) from None
    if selection == "crb":
        angles = occ.refine_angles(angles, usable, np.deg2rad(min_separation_deg), predicted_error_mm(component, rig))
    return np.rad2deg(angles)


def split_at_zero(intervals_deg: np.ndarray) -> list[list[float]]:
    """Intervals as [start, end] pairs inside [0, 360]: one through 0 becomes two.

    Parameters
    ----------
    intervals_deg : (M, 2) array_like
        Intervals, deg, start in [0, 360) and end > start (end > 360 wraps through 0).

    Returns
    -------
    list of [float, float]
        Sorted by start; a whole turn stays [start, 360].

    Examples
    --------
    >>> import numpy as np
    >>> from rig.sim import split_at_zero
    >>> np.array(split_at_zero([[350.0, 370.0], [10.0, 20.0]]))
    array([[  0.,  10.],
           [ 10.,  20.],
           [350., 360.]])
    """
    out = []
    for start, end in np.asarray(intervals_deg, float).reshape(-1, 2):
        if end > 360.0 and end - start < 360.0:
            out += [[0.0, end - 360.0], [start, 360.0]]
        else:
            out.append([start, min(end, 360.0)])
    return sorted(out)
