"""Edge-accuracy study: the pipeline's sub-pixel edge operators on renders at known geometry.

The part and views of :func:`rig.harness.check_render` (pins of several diameters at known positions, a
0.3/-0.2 deg axis tilt so edges are slanted and fall at every sub-pixel phase) are rendered once per
samples-per-pixel setting; each render is then seen noise-free and through the sensor model
(shot and read noise, quantisation) at several bit depths, normalised from the image alone
(:func:`pipeline.edges.normalise`), and every free silhouette edge in the rows around line L is
measured with each operator of :mod:`pipeline.edges` and compared with the analytic tangent
projection (:func:`rig.sim.edge_u_at_row`).  The default operator is the one with the smallest
bias on noise-free renders at the rig's spp, ties (within 0.002 px) broken by the spread at the
rig's noise.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pipeline.edges import OPERATORS, EdgeOptions, normalise, profile_edges
from rig.core import RigSpec
from rig.render import MitsubaRenderer, RenderSettings
from rig.sim import Camera, GripPose, describe_scene, edge_u_at_row, part_to_axis, to_digital, view_truth

from ._check_render import CHECK_ANGLES_DEG, CLEARANCE_PX, check_component, check_rig

__all__ = ["MATCH_PX", "check_edges"]

MATCH_PX = 1.0  # a found edge within this of an analytic one is that edge


def _renders(rig: RigSpec, spp: int, rows: int, variant):
    """Linear renders of the check part, each with its window on the sensor and the analytic edge u per (edge, row)."""
    component = check_component()
    camera = Camera.from_spec(rig)
    renderer = MitsubaRenderer(
        describe_scene(component, rig), RenderSettings(spp, rig.render.sampler), variant, verbose=False
    )
    grip = GripPose(0.0, 0.0, 0.0)
    y0 = int(round(camera.principal_point_px[1])) - rows // 2
    out = []
    for a, angle in enumerate(CHECK_ANGLES_DEG):
        truth = view_truth(camera, component, grip, rig.grip.tip_y_mm, math.radians(angle), (0.0, 0.0))
        lines = [(p, s) for p in range(len(truth)) for s in range(2)]
        us = np.array(
            [[edge_u_at_row(truth[p]["silhouette_lines_uv"][s], y0 + j + 0.5) for j in range(rows)] for p, s in lines]
        )
        x0 = max(int(us.min()) - 40, 0)
        x1 = min(int(us.max()) + 40, camera.resolution_px[0])
        # only edges with no other edge close by and not inside another pin's silhouette
        free = np.ones(us.shape, bool)
        for e, (p, _) in enumerate(lines):
            others = np.delete(us, e, axis=0)
            free[e] &= np.min(np.abs(others - us[e]), axis=0) >= CLEARANCE_PX
            for q in range(len(truth)):
                if q != p:
                    free[e] &= ~((us[2 * q] < us[e]) & (us[e] < us[2 * q + 1]))
        renderer.set_pose(part_to_axis(grip, math.radians(angle)))
        window = (x0, y0, x1 - x0, rows)
        out.append((renderer.render(window, a), window, us, free))
    return out


def _residuals(normalised, x0, us, free, operator):
    """Measured minus analytic u of every free edge found by one operator, px."""
    found = profile_edges(normalised, EdgeOptions(operator=operator))
    u = found.position_px + x0
    res = []
    for j in range(normalised.shape[0]):
        on_row = u[found.profile == j]
        if on_row.size == 0:
            continue
        truth = us[free[:, j], j]
        d = on_row[None, :] - truth[:, None]
        best = np.argmin(np.abs(d), axis=1)
        hit = np.abs(d[np.arange(truth.size), best]) < MATCH_PX
        res.append(d[np.arange(truth.size), best][hit])
    return np.concatenate(res) if res else np.empty(0)


def check_edges(
    rig: RigSpec, *, spps=(16, 64), bit_depths=(8, 12, 16), rows: int = 24, variant=None, seed: int = 0
) -> dict:
    """Bias and spread of every operator per (spp, noise, bit depth); see the module notes.

    Parameters
    ----------
    rig : rig.core.RigSpec
        The rig (its camera, sensor and render settings); the check tilts its axis by (0.3, -0.2)
        deg, so edges are slanted, and removes its runout.
    spps : tuple of int, optional
        Samples per pixel of the renders (square numbers).
    bit_depths : tuple of int, optional
        Bit depths of the sensor model, besides the noise-free linear image.
    rows : int, optional
        Image rows around line L rendered and measured per view, px.
    variant : str, optional
        Mitsuba variant (default: automatic choice).
    seed : int, optional
        Seed of the sensor noise.

    Returns
    -------
    dict
        ``operator`` (the default picked), its ``max_abs_bias_px`` and ``std_px`` (noise-free
        renders at the rig's spp for the bias, the rig's sensor for the spread), ``reference_spp``,
        ``rows``, ``operators`` (per operator the same two figures, ``noise_free_std_px`` and
        ``ms_per_image``) and ``settings`` (every measurement: operator, spp, noise, bit_depth,
        mean_px, max_abs_bias_px, std_px, max_abs_px, samples, ms_per_image, image_px).

    Raises
    ------
    ValueError
        No usable Mitsuba variant, or render settings that :meth:`rig.render.RenderSettings.check`
        refuses (an spp that is not a square).

    Examples
    --------
    Needs Mitsuba and renders (about a minute); ``rig check-edges --json PATH`` runs it::

        from rig.core import load_rig
        from rig.harness import check_edges

        study = check_edges(load_rig("default"))
        study["operator"], study["max_abs_bias_px"], study["std_px"]  # px
    """
    rig = check_rig(rig)
    rng = np.random.default_rng(seed)
    settings = []
    for spp in spps:
        renders = _renders(rig, spp, rows, variant)
        for depth in (None,) + tuple(bit_depths):
            sensor = rig.sensor if depth is None else rig.sensor.model_copy(update={"bit_depth": depth})
            images = []
            for image, window, us, free in renders:
                if depth is None:
                    images.append((image.astype(np.float64), window[0], us, free))
                else:
                    dn = to_digital(image, sensor, rng, window)
                    images.append((normalise(dn, sensor.black_level_dn), window[0], us, free))
            for op in OPERATORS:
                start = time.perf_counter()
                res = np.concatenate([_residuals(img, x0, us, free, op) for img, x0, us, free in images])
                ms = (time.perf_counter() - start) * 1e3 / len(images)
                settings.append(
                    {
                        "operator": op,
                        "spp": spp,
                        "noise": depth is not None,
                        "bit_depth": depth,
                        "mean_px": float(res.mean()),
                        "max_abs_bias_px": float(abs(res.mean())),
                        "std_px": float(res.std(ddof=1)),
                        "max_abs_px": float(np.abs(res).max()),
                        "samples": int(res.size),
                        "ms_per_image": ms,
                        "image_px": int(images[0][0].size),
                    }
                )
    ref_spp = rig.render.spp if rig.render.spp in spps else max(spps)
    operators = {}
    for op in OPERATORS:
        clean = next(s for s in settings if s["operator"] == op and s["spp"] == ref_spp and not s["noise"])
        noisy = next(
            s
            for s in settings
            if s["operator"] == op and s["spp"] == ref_spp and s["bit_depth"] == rig.sensor.bit_depth
        )
        operators[op] = {
            "max_abs_bias_px": clean["max_abs_bias_px"],
            "std_px": noisy["std_px"],
            "noise_free_std_px": clean["std_px"],
            "ms_per_image": noisy["ms_per_image"],
        }
    least = min(o["max_abs_bias_px"] for o in operators.values())
    near = [op for op, o in operators.items() if o["max_abs_bias_px"] <= least + 0.002]
    chosen = min(near, key=lambda op: operators[op]["std_px"])
    return {
        "operator": chosen,
        "max_abs_bias_px": operators[chosen]["max_abs_bias_px"],
        "std_px": operators[chosen]["std_px"],
        "reference_spp": ref_spp,
        "rows": rows,
        "operators": operators,
        "settings": settings,
    }
