"""Analytic-mode study of the envelope method on DP15 (paper 001, Table 2).

Exact edge points on line L are projected from the true geometry (the tangent points from each
view's optical centre to every pin's circle in plane A, :func:`rig.sim.tangent_points`), the
rig's edge noise is added along L, and :func:`pipeline.envelope.estimate_envelope` runs with the
commanded or the true view angles.  Scored as the paper scores its hardware: pitch error
e = k - 2.77 mm over adjacent pins of a row, and the correction parameters against the true grip.
"""

from __future__ import annotations

import time

import numpy as np

from pipeline.envelope import LineEdges, estimate_envelope
from rig.core import ComponentSpec, RigSpec, UsageError
from rig.evaluate import abs_stats, layout_of, pitch_errors
from rig.sim import (
    Camera,
    GripPose,
    Scenario,
    draw_trial,
    image_errors,
    plan_angles,
    points_at_views,
    rig_calibration,
    tangent_points,
    trial_rng,
)

__all__ = ["line_edges_from_truth", "run_study"]


def line_edges_from_truth(camera: Camera, component: ComponentSpec, tips_at_views_mm: np.ndarray) -> list[LineEdges]:
    """Exact edges on L per view: each pin's tangent points projected; overlapping silhouettes
    merge into one (entering edge of the first, leaving edge of the last).

    Parameters
    ----------
    camera : rig.sim.Camera
        The rig's camera (:meth:`rig.sim.Camera.from_spec`).
    component : rig.core.ComponentSpec
        The part: its pins' diameters, mm.
    tips_at_views_mm : ndarray, shape (K, N, 3)
        Pin positions at each view, frame R, mm (only x and z are used: the cross-section in
        plane A).

    Returns
    -------
    list of pipeline.envelope.LineEdges
        Per view the edge points on L, ``points_uv`` (2, n), px, sorted by u, and their
        ``polarity`` (n,): -1 entering a silhouette, +1 leaving it.

    Examples
    --------
    Two views of the 2-pin part: its pins apart, then one behind the other from the camera:

    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.harness import line_edges_from_truth
    >>> from rig.sim import Camera
    >>> camera = Camera.from_spec(load_rig("default"))
    >>> tips = np.array([[[6.0, -5.0, 8.0], [-4.5, -5.0, 8.0]], [[6.0, -5.0, 8.0], [5.4, -5.0, -4.5]]])
    >>> apart, behind = line_edges_from_truth(camera, load_component("table1-2pin"), tips)
    >>> apart.polarity, behind.polarity  # two silhouettes, then one
    (array([-1,  1, -1,  1]), array([-1,  1]))
    >>> apart.points_uv[1]  # all on line L, the principal point's row
    array([480., 480., 480., 480.])
    """
    out = []
    for at_view in tips_at_views_mm:
        spans = []
        for pin, centre in zip(component.pins, at_view):
            t = tangent_points(camera, centre[[0, 2]], pin.diameter_mm / 2)
            spans.append(camera.project(np.array([[t[0, 0], 0.0, t[0, 1]], [t[1, 0], 0.0, t[1, 1]]])))
        spans.sort(key=lambda s: s[0, 0])
        merged = [spans[0].copy()]
        for s in spans[1:]:
            if s[0, 0] <= merged[-1][1, 0]:
                if s[1, 0] > merged[-1][1, 0]:
                    merged[-1][1] = s[1]
            else:
                merged.append(s.copy())
        pts = np.concatenate(merged).T
        out.append(LineEdges(pts, np.tile([-1, 1], len(merged))))
    return out


def run_study(
    component: ComponentSpec,
    rig: RigSpec,
    *,
    trials: int = 30,
    seed: int = 0,
    angle_error_deg: float = 0.5,
    angles: str = "commanded",
    method: str = "exact",
    resolution_mm: float = 0.002,
    k: int = 8,
    pitch_mm: float = 2.77,
) -> dict:
    """Monte-Carlo of the envelope on a component at the occlusion-free shooting angles.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part (paper 001's DP15: ``load_component("dp15")``).
    rig : rig.core.RigSpec
        The rig: camera, grip bounds, runout and image noise.
    trials : int, optional
        Monte-Carlo trials (default 30, as the paper).
    seed : int, optional
        The run's seed; trial t draws from ``trial_rng(seed, t)``.
    angle_error_deg : float, optional
        Shaft angle error amplitude A, deg.
    angles : str, optional
        The view angles the envelope is given: ``commanded`` (default) or ``true``.
    method : str, optional
        ``exact`` (polygons, default) or ``raster``.
    resolution_mm : float, optional
        Raster cell, mm (``raster`` only).
    k : int, optional
        Number of shooting angles, planned by :func:`rig.sim.plan_angles`.
    pitch_mm : float, optional
        The row pitch of the pitch error e = k - pitch, mm (DP15's 2.77).

    Returns
    -------
    dict
        The settings (``component``, ``rig``, ``trials``, ``seed``, ``angle_error_deg``,
        ``angles``, ``method``, ``resolution_mm``, ``commanded_deg``), ``pitch_error_mm`` (signed
        e) and ``abs_pitch_error_mm`` (|e|, the reading of the paper's Table 2, whose minimum is
        positive), ``correction_error`` (rigid fit and eq. 18: estimated minus true grip, x_mm,
        z_mm, theta_deg, each as |error| statistics), ``centre_error_mm`` (distance of every pin's
        centre from its true (x, z)), the same three for the robust known-radius circle fit under
        ``fit``, ``pins_not_ok``, and ``time_ms`` per part (the envelope call: mean, median, max).
        Statistics are :func:`rig.evaluate.abs_stats` (mean, std, max, min, n), mm or deg.

    Raises
    ------
    rig.core.UsageError
        The part's occlusion leaves no ``k`` shooting angles (:func:`rig.sim.plan_angles`), or
        its pins deviate (bent, toleranced, out of round) or are not round, which this study does
        not image.

    Examples
    --------
    ``rig envelope-study --trials 30`` runs it for each angle source and envelope; two trials:

    >>> from rig.core import load_component, load_rig
    >>> from rig.harness import run_study
    >>> study = run_study(load_component("dp15"), load_rig("default"), trials=2)
    >>> len(study["commanded_deg"]), study["pitch_error_mm"]["n"], study["pins_not_ok"]  # 13 pairs a trial
    (8, 26, 0)
    >>> bool(study["abs_pitch_error_mm"]["max"] < 0.05)  # mm
    True
    """
    if any(p.deviates or p.section != "round" for p in component.pins):  # its edges: nominal circles about the tips
        raise UsageError(
            f"the envelope study images straight, round, nominal pins; {component.name} has bent, toleranced, "
            f"out-of-round or square pins: render it (rig validate) instead"
        )
    try:
        commanded_deg = plan_angles(component, rig, k)
    except ValueError as exc:  # the plan's geometry: no such angles for this part on this rig
        raise UsageError(f"the envelope study's {k} shooting angles: {exc}") from None
    scenario = Scenario.from_specs(component, rig, angle_error_deg=angle_error_deg)
    scenario = Scenario(
        component, rig, tuple(commanded_deg), scenario.angle_error_deg, scenario.noise_um, scenario.quantisation_px
    )
    camera = scenario.camera
    calibration = rig_calibration(rig)
    layout = layout_of(component)
    commanded = np.deg2rad(commanded_deg)
    pitch, centre_err, fit_pitch, fit_err, times, not_ok = [], [], [], [], [], 0
    corr = {"rigid": [], "eq18": []}
    for trial in range(trials):
        rng = trial_rng(seed, trial)
        d = draw_trial(component, rig, commanded, rng, angle_error_deg)
        grip, runout, tips = d.grip, d.runout_mm, d.gripped_tips_mm
        # frame R is the gripped part at shaft angle 0 (where the occlusion plan measures its
        # angles from), so the views' angles are the commanded ones, not shifted to start at 0
        true_angles = commanded + d.angle_errors_rad
        edges = line_edges_from_truth(camera, component, points_at_views(tips, true_angles, runout))
        # the rig's edge noise along L (the v coordinate stays on L: the edges are searched there)
        edges = [
            LineEdges(np.vstack((image_errors(scenario, e.points_uv.T, rng)[:, 0], e.points_uv[1])), e.polarity)
            for e in edges
        ]
        view_angles = true_angles if angles == "true" else commanded
        start = time.perf_counter()
        res = estimate_envelope(
            calibration,
            edges,
            view_angles,
            layout,
            method=method,
            resolution_mm=resolution_mm,
            grip_bound_mm=rig.grip.offset_mm * 1.5,
        )
        times.append((time.perf_counter() - start) * 1e3)
        not_ok += int(np.sum(res.status != "ok"))
        pitch.append(pitch_errors(layout, res.centres_xz, pitch_mm))
        centre_err.append(np.linalg.norm(res.centres_xz - tips[:, [0, 2]], axis=1))
        fit_pitch.append(pitch_errors(layout, res.fit_centres_xz, pitch_mm))
        fit_err.append(np.linalg.norm(res.fit_centres_xz - tips[:, [0, 2]], axis=1))
        for name, c in (("rigid", res.correction_rigid), ("eq18", res.correction_eq18)):
            corr[name].append(_correction_error(c, grip))
    pitch, fit_pitch = np.concatenate(pitch), np.concatenate(fit_pitch)
    out = {
        "component": component.name,
        "rig": rig.name,
        "trials": trials,
        "seed": seed,
        "angle_error_deg": angle_error_deg,
        "angles": angles,
        "method": method,
        "resolution_mm": resolution_mm if method == "raster" else None,
        "commanded_deg": [float(a) for a in commanded_deg],
        "pitch_error_mm": abs_stats(pitch),
        "abs_pitch_error_mm": abs_stats(np.abs(pitch)),
        "centre_error_mm": abs_stats(np.concatenate(centre_err)),
        "fit": {
            "pitch_error_mm": abs_stats(fit_pitch),
            "abs_pitch_error_mm": abs_stats(np.abs(fit_pitch)),
            "centre_error_mm": abs_stats(np.concatenate(fit_err)),
        },
        "correction_error": {
            name: {key: abs_stats(np.abs([c[i] for c in rows])) for i, key in enumerate(("x_mm", "z_mm", "theta_deg"))}
            for name, rows in corr.items()
        },
        "pins_not_ok": not_ok,
        "time_ms": {"mean": float(np.mean(times)), "median": float(np.median(times)), "max": float(np.max(times))},
    }
    return out


def _correction_error(c, grip: GripPose) -> tuple[float, float, float]:
    """Estimated minus true grip (x, z mm; rotation deg); NaN when no correction was possible."""
    if c is None:
        return (np.nan,) * 3
    return (
        c.offset_x_mm - grip.offset_x_mm,
        c.offset_z_mm - grip.offset_z_mm,
        float(np.rad2deg(c.rotation_rad - grip.rotation_rad)),
    )
