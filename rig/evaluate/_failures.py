"""Why a trial failed, or what of it was left out: reason codes from what the pipeline sees.

Every check reads only what a pipeline run may know -- the features of the images (which pins were
found, hidden or merged in each view), the fit (its view angles and tips) and the manifest (the
commanded angles, the part's drawing and the rig's stated tolerances) -- never truth.json.

The plausibility checks (:func:`angle_check`, :func:`volume_check`) refuse a fit that the machine
could not have produced with a part in tolerance: their limits come from the machine's stated
tolerances, never from the error levels a study draws.  Each error source the checks allow for has
a stated twin beside its drawn level (None: the drawn level): the gripper's placement tolerance
(``[grip] placement_tolerance_mm``, ``placement_tolerance_deg`` beside ``offset_mm``,
``rotation_deg``), the bearing's runout (``[runout] tolerance_um`` beside ``amplitude_um``), the
drive's amplitude (``[shaft] tolerance_deg`` beside ``amplitude_deg``) and the leads' bend
(the pins' ``bend_tolerance_deg`` beside ``tilt_bound_deg``).  A study that turns a source off
(``rig budget``: the grip exact, the pins straight) zeroes the drawn level and keeps the stated
one, so every cell of a study is checked by the same limits.

A tip's allowance across the axis (:func:`volume_limits_mm`), pin p at radius r_p (mm) of length
L_p (mm), with the stated placement tolerance (P mm, Q rad), bend tolerance b_p and runout R (mm):

    VOLUME_FACTOR * (sqrt(2) P + Q r_p)  +  L_p sin(b_p)  +  R  +  VOLUME_MARGIN_MM

the grip's worst case with room for its normal draws, the lean of a lead bent within tolerance
(a hard bound: an 8 mm lead bent 0.5 deg moves its tip 70 um), the rotation centre's shift at the
first view (a hard bound), and the fit's own error; along the axis DEPTH_LIMIT_MM + L_p (1 - cos
b_p).  A lead's diameter tolerance and out-of-round section move its silhouette's edges, not its
axis: they add nothing to the tip's place (their effect on the estimate, micrometres, is the
fit's).  The shaft's angle errors and the axis calibration move the estimate only by the fit's
error (the non-iterative fit, which takes the commanded angles, by up to r_p times the angle
error, 0.09 mm at 10 mm and 0.5 deg): well inside the grip's allowance at a gripper's usual
tolerance; with a precise fixture stated, an estimate that far off is what the check is for.

A fitted view angle's allowance (:func:`angle_check`): the stated shaft model's mean, and
ANGLE_LIMIT_SIGMAS of its standard deviations plus ANGLE_MARGIN_DEG about it, plus what the
runout makes of it: the centre of view k moves by up to 2R from view 0's, which a fit without
runout reads as a rotation of at most 2R / rms_k (rad), rms_k the root-mean-square depth (along
the line of sight) of the nominal tips at view k (Cauchy-Schwarz on the least-squares angle).

A trial's record (:func:`rig.evaluate.estimate_trial`) carries ``reason`` (None, or a code of
:data:`REASONS` when it has no estimate) and ``notes``: per view or per pin, what was left out of a
trial that still has its estimate.  ``rig score`` lists both (``failed`` and ``degraded``) and
counts them by reason (``failure_reasons``, ``degraded_reasons``).
"""

from __future__ import annotations

import numpy as np

from pipeline.camera import rotate_about_axis
from rig.core import ComponentSpec, RigSpec
from rig.sim import angle_error_prior

from ._model import part_model

__all__ = [
    "REASONS",
    "ANGLE_LIMIT_SIGMAS",
    "ANGLE_MARGIN_DEG",
    "VOLUME_FACTOR",
    "VOLUME_MARGIN_MM",
    "DEPTH_LIMIT_MM",
    "unfittable",
    "notes",
    "angle_check",
    "volume_limits_mm",
    "volume_check",
    "count_reasons",
]

REASONS = {
    "pin_not_seen": "a pin shows no silhouette (hidden, or missing from the part) in all but at most one view: "
    "it cannot be located",
    "pins_merged": "a pin's silhouette merges with another pin's in all but at most one view: it cannot be located",
    "no_pins_visible": "a view shows no measurable pin (a blank, dark or saturated image)",
    "angle_beyond_model": "a fitted view angle is further from its commanded angle than the rig's stated shaft "
    "angle-error model and runout allow (a slipped belt, a wrong angle list)",
    "outside_calibrated_volume": "the estimated tips lie outside the volume the rig's placement tolerance, the "
    "part's bend tolerance and the runout allow (a part gripped far off its nominal pose)",
    "fit_failed": "the pose fit failed for another reason (degenerate geometry, a non-finite result)",
    "envelope_failed": "the envelope found no consistent pin regions",
}


# a fitted view angle may differ from its commanded one by the model's mean and this many of its
# standard deviations (5: a false alarm about once in 3 million views under a normal model), plus
# the fit's own angle noise (~0.01 deg with features good to 0.05 px; 0.05 deg leaves room)
ANGLE_LIMIT_SIGMAS = 5.0


ANGLE_MARGIN_DEG = 0.05


# a tip may lie this many times the grip's stated worst case from its nominal place (the grip
# model's normal draws reach the bound at 3 sigma: twice the bound is 6 sigma), plus the fit's error
VOLUME_FACTOR = 2.0


VOLUME_MARGIN_MM = 0.05


# the grip holds the tips at the rig's tip height: a tip further off along the axis (beyond a bent
# lead's drop) is not seated
DEPTH_LIMIT_MM = 0.5


def unfittable(valid: np.ndarray, hidden: np.ndarray, merged: np.ndarray, names, error: str) -> tuple[str, str]:
    """Reason code and message for a trial whose fit raised ``error``.

    Parameters
    ----------
    valid, hidden, merged : (K, N) bool, the views' feature flags
    names : (N,) pin names
    """
    valid, hidden, merged = (np.asarray(a, bool) for a in (valid, hidden, merged))
    n_views = len(valid)
    seen = valid.sum(axis=0)
    short = np.nonzero(seen < 2)[0]
    if short.size:
        p = int(short[np.argmin(seen[short])])
        n_merged, n_hidden = int(merged[:, p].sum()), int((~valid[:, p] & ~merged[:, p]).sum())
        code = "pins_merged" if n_merged > n_hidden else "pin_not_seen"
        what = "merged with another pin's silhouette" if code == "pins_merged" else "without a silhouette"
        others = [names[q] for q in short if q != p]
        also = f"; also short: {', '.join(others)}" if others else ""
        return code, (
            f"pin {names[p]} measured in {int(seen[p])} of {n_views} views ({what} in "
            f"{max(n_merged, n_hidden)}); a pin needs 2{also}"
        )
    if not valid[0].any():
        return "no_pins_visible", (
            f"the first view, which fixes the frame, shows no measurable pin "
            f"({int(hidden[0].sum())} without a silhouette, {int(merged[0].sum())} merged)"
        )
    return "fit_failed", error


def notes(valid: np.ndarray, hidden: np.ndarray, merged: np.ndarray, views_used: np.ndarray, names) -> list[dict]:
    """What was left out of a trial that has its estimate: a record per view that shows no
    measurable pin, and per pin withheld in more than half of the other views.

    Returns
    -------
    list of {"view": k} or {"pin": name}, with ``reason`` and ``message``
    """
    valid, hidden, merged = (np.asarray(a, bool) for a in (valid, hidden, merged))
    out = []
    for k in np.nonzero(~valid.any(axis=1))[0]:
        left_out = "left out of the fit" if not views_used[k] else "kept, as the first view fixes the frame"
        out.append(
            {
                "view": int(k),
                "reason": "no_pins_visible",
                "message": f"view {k} shows no measurable pin ({int(hidden[k].sum())} without a silhouette, "
                f"{int(merged[k].sum())} merged): {left_out}",
            }
        )
    shown = valid.any(axis=1)  # views with something measured
    n = int(shown.sum())
    for p, name in enumerate(names):
        lost = ~valid[shown, p]
        if 2 * int(lost.sum()) > n:
            n_merged = int(merged[shown, p].sum())
            code = "pins_merged" if 2 * n_merged >= int(lost.sum()) else "pin_not_seen"
            out.append(
                {
                    "pin": name,
                    "reason": code,
                    "message": f"pin {name} withheld in {int(lost.sum())} of {n} views with a measured pin "
                    f"({n_merged} merged with another pin)",
                }
            )
    return out


def _runout_angle_rad(component: ComponentSpec, rig: RigSpec, commanded_deg: np.ndarray) -> np.ndarray:
    """(K,) the largest view-angle error the stated runout can feign at each view, rad (module docstring)."""
    nominal = part_model(component, rig).nominal_tips_mm()
    depth = np.array([rotate_about_axis(nominal, np.deg2rad(float(a)))[:, 2] for a in commanded_deg])
    rms = np.sqrt(np.mean(depth**2, axis=1))
    shift = 2 * rig.runout.stated_um * 1e-3
    with np.errstate(divide="ignore", invalid="ignore"):  # no depth spread at a view: nothing to check
        return np.where(shift > 0, shift / rms, 0.0)


def angle_check(
    view_angles_rad: np.ndarray, commanded_deg: np.ndarray, component: ComponentSpec, rig: RigSpec
) -> tuple[str, str] | None:
    """``angle_beyond_model`` when a fitted view angle (from the first view; NaN for views left out)
    is further from its commanded angle than the rig's stated shaft model and runout allow, else None.

    A view's limit is :data:`ANGLE_LIMIT_SIGMAS` standard deviations of the rig's angle-error
    model at its stated amplitude (:func:`rig.sim.angle_error_prior`, ``[shaft] tolerance_deg``,
    else ``amplitude_deg``) plus :data:`ANGLE_MARGIN_DEG` plus the angle the stated runout can
    feign at that view (module docstring), about the model's mean; the first view, which fixes the
    frame, is not checked.

    Parameters
    ----------
    view_angles_rad : array_like, shape (K,)
        Fitted shaft angle of each view from the first view, rad; NaN for views left out of the fit.
    commanded_deg : array_like, shape (K,)
        Commanded shaft angle of each view, deg.
    component : rig.core.ComponentSpec
        The part (its nominal layout sets how far the runout can turn a fitted angle).
    rig : rig.core.RigSpec
        The rig whose ``shaft`` model and ``runout`` (their stated tolerances) bound the angle errors.

    Returns
    -------
    tuple of (str, str) or None
        (``"angle_beyond_model"``, a one-line message naming the view, its deviation and the limit,
        deg) for the view furthest beyond its limit; None when every view is within.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.evaluate import angle_check
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> commanded = np.arange(8) * 45.0
    >>> print(angle_check(np.deg2rad(commanded), commanded, part, rig))  # as commanded
    None
    >>> fitted = np.deg2rad(commanded + [0, 0, 0, 5.0, 0, 0, 0, 0])  # view 3 slipped by 5 deg
    >>> code, message = angle_check(fitted, commanded, part, rig)
    >>> code
    'angle_beyond_model'
    >>> print(message)
    view 3's fitted angle is +5.00 deg from its commanded angle; the rig's uniform model
    (amplitude 0.5 deg) and runout (5 um) allow 1.57 deg
    """
    commanded = np.deg2rad(np.asarray(commanded_deg, float))
    mean, sigma = angle_error_prior(rig.shaft, commanded, amplitude_deg=rig.shaft.stated_deg)
    fitted = np.asarray(view_angles_rad, float)
    deviation = (fitted - (commanded - commanded[0]) - mean + np.pi) % (2 * np.pi) - np.pi
    limit = (
        ANGLE_LIMIT_SIGMAS * sigma
        + np.deg2rad(ANGLE_MARGIN_DEG)
        + _runout_angle_rad(component, rig, np.asarray(commanded_deg, float))
    )
    excess = np.where(np.isfinite(deviation), np.abs(deviation) - limit, -np.inf)
    excess[0] = -np.inf
    k = int(np.argmax(excess))
    if excess[k] <= 0:
        return None
    return "angle_beyond_model", (
        f"view {k}'s fitted angle is {np.rad2deg(deviation[k]):+.2f} deg from its commanded "
        f"angle; the rig's {rig.shaft.model} model (amplitude {rig.shaft.stated_deg:g} deg) "
        f"and runout ({rig.runout.stated_um:g} um) allow {np.rad2deg(limit[k]):.2f} deg"
    )


def volume_limits_mm(component: ComponentSpec, rig: RigSpec) -> tuple[np.ndarray, np.ndarray]:
    """How far each tip may lie from its nominal place: across the axis and along it, mm.

    The allowance of the module docstring, from the part's drawing (its layout, lead lengths and
    bend tolerances) and the rig's stated placement tolerance and runout, never from the error
    levels drawn.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part: its pins' nominal places, ``length_mm`` and ``stated_bend_deg``.
    rig : rig.core.RigSpec
        The rig: its grip's ``stated_tolerance`` and runout's ``stated_um``.

    Returns
    -------
    across_mm, along_mm : ndarray, shape (N,)
        The distance in (x, z) and along the axis (y) a tip may lie from its nominal place, mm.

    Examples
    --------
    An exact grip, straight pins and no runout leave the margin across the axis; an 8 mm lead of
    bend tolerance 1 deg adds its lean, 8 sin(1 deg) = 0.140 mm:

    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.evaluate import volume_limits_mm
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> exact = rig.model_copy(update={"grip": rig.grip.model_copy(update={"offset_mm": 0.0, "rotation_deg": 0.0}),
    ...                                "runout": rig.runout.model_copy(update={"amplitude_um": 0.0})})
    >>> across, along = volume_limits_mm(part, exact)
    >>> across, along
    (array([0.05, 0.05]), array([0.5, 0.5]))
    >>> pins = [p.model_copy(update={"bend_tolerance_deg": 1.0}) for p in part.pins]
    >>> across, along = volume_limits_mm(part.model_copy(update={"pins": pins}), exact)
    >>> np.round(across, 3), np.round(along, 4)
    (array([0.19, 0.19]), array([0.5012, 0.5012]))
    """
    radius = np.hypot(*np.asarray(component.layout_xz_mm, float).T)
    offset_mm, rotation_deg = rig.grip.stated_tolerance
    grip = np.hypot(offset_mm, offset_mm) + np.deg2rad(rotation_deg) * radius
    length = np.array([p.length_mm for p in component.pins])
    bend = np.deg2rad([p.stated_bend_deg for p in component.pins])
    across = VOLUME_FACTOR * grip + length * np.sin(bend) + rig.runout.stated_um * 1e-3 + VOLUME_MARGIN_MM
    return across, DEPTH_LIMIT_MM + length * (1 - np.cos(bend))


def volume_check(
    tips_mm: np.ndarray, commanded_deg: np.ndarray, component: ComponentSpec, rig: RigSpec
) -> tuple[str, str] | None:
    """``outside_calibrated_volume`` when an estimated tip (frame R at the first view's pose) lies
    further from its nominal place than the stated tolerances allow (:func:`volume_limits_mm`), else None.

    Parameters
    ----------
    tips_mm : array_like, shape (N, 3)
        Estimated tips (x, y, z) in frame R at the first view's pose, mm.
    commanded_deg : array_like, shape (K,)
        Commanded shaft angle of each view, deg (the first places the nominal tips).
    component : rig.core.ComponentSpec
        The part: its nominal tips and tolerances.
    rig : rig.core.RigSpec
        The rig: its tip height and stated tolerances.

    Returns
    -------
    tuple of (str, str) or None
        (``"outside_calibrated_volume"``, a one-line message naming the pin, its distances and the
        limits, mm) for the pin furthest outside; None when every tip is inside.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.evaluate import part_model, volume_check
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> nominal = part_model(part, rig).nominal_tips_mm()
    >>> commanded = np.arange(8) * 45.0
    >>> print(volume_check(nominal, commanded, part, rig))  # the nominal part
    None
    >>> code, message = volume_check(nominal + [5.0, 0.0, 0.0], commanded, part, rig)
    >>> code
    'outside_calibrated_volume'
    >>> print(message)
    pin P2's tip is 5.00 mm across and 0.00 mm along the axis from its nominal place; the rig's
    placement tolerance (1 mm, 1 deg), the pin's bend tolerance (0 deg) and runout (5 um) allow
    3.20 mm and 0.50 mm
    """
    model = part_model(component, rig)
    nominal = rotate_about_axis(model.nominal_tips_mm(), np.deg2rad(float(commanded_deg[0])))
    tips = np.asarray(tips_mm, float)
    off_xz = np.hypot(tips[:, 0] - nominal[:, 0], tips[:, 2] - nominal[:, 2])
    off_y = np.abs(tips[:, 1] - nominal[:, 1])
    across, along = volume_limits_mm(component, rig)
    excess = np.maximum(off_xz / across, off_y / along)
    p = int(np.argmax(excess))
    if excess[p] <= 1:
        return None
    offset_mm, rotation_deg = rig.grip.stated_tolerance
    return "outside_calibrated_volume", (
        f"pin {model.names[p]}'s tip is {off_xz[p]:.2f} mm across and "
        f"{off_y[p]:.2f} mm along the axis from its nominal place; the rig's placement tolerance "
        f"({offset_mm:g} mm, {rotation_deg:g} deg), the pin's bend tolerance "
        f"({component.pins[p].stated_bend_deg:g} deg) and runout ({rig.runout.stated_um:g} um) "
        f"allow {across[p]:.2f} mm and {along[p]:.2f} mm"
    )


def count_reasons(records) -> dict:
    """{reason: count} over records with a ``reason``, in the order of :data:`REASONS`."""
    counts = {}
    for r in records:
        counts[r["reason"]] = counts.get(r["reason"], 0) + 1
    order = list(REASONS)
    return dict(sorted(counts.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order else len(order)))
