"""Occlusion-free shooting intervals and the choice of shooting angles (paper 001, section 1).

Geometry, in the component frame (x, z; mm) of the nominal layout.  With the part gripped at
offset t = (tx, tz) and rotation rho (``rig.motion.tips_in_axis_frame``: turn by rho, then shift
by t) and the shaft at angle theta, the optical centre sits, in the nominal layout's frame, at

    c(theta + rho) - R(-rho) t,   c(phi) = (Lz sin phi, -Lz cos phi),

R the shaft rotation (x, z) -> (x cos + z sin, -x sin + z cos).  Two pins' silhouettes touch
exactly when the optical centre lies on one of the pair's inner common tangents (their angular
extents then share an end), so a pair is *occluded* -- the silhouettes overlap -- while the
centre is inside the double wedge bounded by those tangents around the line of centres.

Two constructions, both exposed:

* :func:`tangent_occluded_arcs` -- the paper's: the inner tangents' intersections with the camera
  circle (eq. 1-7, with eq. 1's square root restored, eq. 5's second sign flipped and eq. 6 as
  atan2), over grip extremes, united over all pairs (eq. 8 intersects the free sets).
  ``grip="paper"`` uses the paper's six extremes (+-e in x, +-e in z, +-rho, one at a time).
  Six do not suffice: the worst case combines an offset in x, one in z and a rotation.
  ``grip="box"`` is exact for the whole box |tx|, |tz| <= e, |rho| <= rho_max: a wedge shifted by
  every offset in the square sweeps the wedge dilated by the square, whose edges near the camera
  circle (Lz >> e) are the tangent lines pushed outward by the square's support
  e (|n_x| + |n_z|) -- attained at a corner -- and a rotation moves an arc end by exactly rho
  (plus a change of the support of order e rho / Lz), so the extremes lie at rho = +-rho_max.
* :func:`exact_free_intervals` -- the visual-angle test: at each camera angle and each corner of
  the grip box, every pin's silhouette edges in the image row, u = f tan(phi -+ asin(r / rho)) in
  perspective from the optical centre, and the gap between neighbouring silhouettes must be at
  least ``margin_px``.  It samples the circle and refines every change by bisection.

Angles are radians in this API; an interval is (start, end) with start in [0, 2 pi) and
end > start (end may pass 2 pi: the interval wraps through 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import rotate_xz_components, shaft_rotation_matrix_xz

__all__ = [
    "TWO_PI",
    "GripBounds",
    "grip_poses",
    "tangent_occluded_arcs",
    "free_complement",
    "silhouette_gap_px",
    "occluder_gap_px",
    "exact_free_intervals",
    "shrink_intervals",
    "in_intervals",
    "distance_to_boundary",
    "max_count",
    "choose_angles",
    "refine_angles",
]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class GripBounds:
    """Bounds of the coarse grip: |tx|, |tz| <= offset_mm and |rho| <= rotation_rad.

    Parameters
    ----------
    offset_mm : float
        e, the largest offset of the part in x and in z, mm.
    rotation_rad : float
        rho_max, the largest rotation of the part, rad.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.occlusion import GripBounds
    >>> bounds = GripBounds(offset_mm=0.2, rotation_rad=np.deg2rad(0.5))
    >>> bounds.offset_mm, round(float(bounds.rotation_rad), 6)
    (0.2, 0.008727)
    """

    offset_mm: float
    rotation_rad: float


# --------------------------------------------------------------------------- grip poses


def grip_poses(bounds: GripBounds, scheme: str = "box") -> np.ndarray:
    """Extreme grip poses (P, 3) of (tx mm, tz mm, rho rad).

    ``paper``: the six one-at-a-time extremes of paper 001's Fig. 4; ``box``: the eight corners of
    the box, which bound the exact test (see the module docstring); ``nominal``: (0, 0, 0).

    Parameters
    ----------
    bounds : GripBounds
        The coarse grip's error bounds.
    scheme : str, optional
        ``box`` (default), ``paper`` or ``nominal``.

    Returns
    -------
    ndarray (P, 3)
        One pose (tx mm, tz mm, rho rad) per row: P = 8 (box), 6 (paper) or 1 (nominal).

    Raises
    ------
    ValueError
        If ``scheme`` is unknown.

    Examples
    --------
    >>> from pipeline.occlusion import GripBounds, grip_poses
    >>> bounds = GripBounds(0.2, 0.01)
    >>> grip_poses(bounds).shape, grip_poses(bounds, "paper").shape
    ((8, 3), (6, 3))
    >>> grip_poses(bounds)[:3]
    array([[ 0.2 ,  0.2 ,  0.01],
           [ 0.2 ,  0.2 , -0.01],
           [ 0.2 , -0.2 ,  0.01]])
    >>> grip_poses(bounds, "corner")
    Traceback (most recent call last):
        ...
    ValueError: unknown grip scheme 'corner' (choose paper, box or nominal)
    """
    e, r = bounds.offset_mm, bounds.rotation_rad
    if scheme == "nominal":
        return np.zeros((1, 3))
    if scheme == "paper":
        return np.array([[e, 0, 0], [-e, 0, 0], [0, e, 0], [0, -e, 0], [0, 0, r], [0, 0, -r]], float)
    if scheme == "box":
        sx, sz, sr = np.meshgrid([1.0, -1.0], [1.0, -1.0], [1.0, -1.0], indexing="ij")
        return np.stack((sx.ravel() * e, sz.ravel() * e, sr.ravel() * r), axis=1)
    raise ValueError(f"unknown grip scheme '{scheme}' (choose paper, box or nominal)")


# --------------------------------------------------------------------------- paper's construction


def _pair_wedges(layout_xz_mm: np.ndarray, diameters_mm: np.ndarray):
    """Per pin pair: the inner tangents' crossing H (Q, 2), the centre-line angle beta and the
    wedge half-angle alpha = asin((ri + rj) / D) (Q,), with the math angle atan2(z, x)."""
    p = np.asarray(layout_xz_mm, float)
    r = np.asarray(diameters_mm, float) / 2
    i, j = np.triu_indices(len(p), 1)
    d = p[j] - p[i]
    dist = np.hypot(d[:, 0], d[:, 1])
    # the inner tangents cross at the internal homothetic centre (the midpoint for equal pins)
    h = (r[j, None] * p[i] + r[i, None] * p[j]) / (r[i] + r[j])[:, None]
    return h, np.arctan2(d[:, 1], d[:, 0]), np.arcsin(np.clip((r[i] + r[j]) / dist, 0.0, 1.0))


def _ray_hit_angle(origin: np.ndarray, direction_angle: np.ndarray, radius: float) -> np.ndarray:
    """Math angle of where the ray origin + s (cos a, sin a), s > 0, meets |x| = radius (eq. 5-6)."""
    w = np.stack((np.cos(direction_angle), np.sin(direction_angle)), -1)
    ow = np.sum(origin * w, -1)
    s = -ow + np.sqrt(ow**2 - np.sum(origin**2, -1) + radius**2)
    hit = origin + s[..., None] * w
    return np.arctan2(hit[..., 1], hit[..., 0])


def tangent_occluded_arcs(
    layout_xz_mm: np.ndarray, diameters_mm: np.ndarray, camera_radius_mm: float, bounds: GripBounds, grip: str = "box"
) -> np.ndarray:
    """Arcs of commanded shaft angle in which some pin pair may overlap (paper 001, eq. 1-7).

    Parameters
    ----------
    layout_xz_mm : array_like (N, 2)
        Nominal pin centres (x, z), mm.
    diameters_mm : array_like (N,)
        Pin diameters, mm.
    camera_radius_mm : float
        Lz, the optical centre's distance from the axis, mm.
    bounds : GripBounds
        The coarse grip's error bounds.
    grip : str, optional
        ``box`` (exact over the whole box; default), ``paper`` (the paper's six extremes) or
        ``nominal``.

    Returns
    -------
    ndarray (M, 2)
        Arcs (start, end), rad, start in [0, 2 pi), end > start; two per pair and grip case
        (``box`` unites its cases: two per pair).

    Raises
    ------
    ValueError
        When the camera circle does not enclose the part over the grip bounds.

    Examples
    --------
    Two pins of 0.6 mm at (x, z) = (+-3, 0) mm and the camera 121 mm from the axis: they overlap
    while the camera looks along the pair, within asin(0.6 / 6) = 5.74 deg of 90 and 270 deg.

    >>> import numpy as np
    >>> from pipeline.occlusion import GripBounds, tangent_occluded_arcs
    >>> layout, diameters = np.array([[-3.0, 0.0], [3.0, 0.0]]), np.full(2, 0.6)
    >>> arcs = tangent_occluded_arcs(layout, diameters, 121.0, GripBounds(0.0, 0.0), "nominal")
    >>> np.round(np.rad2deg(arcs), 3)
    array([[ 84.261,  95.739],
           [264.261, 275.739]])

    The grip box (0.2 mm, 0.5 deg) widens each arc:

    >>> arcs = tangent_occluded_arcs(layout, diameters, 121.0, GripBounds(0.2, np.deg2rad(0.5)))
    >>> np.round(np.rad2deg(arcs), 3)
    array([[ 83.656,  96.344],
           [263.656, 276.344]])
    """
    h, beta, alpha = _pair_wedges(layout_xz_mm, diameters_mm)
    if len(h) == 0:
        return np.zeros((0, 2))
    # four rays per pair: the two cones (around +u and -u), each bounded by a ray at -alpha and
    # one at +alpha; the cone lies clockwise of its +alpha ray, counter-clockwise of its -alpha ray
    cone = beta[:, None] + np.array([0.0, np.pi])  # (Q, 2)
    ray = cone[..., None] + np.stack((-alpha, alpha), -1)[:, None, :]  # (Q, 2 cones, 2 sides)
    normal = ray + np.array([-np.pi / 2, np.pi / 2])  # outward normals of the wedge
    if grip == "box":
        rho = np.array([bounds.rotation_rad, -bounds.rotation_rad])  # (G,)
        n = np.stack((np.cos(normal), np.sin(normal)), -1)  # (Q, 2, 2, 2)
        # support of R(-rho) [-e, e]^2 along n is e (|(R(rho) n)_x| + |(R(rho) n)_z|)
        rn = np.einsum("gab,qcsb->gqcsa", shaft_rotation_matrix_xz(rho), n)
        support = bounds.offset_mm * np.abs(rn).sum(-1)  # (G, Q, 2, 2)
        origin = h[None, :, None, None, :] + support[..., None] * n[None]
    else:
        poses = grip_poses(bounds, grip)
        rho = poses[:, 2]
        # the part shifted by t: the wedge moves by R(-rho) t in the nominal frame
        shift = np.einsum("gab,gb->ga", shaft_rotation_matrix_xz(-rho), poses[:, :2])
        origin = np.broadcast_to(
            h[None, :, None, None, :] + shift[:, None, None, None, :], (len(poses),) + ray.shape + (2,)
        )
    psi = _ray_hit_angle(origin, np.broadcast_to(ray, origin.shape[:-1]), camera_radius_mm)
    if not np.all(np.isfinite(psi)):  # a tangent's origin outside the circle: the camera is among the pins
        raise ValueError(
            f"the camera circle (Lz = {camera_radius_mm:g} mm) does not enclose the part over the grip bounds"
        )
    # commanded angle: phi = psi + pi/2 is the camera's angle on its circle, theta = phi - rho
    theta = psi + np.pi / 2 - rho[:, None, None, None]
    start, end = theta[..., 0], theta[..., 1]
    if grip == "box":  # unite the two rotation extremes, each arc measured from its cone's centre
        centre = cone[None] + np.pi / 2
        lo = centre + np.mod(start - centre + np.pi, TWO_PI) - np.pi
        hi = centre + np.mod(end - centre + np.pi, TWO_PI) - np.pi
        start, end = lo.min(0, keepdims=True), hi.max(0, keepdims=True)
    width = np.mod(end - start, TWO_PI)
    start = _wrap(start)
    return np.stack((start.ravel(), (start + width).ravel()), -1)


def free_complement(arcs: np.ndarray) -> np.ndarray:
    """The intervals (K, 2) of the circle that no arc covers, sorted by start; rad.

    An interval through 0 is returned once, as (start, end) with end > 2 pi.

    Parameters
    ----------
    arcs : array_like (M, 2)
        Arcs (start, end), rad, end >= start (end may pass 2 pi).

    Returns
    -------
    ndarray (K, 2)
        The free intervals, rad, start in [0, 2 pi); the whole circle (0, 2 pi) when there is no
        arc, none (shape (0, 2)) when the arcs cover the circle.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.occlusion import free_complement
    >>> occluded = np.deg2rad([[84.0, 96.0], [264.0, 276.0]])
    >>> np.round(np.rad2deg(free_complement(occluded)), 6)
    array([[ 96., 264.],
           [276., 444.]])
    >>> free_complement(np.zeros((0, 2))) / np.pi
    array([[0., 2.]])
    """
    arcs = np.asarray(arcs, float).reshape(-1, 2)
    if len(arcs) == 0:
        return np.array([[0.0, TWO_PI]])
    start = np.mod(arcs[:, 0], TWO_PI)
    end = start + np.clip(arcs[:, 1] - arcs[:, 0], 0.0, None)
    if np.any(end - start >= TWO_PI):
        return np.zeros((0, 2))
    # unroll onto three turns, so that an arc wrapping through 0 also covers the start of the next
    # turn, and keep each gap between merged arcs once: the copy that starts in [0, 2 pi)
    starts = np.concatenate((start - TWO_PI, start, start + TWO_PI))
    ends = np.concatenate((end - TWO_PI, end, end + TWO_PI))
    order = np.argsort(starts, kind="stable")
    starts, ends = starts[order], ends[order]
    reach = np.maximum.accumulate(ends)
    gap_lo, gap_hi = reach[:-1], starts[1:]
    keep = (gap_hi > gap_lo) & (gap_lo >= 0.0) & (gap_lo < TWO_PI)
    free = np.stack((gap_lo[keep], gap_hi[keep]), -1)
    return free[np.argsort(free[:, 0])]


# --------------------------------------------------------------------------- exact test


def _in_camera_frame(points_xz_mm, camera_radius_mm: float, angles_rad, poses):
    """Points (N, 2) of the nominal layout's frame as (x, z) (M, P, N) from the optical centre."""
    p = np.asarray(points_xz_mm, float).reshape(-1, 2)
    angles, poses = np.asarray(angles_rad, float), np.asarray(poses, float)
    gripped = np.einsum("pab,nb->pna", shaft_rotation_matrix_xz(poses[:, 2]), p) + poses[:, None, :2]  # (P, N, 2)
    x, z = rotate_xz_components(gripped[..., 0], gripped[..., 1], angles[:, None, None])  # (M, P, N)
    return x, z + camera_radius_mm


def _silhouette_columns(
    layout_xz_mm, diameters_mm, camera_radius_mm, focal_length_px, angles_rad, poses, corners_xz_mm=None
):
    """Image columns (lo, hi) (M, P, N) of every pin's silhouette, px from the principal point: a
    round pin's tangents, a prism's (a pin with ``corners_xz_mm``, NaN for round ones) extreme corners."""
    radius = np.asarray(diameters_mm, float) / 2
    x, z = _in_camera_frame(layout_xz_mm, camera_radius_mm, angles_rad, poses)
    if np.any(z <= radius):  # the perspective below needs every pin in front of the optical centre
        raise ValueError(f"a pin reaches the camera (Lz = {camera_radius_mm:g} mm does not enclose the part)")
    # tan(phi -+ alpha) with tan phi = x / z and tan alpha = r / sqrt(x^2 + z^2 - r^2), without trig
    t = radius / np.sqrt(np.maximum(x * x + z * z - radius**2, 1e-300))
    lo = focal_length_px * (x - z * t) / (z + x * t)
    hi = focal_length_px * (x + z * t) / (z - x * t)
    polygon = None if corners_xz_mm is None else ~np.isnan(np.asarray(corners_xz_mm, float)[:, 0, 0])
    if polygon is not None and polygon.any():
        corners = np.asarray(layout_xz_mm, float)[polygon, None, :] + np.asarray(corners_xz_mm, float)[polygon]
        n, c = corners.shape[:2]
        cx, cz = _in_camera_frame(corners.reshape(-1, 2), camera_radius_mm, angles_rad, poses)  # (M, P, n C)
        if np.any(cz <= 0):
            raise ValueError(f"a pin reaches the camera (Lz = {camera_radius_mm:g} mm does not enclose the part)")
        u = (focal_length_px * cx / cz).reshape(*cx.shape[:2], n, c)
        lo[..., polygon], hi[..., polygon] = u.min(-1), u.max(-1)
    return lo, hi


def occluder_gap_px(
    occluders_xz_mm,
    layout_xz_mm: np.ndarray,
    diameters_mm: np.ndarray,
    camera_radius_mm: float,
    focal_length_px: float,
    angles_rad: np.ndarray,
    poses: np.ndarray,
    corners_xz_mm: np.ndarray | None = None,
) -> np.ndarray:
    """Smallest gap between any pin's silhouette and any occluder's in the image row, px.

    An occluder is a solid other than a pin that reaches into the rows the pins are measured in
    (a part's body hanging below plane A), given by the (x, z) of points whose convex hull holds
    its extent in those rows: its columns span f x / z over the points (the extremes of a
    perspective column over a convex set lie at its vertices).  Only pin-to-occluder gaps count,
    not the gaps between two occluders.  Negative: overlap.

    Parameters
    ----------
    occluders_xz_mm : sequence of array_like (K_i, 2)
        Each occluder's points (x, z) in the nominal layout's frame, mm.
    layout_xz_mm, diameters_mm, camera_radius_mm, focal_length_px, angles_rad, poses, corners_xz_mm
        As :func:`silhouette_gap_px`.

    Returns
    -------
    ndarray (M, P)
        Gap in px (+inf without occluders).

    Raises
    ------
    ValueError
        When a pin or an occluder's point reaches the camera.

    Examples
    --------
    A pin of 0.6 mm at the axis and a 1 mm square block at z = -5 mm, between it and the camera at
    0 deg: they overlap at 0 deg and are apart at 90 deg.

    >>> import numpy as np
    >>> from pipeline.occlusion import GripBounds, grip_poses, occluder_gap_px
    >>> block = np.array([[-0.5, -5.5], [0.5, -5.5], [0.5, -4.5], [-0.5, -4.5]])
    >>> poses = grip_poses(GripBounds(0.0, 0.0), "nominal")
    >>> gap = occluder_gap_px([block], np.zeros((1, 2)), [0.6], 121.0, 16.0 / 0.0048, np.deg2rad([0.0, 90.0]), poses)
    >>> bool(gap[0, 0] < 0), bool(gap[1, 0] > 100)
    (True, True)
    """
    lo, hi = _silhouette_columns(
        layout_xz_mm, diameters_mm, camera_radius_mm, focal_length_px, angles_rad, poses, corners_xz_mm
    )
    gap = np.full(lo.shape[:2], np.inf)
    for points in occluders_xz_mm:
        x, z = _in_camera_frame(points, camera_radius_mm, angles_rad, poses)
        if np.any(z <= 0):
            raise ValueError(f"an occluder reaches the camera (Lz = {camera_radius_mm:g} mm does not enclose the part)")
        u = focal_length_px * x / z
        u_lo, u_hi = u.min(axis=-1)[..., None], u.max(axis=-1)[..., None]  # (M, P, 1)
        gap = np.minimum(gap, np.min(np.maximum(u_lo - hi, lo - u_hi), axis=-1))
    return gap


def silhouette_gap_px(
    layout_xz_mm: np.ndarray,
    diameters_mm: np.ndarray,
    camera_radius_mm: float,
    focal_length_px: float,
    angles_rad: np.ndarray,
    poses: np.ndarray,
    corners_xz_mm: np.ndarray | None = None,
) -> np.ndarray:
    """Smallest gap between neighbouring pin silhouettes in the image row, px, per angle and pose.

    Each pin is a disc in the plane of the optical centre's circle; seen from the optical centre
    its silhouette spans the directions phi -+ asin(r / distance) (perspective), i.e. the image
    columns u = f tan(phi -+ asin(r / distance)) from the principal point.  Negative: overlap.
    A pin given ``corners_xz_mm`` (a prism: square or rectangular) spans the columns of its
    extreme corners instead, u = f x / z of each corner.

    Parameters
    ----------
    layout_xz_mm, diameters_mm : array_like (N, 2), array_like (N,)
        Nominal pin centres (x, z) and diameters, mm.
    camera_radius_mm : float
        Lz, mm.
    focal_length_px : float
        f / pixel pitch, px.
    angles_rad : array_like (M,)
        Commanded shaft angles, rad.
    poses : array_like (P, 3)
        Grip poses (tx mm, tz mm, rho rad), e.g. :func:`grip_poses`.
    corners_xz_mm : array_like (N, C, 2), optional
        Per pin the corners (x, z) of a polygonal cross-section about its centre in the part's
        frame, mm; a row of NaN keeps that pin round (default: every pin round).

    Returns
    -------
    ndarray (M, P)
        Gap in px (+inf for a single pin).

    Raises
    ------
    ValueError
        When a pin reaches the camera at some angle and pose.

    Examples
    --------
    Two pins of 0.6 mm at (x, z) = (+-3, 0) mm and the camera 121 mm from the axis: they overlap
    while the camera looks along the pair, within asin(0.6 / 6) = 5.74 deg of 90 and 270 deg.

    >>> import numpy as np
    >>> from pipeline.occlusion import grip_poses, GripBounds, silhouette_gap_px
    >>> layout, diameters = np.array([[-3.0, 0.0], [3.0, 0.0]]), np.full(2, 0.6)
    >>> poses = grip_poses(GripBounds(0.0, 0.0), "nominal")
    >>> gap = silhouette_gap_px(layout, diameters, 121.0, 16.0 / 0.0048, np.deg2rad([0.0, 90.0]), poses)
    >>> np.round(gap, 2)  # apart at 0 deg, overlapping at 90 deg
    array([[148.76],
           [-16.54]])
    >>> silhouette_gap_px(layout, diameters, 2.0, 16.0 / 0.0048, [np.pi / 2], poses)
    Traceback (most recent call last):
        ...
    ValueError: a pin reaches the camera (Lz = 2 mm does not enclose the part)
    """
    lo, hi = _silhouette_columns(
        layout_xz_mm, diameters_mm, camera_radius_mm, focal_length_px, angles_rad, poses, corners_xz_mm
    )
    if lo.shape[-1] < 2:
        return np.full(lo.shape[:2], np.inf)
    order = np.argsort(lo, axis=-1)
    lo, hi = np.take_along_axis(lo, order, -1), np.take_along_axis(hi, order, -1)
    return np.min(lo[..., 1:] - np.maximum.accumulate(hi, axis=-1)[..., :-1], axis=-1)


def exact_free_intervals(
    layout_xz_mm: np.ndarray,
    diameters_mm: np.ndarray,
    camera_radius_mm: float,
    focal_length_px: float,
    bounds: GripBounds,
    margin_px: float = 0.0,
    grip: str = "box",
    step_rad: float = np.deg2rad(0.05),
    tolerance_rad: float = 1e-9,
    occluders_xz_mm=(),
    corners_xz_mm: np.ndarray | None = None,
) -> np.ndarray:
    """Free intervals by the exact visual-angle test (gap >= margin_px at every grip pose).

    The circle is sampled every ``step_rad`` and each change of verdict is refined by bisection to
    ``tolerance_rad``; a free or occluded stretch narrower than the step can be missed (on
    table1-8pin over the grip box one free stretch of 0.03 deg is, far too short to shoot in;
    occluded arcs of the parts here are wider than 1 deg).  Returns (K, 2) intervals as
    :func:`free_complement` does; the whole circle is (0, 2 pi).

    Parameters
    ----------
    layout_xz_mm, diameters_mm : array_like (N, 2), array_like (N,)
        Nominal pin centres (x, z) and diameters, mm.
    camera_radius_mm : float
        Lz, mm.
    focal_length_px : float
        f / pixel pitch, px.
    bounds : GripBounds
        The coarse grip's error bounds.
    margin_px : float, optional
        Least gap between neighbouring silhouettes for an angle to be free, px.  Default 0.
    grip : str, optional
        Grip poses tested, as :func:`grip_poses` names them.  Default ``box``.
    step_rad : float, optional
        Sampling step of the circle, rad.  Default 0.05 deg.
    tolerance_rad : float, optional
        Bisection tolerance of each interval end, rad.  Default 1e-9.
    occluders_xz_mm : sequence of array_like (K_i, 2), optional
        Solids other than pins in the measured rows (:func:`occluder_gap_px`); every pin's
        silhouette must also keep ``margin_px`` from theirs.  Default none.
    corners_xz_mm : array_like (N, C, 2), optional
        Prism pins' corners, as :func:`silhouette_gap_px` takes them (default: every pin round).

    Returns
    -------
    ndarray (K, 2)
        Free intervals (start, end), rad, start in [0, 2 pi), end > start.

    Raises
    ------
    ValueError
        When a pin reaches the camera (see :func:`silhouette_gap_px`).

    Examples
    --------
    Two pins of 0.6 mm at (x, z) = (+-3, 0) mm and the camera 121 mm from the axis: they overlap
    while the camera looks along the pair, within asin(0.6 / 6) = 5.74 deg of 90 and 270 deg.

    >>> import numpy as np
    >>> from pipeline.occlusion import GripBounds, exact_free_intervals
    >>> layout, diameters = np.array([[-3.0, 0.0], [3.0, 0.0]]), np.full(2, 0.6)
    >>> free = exact_free_intervals(layout, diameters, 121.0, 16.0 / 0.0048, GripBounds(0.0, 0.0), grip="nominal")
    >>> np.round(np.rad2deg(free), 3)
    array([[ 95.739, 264.261],
           [275.739, 444.261]])

    Over the grip box, with 2 px of clearance between the silhouettes:

    >>> free = exact_free_intervals(layout, diameters, 121.0, 16.0 / 0.0048, GripBounds(0.2, np.deg2rad(0.5)), 2.0)
    >>> np.round(np.rad2deg(free), 2)
    array([[ 97.04, 262.96],
           [277.04, 442.96]])
    """
    poses = grip_poses(bounds, grip)

    def is_free(angles):
        gaps = silhouette_gap_px(
            layout_xz_mm, diameters_mm, camera_radius_mm, focal_length_px, angles, poses, corners_xz_mm
        )
        if len(occluders_xz_mm):
            gaps = np.minimum(
                gaps,
                occluder_gap_px(
                    occluders_xz_mm,
                    layout_xz_mm,
                    diameters_mm,
                    camera_radius_mm,
                    focal_length_px,
                    angles,
                    poses,
                    corners_xz_mm,
                ),
            )
        return gaps.min(axis=1) > margin_px

    n = int(np.ceil(TWO_PI / step_rad))
    grid = np.arange(n + 1) * (TWO_PI / n)
    free = is_free(grid)
    free[-1] = free[0]
    change = np.flatnonzero(free[1:] != free[:-1])
    if len(change) == 0:
        return np.array([[0.0, TWO_PI]]) if free[0] else np.zeros((0, 2))
    lo, hi = grid[change], grid[change + 1]
    lo_free = free[change]
    while np.max(hi - lo) > tolerance_rad:  # vectorised bisection of every change at once
        mid = 0.5 * (lo + hi)
        same = is_free(mid) == lo_free
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    edge = 0.5 * (lo + hi)
    rises = edge[~lo_free]  # occluded -> free: an interval starts
    falls = edge[lo_free]
    if free[0]:  # the first change is a fall: the interval through 0 ends there
        falls = np.roll(falls, -1) + np.where(np.arange(len(falls)) == len(falls) - 1, TWO_PI, 0.0)
    return np.stack((rises, falls), -1)


# --------------------------------------------------------------------------- interval algebra


def shrink_intervals(intervals: np.ndarray, by_rad: float) -> np.ndarray:
    """Intervals narrowed by ``by_rad`` at each end (a commanded angle inside stays free when the
    true angle differs by up to by_rad); those that vanish are dropped.

    Parameters
    ----------
    intervals : array_like (K, 2)
        Free intervals (start, end), rad.
    by_rad : float
        The narrowing at each end, rad (the belt error of the commanded angle).

    Returns
    -------
    ndarray (K', 2)
        The narrowed intervals, rad, sorted by start, each start in [0, 2 pi); the whole circle
        is returned as it is (it has no ends).

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.occlusion import shrink_intervals
    >>> free = np.deg2rad([[96.0, 264.0], [276.0, 444.0]])
    >>> np.round(np.rad2deg(shrink_intervals(free, np.deg2rad(1.0))), 6)
    array([[ 97., 263.],
           [277., 443.]])
    >>> np.round(np.rad2deg(shrink_intervals(free, np.deg2rad(90.0))), 6)  # both vanish
    array([], shape=(0, 2), dtype=float64)
    """
    iv = np.asarray(intervals, float).reshape(-1, 2)
    if len(iv) == 1 and iv[0, 1] - iv[0, 0] >= TWO_PI:
        return iv.copy()  # the whole circle has no ends
    out = np.stack((iv[:, 0] + by_rad, iv[:, 1] - by_rad), -1)
    out = out[out[:, 1] > out[:, 0]]
    shift = np.floor(out[:, :1] / TWO_PI) * TWO_PI
    out = out - shift
    return out[np.argsort(out[:, 0])]


def in_intervals(angles_rad: np.ndarray, intervals: np.ndarray) -> np.ndarray:
    """Boolean mask: which angles lie inside (closed) some interval.

    Parameters
    ----------
    angles_rad : array_like (...)
        Angles, rad, any turn (taken modulo 2 pi).
    intervals : array_like (K, 2)
        Intervals (start, end), rad; an end past 2 pi wraps through 0.

    Returns
    -------
    ndarray (...) of bool
        Whether each angle lies in some interval, ends included (to 1e-12 rad).

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.occlusion import in_intervals
    >>> free = np.deg2rad([[96.0, 264.0], [276.0, 444.0]])
    >>> in_intervals(np.deg2rad([0.0, 90.0, 100.0, 270.0, -60.0]), free)
    array([ True, False,  True, False,  True])
    """
    a = np.mod(np.asarray(angles_rad, float), TWO_PI)[..., None]
    iv = np.asarray(intervals, float).reshape(-1, 2)
    rel = np.mod(a - iv[:, 0] + 1e-12, TWO_PI) - 1e-12  # the same rounding margin at both ends
    return np.any(rel <= iv[:, 1] - iv[:, 0] + 1e-12, axis=-1)


def distance_to_boundary(angles_rad: np.ndarray, intervals: np.ndarray) -> np.ndarray:
    """Angular distance (rad) from each angle to the nearest interval end (inf if there is none).

    Parameters
    ----------
    angles_rad : array_like (...)
        Angles, rad.
    intervals : array_like (K, 2)
        Intervals (start, end), rad.

    Returns
    -------
    ndarray (...)
        Circular distance to the nearest start or end, rad; inf for no interval or the whole
        circle.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.occlusion import distance_to_boundary
    >>> free = np.deg2rad([[96.0, 264.0], [276.0, 444.0]])
    >>> np.round(np.rad2deg(distance_to_boundary(np.deg2rad([0.0, 100.0, 180.0]), free)), 6)
    array([84.,  4., 84.])
    >>> distance_to_boundary([0.0, 1.0], np.array([[0.0, 2 * np.pi]]))  # the whole circle has no ends
    array([inf, inf])
    """
    iv = np.asarray(intervals, float).reshape(-1, 2)
    if len(iv) == 0 or (len(iv) == 1 and iv[0, 1] - iv[0, 0] >= TWO_PI):
        return np.full(np.shape(angles_rad), np.inf)
    d = np.mod(np.asarray(angles_rad, float)[..., None] - iv.ravel() + np.pi, TWO_PI) - np.pi
    return np.abs(d).min(-1)


# --------------------------------------------------------------------------- angle selection


def _greedy(intervals: np.ndarray, first: float, separation: float, limit: int) -> list[float]:
    """Points placed from ``first`` (an interval start), each at the earliest free angle at least
    ``separation`` after the previous, while the last stays ``separation`` before first + 2 pi."""
    iv = intervals.copy()
    iv = iv + np.floor((first - iv[:, :1]) / TWO_PI + 1e-12) * TWO_PI  # starts in (first - 2pi, first]
    iv = np.concatenate((iv, iv + TWO_PI))
    iv = iv[np.argsort(iv[:, 0])]
    points = [first]
    while len(points) < limit:
        want = points[-1] + separation
        ok = iv[:, 1] >= want
        if not ok.any():
            break
        k = np.flatnonzero(ok)[0]
        x = max(want, iv[k, 0])
        if x > first + TWO_PI - separation + 1e-12:
            break
        points.append(x)
    return points


def max_count(intervals: np.ndarray, separation_rad: float, limit: int = 10_000) -> int:
    """Largest number of angles in the intervals that are pairwise at least separation_rad apart
    around the circle.  Rotating an optimal set until one angle meets an interval's start keeps
    every gap, so a greedy placement from each start finds the optimum.

    Parameters
    ----------
    intervals : array_like (K, 2)
        Free intervals (start, end), rad.
    separation_rad : float
        The least circular gap between two angles, rad.
    limit : int, optional
        Stop counting at this many angles.  Default 10 000.

    Returns
    -------
    int
        The largest number of angles (0 without an interval).

    Examples
    --------
    Two free intervals of 168 deg each:

    >>> import numpy as np
    >>> from pipeline.occlusion import max_count
    >>> free = np.deg2rad([[96.0, 264.0], [276.0, 444.0]])
    >>> [max_count(free, np.deg2rad(sep)) for sep in (30.0, 90.0, 170.0)]
    [12, 4, 2]
    """
    iv = np.asarray(intervals, float).reshape(-1, 2)
    if len(iv) == 0:
        return 0
    return max(len(_greedy(iv, s, separation_rad, limit)) for s in iv[:, 0])


def choose_angles(intervals: np.ndarray, k: int, min_separation_rad: float) -> np.ndarray:
    """K shooting angles inside the intervals, spread as evenly as they allow.

    The smallest circular gap between consecutive angles is maximised (bisection over the gap with
    the greedy placement of :func:`max_count`); then each angle in turn moves to the middle of the
    range its neighbours (at that gap) and its interval leave it, which keeps every gap and takes
    angles off interval ends where there is room.

    Parameters
    ----------
    intervals : array_like (M, 2)
        Free intervals, rad (already shrunk by the belt error).
    k : int
        Number of angles.
    min_separation_rad : float
        The least gap accepted between two angles, rad.

    Returns
    -------
    ndarray (k,)
        Angles in [0, 2 pi), rad, ascending.

    Raises
    ------
    ValueError
        When k < 1, or when fewer than k angles fit at min_separation_rad; the message gives how
        many fit.

    Examples
    --------
    Four angles a quarter turn apart fit the two free intervals of 166 deg:

    >>> import numpy as np
    >>> from pipeline.occlusion import choose_angles
    >>> free = np.deg2rad([[97.0, 263.0], [277.0, 443.0]])
    >>> np.round(np.rad2deg(choose_angles(free, 4, np.deg2rad(30.0))), 6)
    array([  7.,  97., 187., 277.])
    >>> choose_angles(free, 13, np.deg2rad(30.0))
    Traceback (most recent call last):
        ...
    ValueError: no 13 occlusion-free shooting angles at least 30 deg apart: the largest feasible K is 12
    """
    iv = np.asarray(intervals, float).reshape(-1, 2)
    if k < 1:
        raise ValueError(f"need at least one shooting angle, got k={k}")
    fit = max_count(iv, min_separation_rad, limit=k)
    if fit < k:
        raise ValueError(
            f"no {k} occlusion-free shooting angles at least {np.rad2deg(min_separation_rad):g} deg "
            f"apart: the largest feasible K is {fit}"
        )
    lo, hi = min_separation_rad, TWO_PI / k
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if max_count(iv, mid, limit=k) >= k else (lo, mid)
    gap = lo
    points = next(p for p in (_greedy(iv, s, gap, k) for s in iv[:, 0]) if len(p) >= k)
    points = np.array(points[:k])
    whole = len(iv) == 1 and iv[0, 1] - iv[0, 0] >= TWO_PI
    for _ in range(50):
        for i in range(k):
            if k == 1:
                break
            prev = points[i - 1] - (TWO_PI if i == 0 else 0.0)
            nxt = points[(i + 1) % k] + (TWO_PI if i == k - 1 else 0.0)
            a, b = prev + gap, nxt - gap
            if not whole:  # stay inside the interval that holds the angle
                # an angle a rounding error before its interval's start is at the start, not a turn later
                rel = np.mod(points[i] - iv[:, 0] + 1e-9, TWO_PI) - 1e-9
                m = int(np.flatnonzero(rel <= iv[:, 1] - iv[:, 0] + 1e-9)[0])
                start = points[i] - rel[m]
                a, b = max(a, start), min(b, start + iv[m, 1] - iv[m, 0])
            if b >= a:
                points[i] = 0.5 * (a + b)
    return np.sort(_wrap(points))


def _wrap(angles_rad: np.ndarray) -> np.ndarray:
    """Angles onto [0, 2 pi): np.mod of a tiny negative angle rounds to 2 pi itself."""
    a = np.mod(np.asarray(angles_rad, float), TWO_PI)
    return np.where(a >= TWO_PI, 0.0, a)


def refine_angles(
    angles_rad: np.ndarray,
    intervals: np.ndarray,
    min_separation_rad: float,
    objective,
    step_rad: float = np.deg2rad(1.0),
    sweeps: int = 3,
) -> np.ndarray:
    """Move shooting angles inside the free intervals to lower a predicted error.

    Coordinate descent from a feasible set (e.g. :func:`choose_angles`): each angle in turn tries
    every position on a ``step_rad`` grid of its interval that keeps ``min_separation_rad`` to the
    other angles, and takes the one with the smallest ``objective``; sweeps stop when no angle
    moves.  Every candidate stays inside the intervals, so the set stays occlusion-free.

    Parameters
    ----------
    angles_rad : array_like (K,)
        Feasible starting angles, rad.
    intervals : array_like (M, 2)
        Free intervals, rad (already shrunk by the belt error).
    min_separation_rad : float
        The least circular gap between two angles, rad.
    objective : callable
        (K,) angles, rad -> float, e.g. the worst pin's Cramer-Rao bound.
    step_rad : float, optional
        Spacing of the candidate positions, rad.  Default 1 deg.
    sweeps : int, optional
        Coordinate-descent sweeps at most.  Default 3.

    Returns
    -------
    ndarray (K,)
        Angles in [0, 2 pi), rad, ascending, with objective no larger than at the start.

    Examples
    --------
    A toy objective that favours angles near 180 deg gathers the angles there, 30 deg apart:

    >>> import numpy as np
    >>> from pipeline.occlusion import choose_angles, refine_angles
    >>> free = np.deg2rad([[97.0, 263.0], [277.0, 443.0]])
    >>> start = choose_angles(free, 4, np.deg2rad(30.0))
    >>> def objective(angles):
    ...     return float(np.sum(np.cos(angles)))
    >>> best = refine_angles(start, free, np.deg2rad(30.0), objective, step_rad=np.deg2rad(5.0))
    >>> np.round(np.rad2deg(best), 6)
    array([127., 157., 187., 217.])
    >>> objective(best) < objective(start)
    True
    """
    iv = np.asarray(intervals, float).reshape(-1, 2)
    points = np.sort(_wrap(angles_rad))
    candidates = np.concatenate([np.arange(a, b + 1e-12, step_rad) for a, b in iv] + [points])
    candidates = np.unique(np.mod(candidates, TWO_PI))
    best = objective(points)
    for _ in range(sweeps):
        moved = False
        for i in range(len(points)):
            others = np.delete(points, i)
            gap = np.abs(np.mod(candidates[:, None] - others[None, :] + np.pi, TWO_PI) - np.pi)
            for c in candidates[gap.min(axis=1) >= min_separation_rad - 1e-12]:
                trial = points.copy()
                trial[i] = c
                value = objective(trial)
                if value < best - 1e-12 * abs(best):
                    best, points, moved = value, trial, True
        if not moved:
            break
    return np.sort(points)
