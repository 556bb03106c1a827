"""Geometric truth check of the renderer: rendered silhouette edges against the analytic projection.

Pins at known positions are rendered at several shaft angles (with the rig's axis tilt); along
image rows near line L each silhouette edge is measured with the area-sum estimator (the sum of
the normalised profile across the edge, exact for a box-filtered straight edge) and compared with
where the pin's tangent generator from the optical centre crosses the row centre
(:func:`rig.sim.edge_u_at_row`).  Bias and spread are reported per render setting, with the
rays each setting traced (adaptive sampling traces the full count only near silhouettes).

Shiny leads (:func:`check_shiny`): the same pins, tin-plated (a GGX rough conductor of roughness
alpha, :attr:`rig.core.PinSpec.finish`), against the same black-pin truth.  At grazing incidence
the tin reflects the backlight behind the part into the camera: a bright rim inside the
silhouette, which the area-sum estimator reads as an edge moved into the pin by the rim's
integrated brightness.  The bias is reported as ``inward_px`` (positive: the edge lies inside the
truth, the silhouette looks narrower).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict

import numpy as np

from rig.core import AxisSpec, ComponentSpec, RigSpec, RunoutSpec
from rig.render import TIN_ETA, TIN_K, TIN_WAVELENGTH_NM, MitsubaRenderer, RenderSettings
from rig.sim import Camera, GripPose, describe_scene, edge_u_at_row, part_to_axis, view_truth

__all__ = [
    "HALF_WINDOW_PX",
    "CLEARANCE_PX",
    "CHECK_PINS",
    "CHECK_ANGLES_DEG",
    "DEFAULT_SETTINGS",
    "check_component",
    "check_rig",
    "area_sum_edge",
    "measure",
    "check_render",
    "SHINY_ROUGHNESS",
    "check_shiny",
]

HALF_WINDOW_PX = 4  # estimator window: the edge's pixel +- this many


CLEARANCE_PX = 7  # an edge is measured only if no other edge is this close in its row


# (x_mm, z_mm, diameter_mm): spread over radii and sizes so edges fall at many sub-pixel phases
CHECK_PINS = ((0.0, 0.0, 1.0), (6.0, 3.0, 0.6), (-8.0, -4.0, 1.0), (11.0, -7.0, 0.8), (-3.5, 9.0, 0.64))


CHECK_ANGLES_DEG = (0.0, 23.0, 61.0, 137.0)


SHINY_ROUGHNESS = (0.05, 0.1, 0.2, 0.4)  # GGX alphas of check_shiny: polished to satin tin


DEFAULT_SETTINGS = (
    RenderSettings(16, "multijitter"),
    RenderSettings(64, "multijitter"),
    RenderSettings(64, "multijitter", sampling="full"),
    RenderSettings(256, "multijitter"),
    RenderSettings(64, "stratified"),
    RenderSettings(64, "independent"),
    RenderSettings(64, "multijitter", "native", "box", "full"),
    RenderSettings(64, "ldsampler", "native", "box", "full"),
    RenderSettings(64, "independent", "native", "box", "full"),
    RenderSettings(64, "multijitter", "native", "gaussian", "full"),
)


SQUARE_ROTATION_STEP_DEG = 17.0  # check pin i's square section is turned by 17 i deg: many corner phases


def check_component(
    finish: str = "black", roughness_alpha: float = 0.0, pins=CHECK_PINS, section: str = "round"
) -> ComponentSpec:
    """The check's part: flat pins (x_mm, z_mm, diameter_mm) at known positions (default
    :data:`CHECK_PINS`), all of one finish (:attr:`rig.core.PinSpec.finish`, with its GGX
    ``roughness_alpha``); ``section="square"`` makes pin i a square prism of side diameter_mm
    turned by ``SQUARE_ROTATION_STEP_DEG * i`` about its axis."""
    shapes = [
        {"diameter_mm": d}
        if section == "round"
        else {"section": "rect", "side_mm": (d, d), "section_rotation_deg": SQUARE_ROTATION_STEP_DEG * i}
        for i, (_, _, d) in enumerate(pins)
    ]
    pins = [
        {
            "name": f"C{i + 1}",
            "x_mm": x,
            "z_mm": z,
            **shapes[i],
            "length_mm": 8.0,
            "finish": finish,
            "roughness_alpha": roughness_alpha,
        }
        for i, (x, z, _) in enumerate(pins)
    ]
    return ComponentSpec.model_validate(
        {"name": "check", "pins": pins, "body": {"center_mm": [0.0, 0.0], "size_mm": [2.0, 2.0], "height_mm": 1.0}}
    )


def check_rig(rig: RigSpec) -> RigSpec:
    """The rig with a small axis tilt (so edges are slanted) and no runout."""
    return rig.model_copy(update={"axis": AxisSpec(tilt_deg=(0.3, -0.2)), "runout": RunoutSpec(amplitude_um=0.0)})


def area_sum_edge(row: np.ndarray, x0: int, u_guess: float, background_left: bool) -> float:
    """Sub-pixel u of one edge in a row of a linear image (background 1, pin 0).

    ``row[i]`` is pixel x0 + i; the window is ``HALF_WINDOW_PX`` pixels either side of the
    guess and must hold exactly one edge.  The light in the window, summed, is the width of its
    background part: exact for a box-filtered straight edge.

    Parameters
    ----------
    row : ndarray, shape (w,)
        One row of a linear image, background 1 and pin 0 (values clipped to [0, 1]).
    x0 : int
        Sensor column of ``row[0]``, px.
    u_guess : float
        Where the edge is expected, px (continuous: pixel i covers [i, i + 1)).
    background_left : bool
        The background is left of the edge (a pin's left edge), else right of it.

    Returns
    -------
    float
        The edge's u, px.

    Examples
    --------
    Background up to u = 110.3, then the pin: pixel 110 is 30 % light:

    >>> import numpy as np
    >>> from rig.harness import area_sum_edge
    >>> row = np.zeros(20)
    >>> row[:10], row[10] = 1.0, 0.3  # row[i] is pixel 100 + i
    >>> round(area_sum_edge(row, 100, 110.0, background_left=True), 9)
    110.3
    """
    lo = int(math.floor(u_guess)) - HALF_WINDOW_PX
    hi = lo + 2 * HALF_WINDOW_PX + 1
    light = float(np.sum(np.clip(row[lo - x0 : hi - x0], 0.0, 1.0), dtype=np.float64))
    return lo + light if background_left else hi - light


def measure(
    rig: RigSpec,
    settings: RenderSettings,
    *,
    rows: int = 24,
    angles_deg=CHECK_ANGLES_DEG,
    variant: str | None = None,
    seed: int = 0,
    finish: str = "black",
    roughness_alpha: float = 0.0,
    pins=CHECK_PINS,
    section: str = "round",
) -> dict:
    """Edge residuals (measured - analytic, px) of one setting; see the module notes.

    Parameters
    ----------
    rig : rig.core.RigSpec
        The rig; the check tilts its axis by (0.3, -0.2) deg and removes its runout
        (:func:`check_rig`).
    settings : rig.render.RenderSettings
        How pixels are integrated.
    rows : int, optional
        Image rows around line L rendered and measured per view, px.
    angles_deg : sequence of float, optional
        Shaft angles of the views, deg (default :data:`CHECK_ANGLES_DEG`).
    variant : str, optional
        Mitsuba variant (default: automatic choice).
    seed : int, optional
        Render seed of the first view (view a renders with ``seed + a``).
    finish, roughness_alpha : optional
        The check pins' finish (default ``black``) and, for ``tin``, its GGX roughness alpha.
    pins : sequence of (x_mm, z_mm, diameter_mm), optional
        The check's pins (default :data:`CHECK_PINS`).
    section : {"round", "square"}, optional
        Round pins (default) or square prisms of side diameter_mm (:func:`check_component`),
        measured against the prism's truth (its lateral edges through the extreme corners).

    Returns
    -------
    dict
        ``setting`` (the settings as a dict), ``variant``, ``finish``, ``roughness_alpha``, ``section``,
        ``bias_px`` (mean residual of left and right edges), ``max_abs_bias_px``, ``mean_px``,
        ``std_px``, ``max_abs_edge_bias_px``, ``max_abs_px`` (px), ``inward_px`` and
        ``inward_std_px`` (the mean and single-row spread of how far the edge lies inside the
        truth, towards the pin's axis: left residuals as they are, right ones negated, px),
        ``inward_edge_range_px`` (the least and greatest of the edges' mean inward residuals, px),
        ``centre_shift_range_px`` (the least and greatest shift in u of a pin's centre line, the mean
        of its two edges' residuals, over the pins and views with both edges measured; None without
        any, px),
        ``edges``, ``samples``, ``render_s`` (the renders' time, s), ``rays`` (rays traced) and
        ``pixels`` (pixels rendered).

    Raises
    ------
    ValueError
        Settings that :meth:`rig.render.RenderSettings.check` refuses, or no usable Mitsuba variant.

    Examples
    --------
    Needs Mitsuba and renders (seconds); ``rig check-render`` measures each of
    :data:`DEFAULT_SETTINGS` this way::

        from rig.core import load_rig
        from rig.harness import measure
        from rig.render import RenderSettings

        result = measure(load_rig("default"), RenderSettings(64, "multijitter"))
        result["bias_px"], result["std_px"]  # px
    """
    rig = check_rig(rig)
    component = check_component(finish, roughness_alpha, pins, section)
    camera = Camera.from_spec(rig)
    renderer = MitsubaRenderer(describe_scene(component, rig), settings, variant, verbose=False)
    grip = GripPose(0.0, 0.0, 0.0)
    width, height = camera.resolution_px
    y0 = int(round(camera.principal_point_px[1])) - rows // 2
    residuals = {"left": [], "right": []}
    per_edge, per_edge_inward, centre_shifts = [], [], []
    elapsed, pixels = 0.0, 0
    for a, angle in enumerate(angles_deg):
        truth = view_truth(camera, component, grip, rig.grip.tip_y_mm, math.radians(angle), (0.0, 0.0))
        lines = [(pin, side) for pin in range(len(truth)) for side in range(2)]
        us = np.array(
            [[edge_u_at_row(truth[p]["silhouette_lines_uv"][s], y0 + j + 0.5) for j in range(rows)] for p, s in lines]
        )
        x0 = max(int(us.min()) - 2 * HALF_WINDOW_PX, 0)
        x1 = min(int(us.max()) + 2 * HALF_WINDOW_PX + 2, width)
        renderer.set_pose(part_to_axis(grip, math.radians(angle)))
        start = time.perf_counter()
        image = renderer.render((x0, y0, x1 - x0, rows), seed + a)
        elapsed += time.perf_counter() - start
        pixels += image.size
        edge_means = {}
        for e, (p, side) in enumerate(lines):
            found = []
            for j in range(rows):
                others = np.delete(us[:, j], e)
                if np.min(np.abs(others - us[e, j])) < CLEARANCE_PX:
                    continue  # another silhouette's edge is inside the estimator's window
                if any(us[2 * q, j] < us[e, j] < us[2 * q + 1, j] for q in range(len(truth)) if q != p):
                    continue  # hidden in another pin's silhouette (in front of it or behind it)
                u = area_sum_edge(image[j], x0, us[e, j], background_left=side == 0)
                found.append(u - us[e, j])
            if found:
                residuals["left" if side == 0 else "right"] += found
                per_edge.append(float(np.mean(found)))
                per_edge_inward.append(per_edge[-1] if side == 0 else -per_edge[-1])
                edge_means[p, side] = per_edge[-1]
        centre_shifts += [
            (edge_means[p, 0] + edge_means[p, 1]) / 2 for p, s in edge_means if s == 1 and (p, 0) in edge_means
        ]
    both = np.array(residuals["left"] + residuals["right"])
    inward = np.array(residuals["left"] + [-r for r in residuals["right"]])
    bias = {side: float(np.mean(v)) for side, v in residuals.items() if v}
    return {
        "setting": asdict(settings),
        "variant": renderer.variant,
        "finish": finish,
        "roughness_alpha": roughness_alpha,
        "section": section,
        "bias_px": bias,
        "inward_px": float(inward.mean()),
        "inward_std_px": float(inward.std(ddof=1)),
        "inward_edge_range_px": [min(per_edge_inward), max(per_edge_inward)],
        "centre_shift_range_px": [min(centre_shifts), max(centre_shifts)] if centre_shifts else None,
        "max_abs_bias_px": max(abs(b) for b in bias.values()),
        "mean_px": float(both.mean()),
        "std_px": float(both.std(ddof=1)),
        "max_abs_edge_bias_px": float(np.max(np.abs(per_edge))),
        "max_abs_px": float(np.max(np.abs(both))),
        "edges": len(per_edge),
        "samples": int(both.size),
        "render_s": elapsed,
        "rays": renderer.rays_traced,
        "pixels": pixels,
    }


def check_render(
    rig: RigSpec,
    settings=DEFAULT_SETTINGS,
    *,
    rows: int = 24,
    angles_deg=CHECK_ANGLES_DEG,
    variant: str | None = None,
    progress=None,
) -> dict:
    """Measure every setting; pick as recommended the cheapest (fewest rays) crop-invariant (``ray``)
    one whose bias is within 0.005 px and single-row spread within 0.01 px.

    Parameters
    ----------
    rig : rig.core.RigSpec
        The rig; its ``[render]`` spp and sampler (with adaptive sampling) are the default setting.
    settings : sequence of rig.render.RenderSettings, optional
        The settings to measure (default :data:`DEFAULT_SETTINGS`).
    rows : int, optional
        Image rows around line L measured per view, px.
    angles_deg : sequence of float, optional
        Shaft angles of the views, deg.
    variant : str, optional
        Mitsuba variant (default: automatic choice).
    progress : callable, optional
        Called with each setting's :func:`measure` result as it finishes.

    Returns
    -------
    dict
        ``default`` (the rig's setting), its ``max_abs_bias_px`` and ``std_px`` (None when it was not
        measured), ``recommended`` (a setting or None), ``rows``, ``angles_deg``, ``pins`` (the check
        part's (x_mm, z_mm, diameter_mm)) and ``settings`` (every :func:`measure` result).

    Raises
    ------
    ValueError
        A setting that :meth:`rig.render.RenderSettings.check` refuses, or no usable Mitsuba variant.

    Examples
    --------
    Needs Mitsuba and renders (minutes); ``rig check-render --json outputs/check_render.json`` runs
    it::

        from rig.core import load_rig
        from rig.harness import check_render

        payload = check_render(load_rig("default"))
        payload["recommended"], payload["max_abs_bias_px"]
    """
    results = []
    for s in settings:
        results.append(measure(rig, s, rows=rows, angles_deg=angles_deg, variant=variant))
        if progress is not None:
            progress(results[-1])
    default = RenderSettings(rig.render.spp, rig.render.sampler)
    chosen = next((r for r in results if r["setting"] == asdict(default)), None)
    good = [
        r for r in results if r["setting"]["method"] == "ray" and r["max_abs_bias_px"] <= 0.005 and r["std_px"] <= 0.01
    ]
    recommended = min(good, key=lambda r: r["rays"])["setting"] if good else None
    return {
        "default": asdict(default),
        "max_abs_bias_px": chosen["max_abs_bias_px"] if chosen else None,
        "std_px": chosen["std_px"] if chosen else None,
        "recommended": recommended,
        "rows": rows,
        "angles_deg": list(angles_deg),
        "pins": [list(p) for p in CHECK_PINS],
        "settings": results,
    }


def check_shiny(
    rig: RigSpec,
    roughness_alphas=SHINY_ROUGHNESS,
    *,
    settings: RenderSettings | None = None,
    rows: int = 24,
    angles_deg=CHECK_ANGLES_DEG,
    variant: str | None = None,
    progress=None,
) -> dict:
    """The edge bias of tin-plated leads against the black-pin truth, per GGX roughness.

    The check's pins are rendered black (the reference: its bias is the renderer's own) and tin
    at each roughness alpha, with one setting, and measured as :func:`measure` does.

    Parameters
    ----------
    rig : rig.core.RigSpec
        The rig; its ``[render]`` spp and sampler (adaptive sampling) are the default setting.
    roughness_alphas : sequence of float, optional
        GGX alphas of the tin, each in (0, 1] (default :data:`SHINY_ROUGHNESS`).
    settings : rig.render.RenderSettings, optional
        How pixels are integrated (default the rig's setting).
    rows : int, optional
        Image rows around line L measured per view, px.
    angles_deg : sequence of float, optional
        Shaft angles of the views, deg.
    variant : str, optional
        Mitsuba variant (default: automatic choice).
    progress : callable, optional
        Called with each :func:`measure` result (black first) as it finishes.

    Returns
    -------
    dict
        ``setting``, ``rows``, ``angles_deg``, ``pins``, ``tin_eta`` and ``tin_k`` (the complex
        index used) at ``wavelength_nm``, ``black`` (the black pins' :func:`measure` result) and
        ``tin`` (one result per alpha, in order); in each, ``inward_px`` is the edge bias
        (positive: into the pin), px.

    Raises
    ------
    pydantic.ValidationError
        An alpha outside (0, 1] (the pin spec refuses it).
    ValueError
        Settings the renderer refuses, or no usable Mitsuba variant.

    Examples
    --------
    Needs Mitsuba and renders (tens of seconds); ``rig check-render --finish tin --roughness
    0.05,0.1,0.2,0.4`` runs it::

        from rig.core import load_rig
        from rig.harness import check_shiny

        payload = check_shiny(load_rig("default"), (0.1,))
        payload["black"]["inward_px"], payload["tin"][0]["inward_px"]  # px, the second positive
    """
    settings = settings or RenderSettings(rig.render.spp, rig.render.sampler)
    finishes = [("black", 0.0)] + [("tin", float(a)) for a in roughness_alphas]
    results = []
    for finish, alpha in finishes:
        kwargs = {"rows": rows, "angles_deg": angles_deg, "variant": variant}
        results.append(measure(rig, settings, finish=finish, roughness_alpha=alpha, **kwargs))
        if progress is not None:
            progress(results[-1])
    return {
        "setting": asdict(settings),
        "rows": rows,
        "angles_deg": list(angles_deg),
        "pins": [list(p) for p in CHECK_PINS],
        "wavelength_nm": TIN_WAVELENGTH_NM,
        "tin_eta": TIN_ETA,
        "tin_k": TIN_K,
        "black": results[0],
        "tin": results[1:],
    }
