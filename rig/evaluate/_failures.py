"""Why a trial failed, or what of it was left out: reason codes from what the pipeline sees.

Every check reads only what a pipeline run may know -- the features of the images (which pins were
found, hidden or merged in each view), the fit (its view angles and tips) and the manifest (the
commanded angles, the rig's stated shaft angle-error model and grip bound) -- never truth.json.

A trial's record (:func:`rig.evaluate.estimate_trial`) carries ``reason`` (None, or a code of
:data:`REASONS` when it has no estimate) and ``notes``: per view or per pin, what was left out of a
trial that still has its estimate.  ``rig score`` lists both (``failed`` and ``degraded``) and
counts them by reason (``failure_reasons``, ``degraded_reasons``).
"""

from __future__ import annotations

import numpy as np

from pipeline.camera import rotate_about_axis
from pipeline.features import PartModel
from rig.core import RigSpec
from rig.sim import angle_error_prior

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
    "angle_beyond_model": "a fitted view angle is further from its commanded angle than the rig's shaft "
    "angle-error model allows (a slipped belt, a wrong angle list)",
    "outside_calibrated_volume": "the estimated tips lie outside the volume the rig's grip bound allows "
    "(a part gripped far off its nominal pose)",
    "fit_failed": "the pose fit failed for another reason (degenerate geometry, a non-finite result)",
    "envelope_failed": "the envelope found no consistent pin regions",
}


# a fitted view angle may differ from its commanded one by the model's mean and this many of its
# standard deviations (5: a false alarm about once in 3 million views under a normal model), plus
# the fit's own angle noise (~0.01 deg with features good to 0.05 px; 0.05 deg leaves room)
ANGLE_LIMIT_SIGMAS = 5.0


ANGLE_MARGIN_DEG = 0.05


# a tip may lie this many times the grip's worst case from its nominal place (the grip model's
# normal draws reach the bound at 3 sigma: twice the bound is 6 sigma), plus the fit's error
VOLUME_FACTOR = 2.0


VOLUME_MARGIN_MM = 0.05


# the grip holds the tips at the rig's tip height: a tip further off along the axis is not seated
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


def angle_check(view_angles_rad: np.ndarray, commanded_deg: np.ndarray, rig: RigSpec) -> tuple[str, str] | None:
    """``angle_beyond_model`` when a fitted view angle (from the first view; NaN for views left out)
    is further from its commanded angle than the rig's shaft model allows, else None.

    A view's limit is :data:`ANGLE_LIMIT_SIGMAS` standard deviations of the rig's angle-error
    model (:func:`rig.sim.angle_error_prior`) plus :data:`ANGLE_MARGIN_DEG`, about the model's mean;
    the first view, which fixes the frame, is not checked.

    Parameters
    ----------
    view_angles_rad : array_like, shape (K,)
        Fitted shaft angle of each view from the first view, rad; NaN for views left out of the fit.
    commanded_deg : array_like, shape (K,)
        Commanded shaft angle of each view, deg.
    rig : rig.core.RigSpec
        The rig whose ``shaft`` model bounds the angle errors.

    Returns
    -------
    tuple of (str, str) or None
        (``"angle_beyond_model"``, a one-line message naming the view, its deviation and the limit,
        deg) for the view furthest beyond its limit; None when every view is within.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_rig
    >>> from rig.evaluate import angle_check
    >>> rig = load_rig("default")
    >>> commanded = np.arange(8) * 45.0
    >>> print(angle_check(np.deg2rad(commanded), commanded, rig))  # as commanded
    None
    >>> fitted = np.deg2rad(commanded + [0, 0, 0, 5.0, 0, 0, 0, 0])  # view 3 slipped by 5 deg
    >>> code, message = angle_check(fitted, commanded, rig)
    >>> code
    'angle_beyond_model'
    >>> print(message)
    view 3's fitted angle is +5.00 deg from its commanded angle; the rig's uniform model
    (amplitude 0.5 deg) allows 1.49 deg
    """
    commanded = np.deg2rad(np.asarray(commanded_deg, float))
    mean, sigma = angle_error_prior(rig.shaft, commanded)
    fitted = np.asarray(view_angles_rad, float)
    deviation = (fitted - (commanded - commanded[0]) - mean + np.pi) % (2 * np.pi) - np.pi
    limit = ANGLE_LIMIT_SIGMAS * sigma + np.deg2rad(ANGLE_MARGIN_DEG)
    excess = np.where(np.isfinite(deviation), np.abs(deviation) - limit, -np.inf)
    excess[0] = -np.inf
    k = int(np.argmax(excess))
    if excess[k] <= 0:
        return None
    return "angle_beyond_model", (
        f"view {k}'s fitted angle is {np.rad2deg(deviation[k]):+.2f} deg from its commanded "
        f"angle; the rig's {rig.shaft.model} model (amplitude "
        f"{rig.shaft.amplitude_deg:g} deg) allows {np.rad2deg(limit[k]):.2f} deg"
    )


def volume_limits_mm(model: PartModel, rig: RigSpec) -> np.ndarray:
    """(N,) distance in (x, z) a tip may lie from its nominal place, mm (see :data:`VOLUME_FACTOR`)."""
    radius = np.hypot(*np.asarray(model.layout_xz_mm, float).T)
    worst = np.hypot(rig.grip.offset_mm, rig.grip.offset_mm) + np.deg2rad(rig.grip.rotation_deg) * radius
    return VOLUME_FACTOR * worst + rig.runout.amplitude_um * 1e-3 + VOLUME_MARGIN_MM


def volume_check(
    tips_mm: np.ndarray, model: PartModel, commanded_deg: np.ndarray, rig: RigSpec
) -> tuple[str, str] | None:
    """``outside_calibrated_volume`` when an estimated tip (frame R at the first view's pose) lies
    further from its nominal place than the grip allows, or off the tip height, else None.

    A tip may lie :func:`volume_limits_mm` from its nominal place in (x, z) and
    :data:`DEPTH_LIMIT_MM` from it along the axis (y).

    Parameters
    ----------
    tips_mm : array_like, shape (N, 3)
        Estimated tips (x, y, z) in frame R at the first view's pose, mm.
    model : pipeline.features.PartModel
        The nominal part (:func:`rig.evaluate.part_model`).
    commanded_deg : array_like, shape (K,)
        Commanded shaft angle of each view, deg (the first places the nominal tips).
    rig : rig.core.RigSpec
        The rig whose grip bounds (offset, mm; rotation, deg) and runout set the volume.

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
    >>> rig = load_rig("default")
    >>> model = part_model(load_component("table1-2pin"), rig)
    >>> commanded = np.arange(8) * 45.0
    >>> print(volume_check(model.nominal_tips_mm(), model, commanded, rig))  # the nominal part
    None
    >>> code, message = volume_check(model.nominal_tips_mm() + [5.0, 0.0, 0.0], model, commanded, rig)
    >>> code
    'outside_calibrated_volume'
    >>> print(message)
    pin P2's tip is 5.00 mm across and 0.00 mm along the axis from its nominal place; the rig's
    grip (offset 1 mm, rotation 1 deg) allows 3.20 mm and 0.5 mm
    """
    nominal = rotate_about_axis(model.nominal_tips_mm(), np.deg2rad(float(commanded_deg[0])))
    tips = np.asarray(tips_mm, float)
    off_xz = np.hypot(tips[:, 0] - nominal[:, 0], tips[:, 2] - nominal[:, 2])
    off_y = np.abs(tips[:, 1] - nominal[:, 1])
    limit = volume_limits_mm(model, rig)
    excess = np.maximum(off_xz / limit, off_y / DEPTH_LIMIT_MM)
    p = int(np.argmax(excess))
    if excess[p] <= 1:
        return None
    return "outside_calibrated_volume", (
        f"pin {model.names[p]}'s tip is {off_xz[p]:.2f} mm across and "
        f"{off_y[p]:.2f} mm along the axis from its nominal place; the rig's grip "
        f"(offset {rig.grip.offset_mm:g} mm, rotation {rig.grip.rotation_deg:g} deg) "
        f"allows {limit[p]:.2f} mm and {DEPTH_LIMIT_MM:g} mm"
    )


def count_reasons(records) -> dict:
    """{reason: count} over records with a ``reason``, in the order of :data:`REASONS`."""
    counts = {}
    for r in records:
        counts[r["reason"]] = counts.get(r["reason"], 0) + 1
    order = list(REASONS)
    return dict(sorted(counts.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order else len(order)))
