"""Analytic per-view image truth: where each pin's silhouette edges and tip lie in the image.

Projected exactly (double precision) from the true geometry, so that edge extraction can be scored
on its own.  Pins stay parallel to the rotation axis (+Y), so a pin's silhouette sides are the two
generators of its cylinder that touch the planes through the optical centre C = (0, 0, -Lz) and
parallel to +Y: in the (x, z) plane they are the tangent points from C to the pin's circle.
C lies in plane A (y = 0), so on line L (the image of plane A) the edges are the projections of
those tangent points themselves.  The tip feature is the projection of the end-face centre and the
silhouette's lowest image point (the near rim, not the centre; docs/conventions.md, the tip model).
An edge on L is free when no other pin's silhouette covers it there, nor the body: line L shows
plane A alone, so the body there is its section by plane A, segments the ray from C through the
edge must not pass between (exact, for a body that hangs below plane A; none for one above it).

The lowest point is found in closed form: on a horizontal circle p(phi) = c + rho (sin phi, h,
cos phi) the image row v = cy - f y_C / z_C, and y_C, z_C are both affine in (sin phi, cos phi),
so dv/dphi = 0 is A cos phi + B sin phi + C = 0, solved exactly.  A flat or chamfered tip's
lowest point lies on its bottom rim (one circle); a rounded tip's on one circle of its fillet,
found by a golden-section search over the fillet's angle.  Everything is computed for all pins
and views at once (:func:`views_truth`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pipeline.camera import rotate_xz, shaft_rotation_matrix
from rig.core import ComponentSpec, PinSpec

from ._body import body_mesh
from ._camera import Camera
from ._motion import GripPose, points_at_views, tips_in_axis_frame
from ._trial import PinDraw, pin_frames

__all__ = ["tangent_points", "rect_corners", "view_truth", "views_truth", "edge_u_at_row"]

_FILLET_GRID = 33  # fillet angles searched first for a rounded tip's lowest circle


_GOLDEN_STEPS = 80  # golden-section steps from one grid interval: shrinks it below 1e-16 rad


def _tangents(lz: float, centres_xz: np.ndarray, radius_mm: np.ndarray) -> np.ndarray:
    """(..., 2, 2) left and right tangent points (x, z) from (0, -lz) to circles (..., 2), (...)."""
    d_x, d_z = centres_xz[..., 0], centres_xz[..., 1] + lz
    d = np.hypot(d_x, d_z)
    if np.any(d <= radius_mm):
        raise ValueError("the optical centre is inside a pin")
    base, half = np.arctan2(d_x, d_z), np.arcsin(radius_mm / d)
    reach = np.sqrt(d * d - radius_mm * radius_mm)
    # angle from +z toward +x: smaller angle is further left (u grows with x / z)
    angle = base[..., None] + np.array([-1.0, 1.0]) * half[..., None]
    return np.stack((reach[..., None] * np.sin(angle), reach[..., None] * np.cos(angle) - lz), axis=-1)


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
    return _tangents(camera.distance_to_axis_mm, np.asarray(centre_xz, float), np.float64(radius_mm))


def _lowest_on_circles(world_to_camera: np.ndarray, centres: np.ndarray, u: np.ndarray, w: np.ndarray):
    """Angle phi (...) of the point of each circle (an ellipse in space) centres (..., 3) + u sin phi
    + w cos phi, u and w (..., 3), with the largest image v, and that point's y_C / z_C (the smallest)."""
    row_y, row_z = world_to_camera[1], world_to_camera[2]
    a0 = centres @ row_y[:3] + row_y[3]
    b0 = centres @ row_z[:3] + row_z[3]
    a1, a2, b1, b2 = u @ row_y[:3], w @ row_y[:3], u @ row_z[:3], w @ row_z[:3]
    # d/dphi of (a0 + a1 s + a2 c) / (b0 + b1 s + b2 c) is zero where A c + B s + C = 0
    big_a, big_b, big_c = a1 * b0 - a0 * b1, a0 * b2 - a2 * b0, a1 * b2 - a2 * b1
    psi = np.arctan2(big_b, big_a)
    spread = np.arccos(np.clip(-big_c / np.hypot(big_a, big_b), -1.0, 1.0))
    phis = np.stack((psi - spread, psi + spread))
    s, c = np.sin(phis), np.cos(phis)
    ratio = (a0 + a1 * s + a2 * c) / (b0 + b1 * s + b2 * c)
    best = np.argmin(ratio, axis=0)
    return np.take_along_axis(phis, best[None], 0)[0], np.take_along_axis(ratio, best[None], 0)[0]


def _fillet_circle(radius_mm, size_mm, t):
    """(rho, h) of the circle at fillet angle t in [-pi/2, 0] of a rounded tip (t = -pi/2: the bottom)."""
    return radius_mm - size_mm + size_mm * np.cos(t), size_mm + size_mm * np.sin(t)


def _lowest_points(
    camera: Camera, component: ComponentSpec, centres: np.ndarray, maps: np.ndarray, radius: np.ndarray
) -> np.ndarray:
    """(K, N, 2) image point (u, v) of each tip's silhouette with the largest v, px, for tips
    whose end-face centres at K views are ``centres`` (K, N, 3), the pins' linear maps there
    ``maps`` (K, N, 3, 3) (columns: the cross-section's x, the axis, the cross-section's z) and
    their radii ``radius`` (N,)."""
    m = np.linalg.inv(camera.camera_to_axis)
    size = np.array([p.tip_size_mm for p in component.pins])
    rounded = np.array([p.tip == "rounded" for p in component.pins])
    ex, axis, ez = maps[..., 0], maps[..., 1], maps[..., 2]  # (K, N, 3)
    # the bottom rim: radius r (flat) or r - c (chamfer); the cone above projects higher
    flat = np.array([p.tip == "flat" for p in component.pins])
    rho = np.broadcast_to(np.where(flat, radius, radius - size), centres.shape[:-1])
    height = np.zeros(centres.shape[:-1])
    if rounded.any():
        r, c, at = radius[rounded], size[rounded], centres[:, rounded]
        ex_r, axis_r, ez_r = ex[:, rounded], axis[:, rounded], ez[:, rounded]

        def lowest_ratio(t):  # (..., K, n) fillet angles -> the smallest y_C / z_C on their circles
            rho_t, h_t = _fillet_circle(r, c, t)
            return _lowest_on_circles(
                m, at + h_t[..., None] * axis_r, rho_t[..., None] * ex_r, rho_t[..., None] * ez_r
            )[1]

        grid = np.linspace(-math.pi / 2, 0.0, _FILLET_GRID)
        step = grid[1] - grid[0]
        i = np.argmin(lowest_ratio(np.broadcast_to(grid[:, None, None], (len(grid),) + at.shape[:-1])), axis=0)
        lo, hi = np.maximum(grid[i] - step, grid[0]), np.minimum(grid[i] + step, grid[-1])
        golden = (math.sqrt(5.0) - 1.0) / 2.0
        x1, x2 = hi - golden * (hi - lo), lo + golden * (hi - lo)
        f1, f2 = lowest_ratio(x1), lowest_ratio(x2)
        for _ in range(_GOLDEN_STEPS):
            left = f1 < f2  # the minimum is in [lo, x2], else in [x1, hi]
            lo, hi = np.where(left, lo, x1), np.where(left, x2, hi)
            probe = np.where(left, hi - golden * (hi - lo), lo + golden * (hi - lo))
            f_probe = lowest_ratio(probe)
            x1, x2 = np.where(left, probe, x2), np.where(left, x1, probe)
            f1, f2 = np.where(left, f_probe, f2), np.where(left, f1, f_probe)
        rho_t, h_t = _fillet_circle(r, c, (lo + hi) / 2)
        rho, height = rho.copy(), height.copy()
        rho[:, rounded], height[:, rounded] = rho_t, h_t
    lifted = centres + height[..., None] * axis
    u, w = rho[..., None] * ex, rho[..., None] * ez
    phi, _ = _lowest_on_circles(m, lifted, u, w)
    lowest = lifted + u * np.sin(phi)[..., None] + w * np.cos(phi)[..., None]
    rect = np.array([p.section == "rect" for p in component.pins])
    if rect.any():  # a prism's end face: the lowest point of its silhouette is one of its corners
        local = rect_corners(component.pins, np.where(flat, 0.0, size))[rect]  # (n, 4, 2)
        corners = (
            centres[:, rect, None]
            + ex[:, rect, None] * local[None, ..., 0, None]
            + ez[:, rect, None] * local[None, ..., 1, None]
        )  # (K, n, 4, 3)
        ratio = (corners @ m[1, :3] + m[1, 3]) / (corners @ m[2, :3] + m[2, 3])
        best = np.argmin(ratio, axis=-1)[..., None, None]
        lowest[:, rect] = np.take_along_axis(corners, best, -2)[..., 0, :]
    return camera.project(lowest)


def rect_corners(pins: Sequence[PinSpec], inset_mm=0.0) -> np.ndarray:
    """(N, 4, 2) corners (x, z) of each pin's rect cross-section about its own axis, mm, in
    order around it (NaN for a round pin).

    Parameters
    ----------
    pins : sequence of PinSpec
    inset_mm : float or (N,) array_like, optional
        Each side shrunk by this on both ends, mm (a chamfered tip's end face: its leg).

    Returns
    -------
    (N, 4, 2) ndarray
        The sides (a, b) along (x, z), turned by ``section_rotation_deg`` from x toward z.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import PinSpec
    >>> from rig.sim import rect_corners
    >>> pin = PinSpec(name="S", x_mm=0.0, z_mm=0.0, length_mm=5.0, section="rect", side_mm=(2.0, 1.0),
    ...               section_rotation_deg=90.0)
    >>> np.round(rect_corners([pin])[0], 9) + 0.0  # side a (2 mm) turned from x onto z
    array([[-0.5,  1. ],
           [-0.5, -1. ],
           [ 0.5, -1. ],
           [ 0.5,  1. ]])
    """
    inset = np.broadcast_to(np.asarray(inset_mm, float), (len(pins),))
    corners = np.full((len(pins), 4, 2), np.nan)
    signs = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    for i, p in enumerate(pins):
        if p.section == "rect":
            half = np.array(p.side_mm) / 2 - inset[i]
            t = np.deg2rad(p.section_rotation_deg)  # from x toward z
            turn = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
            corners[i] = (signs * half) @ turn.T
    return corners


def _body_section_xz(component: ComponentSpec, tip_y_mm: float) -> np.ndarray:
    """(S, 2, 2) the body's section just below plane A (y = 0), one segment (x, z) per triangle
    the plane cuts, in the component frame, mm; (0, 2, 2) for a body clear of plane A.

    The body as rendered (:func:`rig.sim._body.body_mesh`, its roots at ``tip_y_mm`` plus the longest
    pin); a vertex counts below when y < 0, as in :func:`rig.sim.body_occluders_xz`, so a body
    whose bottom face lies in plane A cuts nothing.
    """
    root_y = tip_y_mm + max(p.length_mm for p in component.pins)
    if not component.body.is_mesh and root_y >= 0.0:  # a box on roots at or above plane A (saves building it)
        return np.zeros((0, 2, 2))
    body = body_mesh(component.body, root_y)
    v, f = np.asarray(body.vertices, float), np.asarray(body.faces, np.int64)
    tri = v[f]  # (F, 3, 3)
    below = tri[..., 1] < 0.0
    count = below.sum(axis=1)
    cut = (count == 1) | (count == 2)
    tri, below = tri[cut], below[cut]
    # the corner alone on its side of the plane, and the two edges from it that cross the plane
    alone = np.argmax(below != (below.sum(axis=1, keepdims=True) == 2), axis=1)
    ends = []
    for step in (1, 2):
        a = tri[np.arange(len(tri)), alone]
        b = tri[np.arange(len(tri)), (alone + step) % 3]
        t = a[:, 1] / (a[:, 1] - b[:, 1])
        ends.append((a + t[:, None] * (b - a))[:, [0, 2]])
    return np.stack(ends, axis=1)


def _body_covers(
    section_xz: np.ndarray, grip: GripPose, angles: np.ndarray, runout: np.ndarray, lz: float, side_angle: np.ndarray
) -> np.ndarray:
    """(K, N, 2) whether the ray from the optical centre (0, 0, -lz) at each side's angle
    ``side_angle`` (K, N, 2) (from +z toward +x) crosses a segment of the body's section
    ``section_xz`` (S, 2, 2) placed at each view as the tips are; false for no segment."""
    if len(section_xz) == 0:
        return np.zeros(side_angle.shape, bool)
    gripped = rotate_xz(section_xz.reshape(-1, 2), grip.rotation_rad) + (grip.offset_x_mm, grip.offset_z_mm)
    flat = np.stack((gripped[:, 0], np.zeros(len(gripped)), gripped[:, 1]), axis=1)
    placed = points_at_views(flat, angles, runout)[..., [0, 2]] + (0.0, lz)  # (K, 2S, 2) seen from C
    ends = placed.reshape(len(angles), 1, 1, -1, 2, 2)  # (K, 1, 1, S, end, xz)
    d = np.stack((np.sin(side_angle), np.cos(side_angle)), axis=-1)[..., None, :]  # (K, N, 2, 1, xz)
    side = d[..., None, 0] * ends[..., 1] - d[..., None, 1] * ends[..., 0]  # (K, N, 2, S, end): of the ray's line
    c0, c1 = side[..., 0], side[..., 1]
    across = c0 * c1 < 0  # the line passes strictly between the segment's ends
    t = np.where(across, c0 / np.where(across, c0 - c1, 1.0), 0.0)
    meet = ends[..., 0, :] + t[..., None] * (ends[..., 1, :] - ends[..., 0, :])
    ahead = np.sum(meet * d, axis=-1) > 0  # on the ray, not behind the optical centre
    return np.any(across & ahead, axis=-1)


def _cross_xz(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component-free 2-D cross product a_x b_z - a_z b_x of vectors (..., 3) in the (x, z) plane."""
    return a[..., 0] * b[..., 2] - a[..., 2] * b[..., 0]


def views_truth(
    camera: Camera,
    component: ComponentSpec,
    grip: GripPose,
    tip_y_mm: float,
    view_angles_rad,
    runout_mm,
    pins: PinDraw | None = None,
) -> list[list[dict]]:
    """Per view and per pin, the exact image features (:func:`view_truth` of every view at once).

    Parameters
    ----------
    camera : Camera
        The true camera.
    component : ComponentSpec
    grip : GripPose
    tip_y_mm : float
        Height of the nominal tips, mm.
    view_angles_rad : (K,) array_like
        The views' absolute true shaft angles, rad.
    runout_mm : (K, 2) array_like
        The views' runout (x, z), mm.
    pins : PinDraw, optional
        The part's bent, toleranced or out-of-round pins (:attr:`TrialDraw.pins`; default the
        nominal ones).

    Returns
    -------
    list of K lists of dict
        Per view, :func:`view_truth`'s list (one dict per pin, in spec order).

    Raises
    ------
    ValueError
        The optical centre is inside a pin.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import Camera, GripPose, views_truth
    >>> cam = Camera.from_spec(load_rig("default"))
    >>> part, grip = load_component("table1-2pin"), GripPose(0.0, 0.0, 0.0)
    >>> views = views_truth(cam, part, grip, -5.0, [0.0, 1.0], np.zeros((2, 2)))
    >>> len(views), [p["pin"] for p in views[1]]
    (2, ['P1', 'P2'])
    """
    angles = np.asarray(view_angles_rad, float).reshape(-1)
    runout = np.asarray(runout_mm, float).reshape(len(angles), 2)
    turn = shaft_rotation_matrix(grip.rotation_rad)
    tips = tips_in_axis_frame(component, grip, tip_y_mm)
    if pins is None:
        maps, radius = np.broadcast_to(np.eye(3), (len(component.pins), 3, 3)), component.diameters_mm / 2
    else:
        (bent, maps), (nominal, _) = pin_frames(component, tip_y_mm, pins), pin_frames(component, tip_y_mm)
        tips, radius = tips + (bent - nominal) @ turn.T, pins.diameters_mm / 2
    at_view = points_at_views(tips, angles, runout)  # (K, N, 3)
    # the pins' linear maps at each view: the grip's turn, then the view's (both about +Y)
    view_maps = np.stack([shaft_rotation_matrix(a) @ turn for a in angles])[:, None] @ maps  # (K, N, 3, 3)
    axis = view_maps[..., 1]
    u, w = radius[:, None] * view_maps[..., 0], radius[:, None] * view_maps[..., 2]
    # the cross-section in plane A (y = 0), along the axis: centre + u' sin phi + w' cos phi
    centre = at_view - (at_view[..., 1] / axis[..., 1])[..., None] * axis
    u_a = u - (u[..., 1] / axis[..., 1])[..., None] * axis
    w_a = w - (w[..., 1] / axis[..., 1])[..., None] * axis
    # tangent from the optical centre C = (0, 0, -Lz): (p - C) x dp/dphi = 0 is A cos + B sin + C = 0
    lz = camera.distance_to_axis_mm
    g = centre + np.array([0.0, 0.0, lz])
    big_a, big_b, big_c = _cross_xz(g, u_a), -_cross_xz(g, w_a), -_cross_xz(u_a, w_a)
    reach = np.hypot(big_a, big_b)
    if np.any(reach <= np.abs(big_c)):
        raise ValueError("the optical centre is inside a pin")
    psi, spread = np.arctan2(big_b, big_a), np.arccos(-big_c / reach)
    phis = np.stack((psi - spread, psi + spread), axis=-1)  # (K, N, 2)
    s, c = np.sin(phis)[..., None], np.cos(phis)[..., None]
    on_l = centre[..., None, :] + u_a[..., None, :] * s + w_a[..., None, :] * c  # (K, N, 2, 3)
    side_angle = np.arctan2(on_l[..., 0], on_l[..., 2] + lz)  # from C, toward +x: increasing u
    order = np.argsort(side_angle, axis=-1)
    side_angle = np.take_along_axis(side_angle, order, -1)
    on_l = np.take_along_axis(on_l, order[..., None], -2)
    s, c = np.take_along_axis(s, order[..., None], -2), np.take_along_axis(c, order[..., None], -2)
    on_l[..., 1] = 0.0
    # each side's generator, from the top of the tip shape to the root (axial heights above the tip)
    rim = at_view[..., None, :] + u[..., None, :] * s + w[..., None, :] * c  # (K, N, 2, 3)
    rect = np.array([p.section == "rect" for p in component.pins])
    if rect.any():  # a prism's sides are the lateral edges through the extreme corners seen from C
        local = rect_corners(component.pins)[rect][None, :, :, None]  # (1, n, 4, 1, 2)
        ex, ez = view_maps[:, rect][:, :, None, :, 0], view_maps[:, rect][:, :, None, :, 2]  # (K, n, 1, 3)
        ax = axis[:, rect, None]
        ex_a, ez_a = ex - (ex[..., 1:2] / ax[..., 1:2]) * ax, ez - (ez[..., 1:2] / ax[..., 1:2]) * ax
        corners_l = centre[:, rect, None] + ex_a * local[..., 0] + ez_a * local[..., 1]  # (K, n, 4, 3)
        angle = np.arctan2(corners_l[..., 0], corners_l[..., 2] + lz)
        pick = np.stack((np.argmin(angle, axis=-1), np.argmax(angle, axis=-1)), axis=-1)  # (K, n, 2)
        on_l[:, rect] = np.take_along_axis(corners_l, pick[..., None], -2)
        on_l[:, rect, :, 1] = 0.0
        side_angle[:, rect] = np.take_along_axis(angle, pick, -1)
        corners = at_view[:, rect, None] + ex * local[..., 0] + ez * local[..., 1]
        rim[:, rect] = np.take_along_axis(corners, pick[..., None], -2)
    heights = np.stack(
        (np.array([p.tip_size_mm for p in component.pins]), np.array([p.length_mm for p in component.pins])), axis=-1
    )  # (N, 2)
    lines = rim[..., None, :] + heights[:, None, :, None] * axis[..., None, None, :]  # (K, N, 2, 2, 3)
    # a side on L is free when no other pin's angular interval seen from C covers it, nor the
    # body's section in plane A (the plane through C that images as L)
    lo, hi = side_angle[..., 0], side_angle[..., 1]  # (K, N)
    covered = (lo[:, None, None, :] < side_angle[..., None]) & (side_angle[..., None] < hi[:, None, None, :])
    n = len(component.pins)
    covered[:, np.arange(n), :, np.arange(n)] = False
    body = _body_covers(_body_section_xz(component, tip_y_mm), grip, angles, runout, lz, side_angle)
    free = ~covered.any(axis=-1) & ~body
    centre_uv, bottom_uv = camera.project(at_view), _lowest_points(camera, component, at_view, view_maps, radius)
    edges_uv, lines_uv = camera.project(on_l), camera.project(lines)
    return [
        [
            {
                "pin": p.name,
                "tip_mm": at_view[k, i],
                "tip_center_uv": centre_uv[k, i],
                "tip_bottom_uv": bottom_uv[k, i],
                "edges_L_uv": edges_uv[k, i],
                "silhouette_lines_uv": lines_uv[k, i],
                "edges_L_free": [bool(f) for f in free[k, i]],
            }
            for i, p in enumerate(component.pins)
        ]
        for k in range(len(angles))
    ]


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
        ``edges_L_free``: (2,) whether each edge on L borders the background (neither another
        pin's silhouette nor the body covers it; exact on line L: the body's section in plane A).

    Raises
    ------
    ValueError
        The optical centre is inside a pin.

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
    return views_truth(camera, component, grip, tip_y_mm, [view_angle_rad], [runout_mm])[0]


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
