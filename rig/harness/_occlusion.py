"""Occlusion planning as a job: the plan's payload and the render check of its predictions."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from pipeline import occlusion as occ
from pipeline.silhouettes import silhouettes_touch
from rig.core import ComponentSpec, RigSpec, UsageError, figure_png, pyplot, write_bytes_atomic
from rig.render import render_silhouettes
from rig.sim import (
    OcclusionPlan,
    body_occluders_xz,
    focal_length_px,
    free_intervals,
    predicted_error_mm,
    rect_corners,
    split_at_zero,
)

__all__ = [
    "FAR_DEG",
    "SHEET_TILES",
    "FIGURE_DPI",
    "occlusion_payload",
    "polar_plot_png",
    "contact_sheet_png",
    "render_check",
]

FAR_DEG = 0.5  # a disagreement farther than this from a predicted boundary counts as a real one


SHEET_TILES = 24  # renders on the contact sheet


FIGURE_DPI = 110  # the polar plot and the contact sheet


def occlusion_payload(
    component: ComponentSpec,
    rig: RigSpec,
    *,
    k: int,
    method: str,
    grip: str,
    margin_px: float,
    min_separation_deg: float,
    selection: str = "even",
) -> tuple[dict, OcclusionPlan]:
    """The JSON of ``rig occlusion`` without the check, and the plan it came from.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part.
    rig : rig.core.RigSpec
        The rig: camera distance, grip bounds and belt error.
    k : int
        Number of shooting angles to choose, at least 1.
    method : str
        ``exact`` or ``tangent`` (the paper's construction; :data:`rig.sim.METHODS`).
    grip : str
        Grip poses considered: ``box``, ``paper`` or ``nominal`` (:data:`rig.sim.GRIP_SCHEMES`).
    margin_px : float
        Least gap between two silhouettes, px.
    min_separation_deg : float
        Least gap between two chosen angles, deg, positive.
    selection : str, optional
        ``even`` (spread as evenly as the intervals allow, default) or ``crb`` (then moved inside
        the intervals to lower the worst pin's Cramer-Rao bound).

    Returns
    -------
    payload : dict
        The settings, ``free_intervals_deg`` (usable: shrunk by the belt error) and
        ``free_intervals_unshrunk_deg`` (lists of [start, end], deg), ``constructions`` (the paper's
        own beside the chosen method; not for a body that hangs below line L),
        ``chosen_angles_deg`` (k,), deg (empty with ``problem`` when none fit),
        ``predicted_error_um`` (the worst pin's CRB, 1 sigma, um, per selection),
        ``largest_feasible_k``, ``problem`` (None or why no angles) and ``elapsed_ms``.
    plan : rig.sim.OcclusionPlan
        The plan: ``free_deg`` and ``usable_deg`` (M, 2) intervals, deg.

    Raises
    ------
    rig.core.UsageError
        Fewer than 1 angle, a separation that is not positive, or a method, grip scheme or margin
        that :func:`rig.sim.free_intervals` refuses.

    Examples
    --------
    ``rig occlusion --component dp15 --json outputs/occ/dp15.json`` writes this payload:

    >>> from rig.core import load_component, load_rig
    >>> from rig.harness import occlusion_payload
    >>> payload, plan = occlusion_payload(load_component("dp15"), load_rig("default"), k=8, method="exact",
    ...                                   grip="box", margin_px=1.0, min_separation_deg=5.0)
    >>> len(payload["chosen_angles_deg"]), payload["largest_feasible_k"], payload["problem"]
    (8, 12, None)
    >>> round(payload["chosen_angles_deg"][0], 1)  # deg
    8.2
    """
    if k < 1:
        raise UsageError(f"the number of shooting angles must be at least 1, got {k}")
    if not min_separation_deg > 0:
        raise UsageError(f"the least separation of shooting angles must be positive, got {min_separation_deg:g} deg")
    plan = free_intervals(component, rig, method=method, grip=grip, margin_px=margin_px)
    usable = np.deg2rad(plan.usable_deg)
    separation = np.deg2rad(min_separation_deg)
    predicted_um = {}
    try:
        chosen, problem = occ.choose_angles(usable, k, separation), None
        objective = predicted_error_mm(component, rig)
        predicted_um["even"] = objective(chosen) * 1e3
        if selection == "crb":
            chosen = occ.refine_angles(chosen, usable, separation, objective)
            predicted_um["crb"] = objective(chosen) * 1e3
        chosen = np.rad2deg(chosen)
    except ValueError as exc:
        chosen, problem = np.zeros(0), str(exc)
    # the paper's own construction beside the chosen method, before the belt shrink; it knows only
    # pins, so a body hanging below line L leaves it out
    constructions = {}
    tangent = [("tangent_box", "tangent", "box", 0.0), ("tangent_paper_six", "tangent", "paper", 0.0)]
    if body_occluders_xz(component, rig) or any(p.section == "rect" for p in component.pins):
        tangent = []  # the paper's construction is of round pins and knows no body
    for name, m, g, mp in (*tangent, (f"exact_box_margin_{margin_px:g}px", "exact", "box", margin_px)):
        other = free_intervals(component, rig, method=m, grip=g, margin_px=mp)
        constructions[name] = {"intervals_deg": split_at_zero(other.free_deg), "elapsed_ms": other.elapsed_ms}
    payload = {
        "component": component.name,
        "rig": rig.name,
        "method": method,
        "grip": grip,
        "margin_px": margin_px,
        "belt_error_deg": plan.belt_deg,
        "grip_bounds": {"offset_mm": rig.grip.offset_mm, "rotation_deg": rig.grip.rotation_deg},
        "camera_radius_mm": rig.camera.distance_to_axis_mm,
        "pin_diameters_mm": sorted(set(component.diameters_mm.tolist())),
        "free_intervals_deg": split_at_zero(plan.usable_deg),
        "free_intervals_unshrunk_deg": split_at_zero(plan.free_deg),
        "constructions": constructions,
        "k": k,
        "min_separation_deg": min_separation_deg,
        "chosen_angles_deg": chosen.tolist(),
        "selection": selection,
        "predicted_error_um": predicted_um,  # worst pin's CRB (1 sigma), angles free: per selection
        "largest_feasible_k": occ.max_count(usable, separation, limit=int(360 // min_separation_deg) + 1),
        "problem": problem,
        "elapsed_ms": plan.elapsed_ms,
    }
    return payload, plan


def polar_plot_png(component: ComponentSpec, plan: OcclusionPlan, chosen_deg, title: str) -> bytes:
    """Polar plot: commanded angle around (drawn where the camera sits relative to the part),
    occluded / free / usable arcs on the camera circle, the layout inside, the chosen angles.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part, drawn to scale inside the ring.
    plan : rig.sim.OcclusionPlan
        The plan (:func:`occlusion_payload`): its free and usable intervals, deg.
    chosen_deg : sequence of float
        The chosen shooting angles, deg.
    title : str
        The plot's title.

    Returns
    -------
    bytes
        The PNG (:data:`FIGURE_DPI` dots per inch).

    Examples
    --------
    Draws with matplotlib (about a second); ``rig occlusion --component dp15 --json
    outputs/occ/dp15.json --plot outputs/occ/dp15.png`` writes it::

        from rig.core import load_component, load_rig
        from rig.harness import occlusion_payload, polar_plot_png

        component, rig = load_component("dp15"), load_rig("default")
        payload, plan = occlusion_payload(
            component, rig, k=8, method="exact", grip="box", margin_px=1.0, min_separation_deg=5.0
        )
        png = polar_plot_png(component, plan, payload["chosen_angles_deg"], "dp15 on default")
    """
    fig = pyplot().figure(figsize=(6.4, 6.8))
    ax = fig.add_subplot(projection="polar")
    # commanded angle theta puts the camera at (Lz sin t, -Lz cos t) of the part: 0 at the bottom
    ax.set_theta_zero_location("S")
    ax.set_theta_direction(1)
    ring = np.linspace(0, 2 * np.pi, 721)
    ax.plot(ring, np.full_like(ring, 1.0), color="#d62728", lw=6, solid_capstyle="butt", label="occluded")
    for label, ivs, colour, lw in (
        ("free", plan.free_deg, "#98df8a", 6),
        ("usable (belt shrunk)", plan.usable_deg, "#2ca02c", 10),
    ):
        for i, (a, b) in enumerate(np.deg2rad(ivs)):
            t = np.linspace(a, b, max(2, int(np.degrees(b - a) * 4)))
            ax.plot(
                t, np.full_like(t, 1.0), color=colour, lw=lw, solid_capstyle="butt", label=label if i == 0 else None
            )
    for i, a in enumerate(np.deg2rad(np.asarray(chosen_deg, float))):
        ax.plot([a, a], [0.72, 1.12], color="#1f77b4", lw=1.2, label="chosen" if i == 0 else None)
    # layout at scale inside the ring: a pin at (x, z) is seen from the camera side at angle
    # atan2(x, -z) in the same convention, radius scaled so the farthest pin sits at 0.6
    xz = component.layout_xz_mm
    r = np.hypot(xz[:, 0], xz[:, 1])
    scale = 0.6 / max(r.max() + component.diameters_mm.max(), 1e-9)
    ax.scatter(
        np.arctan2(xz[:, 0], -xz[:, 1]),
        r * scale,
        s=(component.diameters_mm * scale * 180) ** 2 + 4,
        color="black",
        label="pins (to scale)",
    )
    ax.set_rmax(1.2)
    ax.set_rticks([])
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.12, -0.14), fontsize=7, ncol=3)
    return figure_png(fig, FIGURE_DPI)


def contact_sheet_png(images, angles_deg, predicted_free, observed_free, title: str) -> bytes:
    """Tiles of renders, each labelled with its angle and both verdicts (red when they differ)."""
    n = len(images)
    cols = 4
    rows = max(1, int(np.ceil(n / cols)))
    h, w = images[0].shape
    fig, axes = pyplot().subplots(rows, cols, figsize=(cols * 3.2, rows * 3.2 * h / w + 0.8), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, img, a, p, o in zip(axes.ravel(), images, angles_deg, predicted_free, observed_free):
        ax.imshow(np.clip(img, 0, 1), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        verdict = lambda free: "free" if free else "touch"  # noqa: E731
        ax.set_title(
            f"{a:.1f} deg  pred {verdict(p)} / obs {verdict(o)}", fontsize=7, color="black" if p == o else "#d62728"
        )
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return figure_png(fig, FIGURE_DPI)


def _sheet_subset(angles, predicted, observed, distance, count=SHEET_TILES) -> np.ndarray:
    """Indices for the contact sheet: every disagreement first, then the nearest angle on each
    side of each predicted boundary, then evenly spread angles, at most ``count``."""
    pick = list(np.flatnonzero(predicted != observed))
    near = np.argsort(distance)
    pick += [i for i in near if i not in pick][: max(0, count // 2 - len(pick))]
    spread = np.linspace(0, len(angles) - 1, count).round().astype(int)
    pick += [i for i in spread if i not in pick]
    return np.array(sorted(pick[:count]))


def render_check(
    component: ComponentSpec, rig: RigSpec, out_dir: Path, *, step_deg: float, spp: int, usable_deg: np.ndarray
) -> dict:
    """Render the part (nominal grip) every ``step_deg``, detect touching silhouettes in each image
    alone, and compare with the exact prediction for that same pose (no grip error, margin 0).

    Writes every render to ``out_dir/renders/view_AAA.AAA.png`` (16-bit) and a contact sheet of
    at most :data:`SHEET_TILES` of them, disagreements first, to ``out_dir/contact_sheet.png``.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part.
    rig : rig.core.RigSpec
        The rig.
    out_dir : pathlib.Path
        Folder for the renders and the contact sheet (created).
    step_deg : float
        Angle step of the sweep from 0 to 360 deg, deg, in (0, 90].
    spp : int
        Samples per pixel of the renders (a square: 4, 16, 64, ...).
    usable_deg : ndarray, shape (M, 2)
        The plan's usable intervals, deg (:attr:`rig.sim.OcclusionPlan.usable_deg`), to count the
        planned views that were observed touching.

    Returns
    -------
    dict
        The ``check`` entry of ``rig occlusion``'s JSON: ``dir``, ``step_deg``, ``spp``, ``views``,
        ``predicted_free_intervals_deg``, ``agreement`` (agree, disagree, disagree_far: farther than
        :data:`FAR_DEG` from a predicted boundary), ``confusion`` (predicted free/touch against
        observed), ``disagreements`` (angle_deg, predicted, observed, distance_to_boundary_deg),
        ``planned_views_swept``, ``planned_views_observed_touching``, ``contact_sheet`` (its path),
        ``contact_sheet_angles_deg`` and ``render_s``.

    Raises
    ------
    rig.core.UsageError
        A step outside (0, 90] deg.
    rig.core.DiskFullError
        No space left while writing the renders.
    ValueError
        No usable Mitsuba variant, or an spp the sampler refuses.

    Examples
    --------
    Needs Mitsuba and renders (minutes at 1 deg); ``rig occlusion --component dp15 --json
    outputs/occ/dp15.json --check outputs/occ/dp15-check --step-deg 5`` runs it::

        from pathlib import Path

        from rig.core import load_component, load_rig
        from rig.harness import occlusion_payload, render_check

        component, rig = load_component("dp15"), load_rig("default")
        payload, plan = occlusion_payload(
            component, rig, k=8, method="exact", grip="box", margin_px=1.0, min_separation_deg=5.0
        )
        check = render_check(
            component, rig, Path("outputs/occ/dp15-check"), step_deg=5.0, spp=16, usable_deg=plan.usable_deg
        )
        check["agreement"]
    """

    if not 0 < step_deg <= 90:
        raise UsageError(f"the check's angle step must be in (0, 90] deg, got {step_deg:g}")
    angles = np.arange(0.0, 360.0 - 1e-9, step_deg)
    lz = rig.camera.distance_to_axis_mm
    occluders = body_occluders_xz(component, rig)
    nominal = occ.exact_free_intervals(
        component.layout_xz_mm,
        component.diameters_mm,
        lz,
        focal_length_px(rig),
        occ.GripBounds(0.0, 0.0),
        0.0,
        "nominal",
        occluders_xz_mm=occluders,
        corners_xz_mm=rect_corners(component.pins),
    )
    predicted_free = occ.in_intervals(np.deg2rad(angles), nominal)
    distance = np.rad2deg(occ.distance_to_boundary(np.deg2rad(angles), nominal))
    start = time.perf_counter()
    images = render_silhouettes(component, rig, angles, spp=spp, crop=True)
    render_s = time.perf_counter() - start
    n = len(component.pins) + len(occluders)  # a body's piece below line L is a silhouette of its own
    observed_free = np.array([not silhouettes_touch(img, n) for img in images])
    renders = out_dir / "renders"
    for a, img in zip(angles, images):
        ok, png = cv2.imencode(".png", np.round(np.clip(img, 0, 1) * 65535).astype(np.uint16))
        write_bytes_atomic(renders / f"view_{a:07.3f}.png", png.tobytes())
    disagree = predicted_free != observed_free
    far = disagree & (distance > FAR_DEG)
    planned = occ.in_intervals(np.deg2rad(angles), np.deg2rad(usable_deg))
    pick = _sheet_subset(angles, predicted_free, observed_free, distance)
    sheet = out_dir / "contact_sheet.png"
    write_bytes_atomic(
        sheet,
        contact_sheet_png(
            [images[i] for i in pick],
            angles[pick],
            predicted_free[pick],
            observed_free[pick],
            f"{component.name} on {rig.name}: renders at nominal grip, {spp} spp (red: verdicts differ)",
        ),
    )
    return {
        "dir": str(out_dir),
        "step_deg": step_deg,
        "spp": spp,
        "views": len(angles),
        "prediction": "exact test at the rendered pose (nominal grip, margin 0 px)",
        "predicted_free_intervals_deg": split_at_zero(np.rad2deg(nominal)),
        "agreement": {
            "agree": int((~disagree).sum()),
            "disagree": int(disagree.sum()),
            "disagree_far": int(far.sum()),
            "far_deg": FAR_DEG,
        },
        "confusion": {
            "predicted_free": {
                "observed_free": int((predicted_free & observed_free).sum()),
                "observed_touch": int((predicted_free & ~observed_free).sum()),
            },
            "predicted_touch": {
                "observed_free": int((~predicted_free & observed_free).sum()),
                "observed_touch": int((~predicted_free & ~observed_free).sum()),
            },
        },
        "disagreements": [
            {
                "angle_deg": float(angles[i]),
                "predicted": "free" if predicted_free[i] else "touch",
                "observed": "free" if observed_free[i] else "touch",
                "distance_to_boundary_deg": float(distance[i]),
            }
            for i in np.flatnonzero(disagree)
        ],
        "planned_views_swept": int(planned.sum()),
        "planned_views_observed_touching": int((planned & ~observed_free).sum()),
        "contact_sheet": str(sheet),
        "contact_sheet_angles_deg": angles[pick].tolist(),
        "render_s": render_s,
    }
