"""Analytic per-view image truth: where each pin's silhouette edges and tip lie in the image.

Projected exactly (double precision) from the true geometry, so that edge extraction can be scored
on its own.  Pins stay parallel to the rotation axis (+Y), so a pin's silhouette sides are the two
generators of its cylinder that touch the planes through the optical centre C = (0, 0, -Lz) and
parallel to +Y: in the (x, z) plane they are the tangent points from C to the pin's circle.
C lies in plane A (y = 0), so on line L (the image of plane A) the edges are the projections of
those tangent points themselves.  The tip feature is the projection of the end-face centre and the
silhouette's lowest image point (the near rim, not the centre; docs/conventions.md, the tip model).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

from rig.core import ComponentSpec, PinSpec

from ._camera import Camera
from ._motion import GripPose, points_at_views, tips_in_axis_frame

__all__ = ["tangent_points", "view_truth", "edge_u_at_row"]


def tangent_points(camera: Camera, centre_xz: np.ndarray, radius_mm: float) -> np.ndarray:
    """(2, 2) points (x, z) where the tangents from the optical centre touch a circle, mm,
    ordered left then right in the image (increasing u).

    Parameters
    ----------
    camera : Camera
        Its Lz (the optical centre at (x, z) = (0, -Lz)).
    centre_xz : (2,) array_like
        The circle's centre (x, z) in frame R, mm.
    radius_mm : float
        The circle's radius, mm.

    Returns
    -------
    (2, 2) ndarray
        The left and the right tangent point (x, z), mm.

    Raises
    ------
    ValueError
        The optical centre is inside the circle.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_rig
    >>> from rig.sim import Camera, tangent_points
    >>> np.round(tangent_points(Camera.from_spec(load_rig("default")), [0.0, 0.0], 1.0), 5)
    array([[-0.99997, -0.00826],
           [ 0.99997, -0.00826]])
    """
    c = np.array([0.0, -camera.distance_to_axis_mm])
    d_vec = np.asarray(centre_xz, float) - c
    d = math.hypot(*d_vec)
    if d <= radius_mm:
        raise ValueError("the optical centre is inside a pin")
    base, half = math.atan2(d_vec[0], d_vec[1]), math.asin(radius_mm / d)
    reach = math.sqrt(d * d - radius_mm * radius_mm)
    # angle from +z toward +x: smaller angle is further left (u grows with x / z)
    return np.array([c + reach * np.array([math.sin(base + s * half), math.cos(base + s * half)]) for s in (-1, 1)])


def _lowest_point(camera: Camera, pin: PinSpec, centre: np.ndarray) -> np.ndarray:
    """Image point (u, v) of the tip with the largest v (the bottom of the silhouette)."""
    r, c = pin.diameter_mm / 2, pin.tip_size_mm

    def surface(phi, t):
        if pin.tip == "rounded":  # fillet: t in [-pi/2, 0] along the quarter circle
            rho, h = r - c + c * math.cos(t), c + c * math.sin(t)
        else:  # the bottom rim: radius r (flat) or r - c (chamfer); the cone above projects higher
            rho, h = (r if pin.tip == "flat" else r - c), 0.0
        return centre + np.array([rho * math.sin(phi), h, rho * math.cos(phi)])

    def neg_v(x):
        return -camera.project(surface(x[0], x[1]))[1]

    t_grid = np.linspace(-math.pi / 2, 0.0, 33) if pin.tip == "rounded" else [0.0]
    starts = [(phi, t) for phi in np.linspace(0, 2 * math.pi, 72, endpoint=False) for t in t_grid]
    best = min(starts, key=neg_v)
    res = minimize(
        neg_v, np.array(best), method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-14, "maxiter": 4000}
    )
    phi, t = res.x[0], (min(max(res.x[1], -math.pi / 2), 0.0))
    return camera.project(surface(phi, t))


def view_truth(
    camera: Camera, component: ComponentSpec, grip: GripPose, tip_y_mm: float, view_angle_rad: float, runout_mm
) -> list[dict]:
    """Per pin, the exact image features at one view.

    Parameters
    ----------
    camera : Camera
        The true camera.
    component : ComponentSpec
    grip : GripPose
    tip_y_mm : float
        Height of the tips, mm.
    view_angle_rad : float
        The view's absolute true shaft angle, rad.
    runout_mm : (2,) array_like
        The view's runout (x, z), mm.

    Returns
    -------
    list of dict (one per pin, in spec order) with
        ``tip_mm``: end-face centre in frame R at this view;
        ``tip_center_uv``: its projection, px;
        ``tip_bottom_uv``: lowest point of the tip's silhouette, px;
        ``edges_L_uv``: (2, 2) left and right silhouette edges on line L, px;
        ``silhouette_lines_uv``: (2, 2, 2) left and right silhouette sides, each from the top of the
        tip shape to the root, px (straight lines: any row's edge lies on them);
        ``edges_L_free``: (2,) whether each edge on L borders the background (no other pin's
        silhouette covers it).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import Camera, GripPose, view_truth
    >>> cam = Camera.from_spec(load_rig("default"))
    >>> pins = view_truth(cam, load_component("table1-2pin"), GripPose(0.0, 0.0, 0.0), -5.0, 0.0, (0.0, 0.0))
    >>> [p["pin"] for p in pins], pins[0]["edges_L_free"]
    (['P1', 'P2'], [True, True])
    >>> np.round(pins[0]["tip_center_uv"], 3)  # (6, -5, 8) mm seen from 129 mm
    array([795.039, 609.199])
    >>> np.round(pins[0]["edges_L_uv"][:, 1], 9)  # on line L: row 480 of the untilted rig
    array([480., 480.])
    """
    tips = tips_in_axis_frame(component, grip, tip_y_mm)
    at_view = points_at_views(tips, np.array([view_angle_rad]), np.asarray(runout_mm, float).reshape(1, 2))[0]
    lz = camera.distance_to_axis_mm
    intervals = []
    for p, centre in zip(component.pins, at_view):
        d = math.hypot(centre[0], centre[2] + lz)
        base = math.atan2(centre[0], centre[2] + lz)
        intervals.append((base, math.asin(p.diameter_mm / 2 / d)))
    out = []
    for i, (p, centre) in enumerate(zip(component.pins, at_view)):
        r = p.diameter_mm / 2
        tangent = tangent_points(camera, centre[[0, 2]], r)
        on_l = np.array([[t[0], 0.0, t[1]] for t in tangent])
        y_lo, y_hi = centre[1] + p.tip_size_mm, centre[1] + p.length_mm
        lines = np.array([[[t[0], y, t[1]] for y in (y_lo, y_hi)] for t in tangent])
        free = []
        for t in tangent:
            angle = math.atan2(t[0], t[1] + lz)
            free.append(all(abs(angle - b) >= h for j, (b, h) in enumerate(intervals) if j != i))
        out.append(
            {
                "pin": p.name,
                "tip_mm": centre,
                "tip_center_uv": camera.project(centre),
                "tip_bottom_uv": _lowest_point(camera, p, centre),
                "edges_L_uv": camera.project(on_l),
                "silhouette_lines_uv": camera.project(lines),
                "edges_L_free": free,
            }
        )
    return out


def edge_u_at_row(line_uv: np.ndarray, v_px: float) -> float:
    """u where a silhouette side (2, 2) (two image points) crosses the row at height ``v_px``.

    Parameters
    ----------
    line_uv : (2, 2) array_like
        Two image points (u, v) of the side, px, at different rows.
    v_px : float
        The row, px.

    Returns
    -------
    float
        u, px (extrapolated beyond the two points).

    Examples
    --------
    >>> from rig.sim import edge_u_at_row
    >>> edge_u_at_row([[10.0, 0.0], [20.0, 10.0]], 5.0)
    15.0
    """
    (u0, v0), (u1, v1) = line_uv
    return float(u0 + (u1 - u0) * (v_px - v0) / (v1 - v0))
