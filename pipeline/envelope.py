"""Envelope method of paper 001 (sections 3-4): pin centres from back-projection rays in plane A.

Every sub-pixel edge point found on line L (the image of plane A, the optical-centre rotation
plane) back-projects to a ray that lies in plane A (eq. 12-15); turned into the axis frame R for
its view (eq. 16-17) it is a 2-D line in (x, z).  Along L the edges of one view come in pairs
(entering a pin's silhouette, leaving it), and each pair bounds a *wedge*: the cone from that
view's optical centre that holds the pin's cross-section.  The pins' cross-sections lie in the
intersection over views of the union of each view's wedges -- the envelope.  Its connected
regions hold the pins, and also "ghosts" where wedges of *different* pins meet; regions are
therefore assigned to pins from the nominal layout and a coarse pose, never by size.

Two envelopes are built:

``exact``
    Each region as a convex polygon (the intersection of one wedge per view, clipped view by
    view, all polygon-wedge pairs of a view at once), and its largest inscribed circle as the
    Chebyshev centre of its half-planes: the optimum of that linear program, found exactly by
    solving every triple of the region's edge-carrying half-planes (:func:`_chebyshev`).
``raster``
    The paper's "virtual imaging plane": cells of side ``resolution_mm`` inside a wedge of every
    view, connected components, largest inscribed circle from ``cv2.distanceTransform``.  Tie
    rule: the centre is the mean position of all cells whose distance equals the maximum (within
    1e-3 cell), the radius the maximum distance minus half a cell (the transform measures
    centre-to-centre distances to the nearest outside cell).  For speed (as the paper does, by
    "choosing a suitable pixel region") a coarse raster of the whole search box finds the
    regions and each assigned region is re-rastered at ``resolution_mm`` in its own window.

Beside the inscribed circle, a robust least-squares circle of the pin's known (nominal) radius
tangent to the rays of its wedges (:func:`circle_fit_to_rays`) uses every ray of the pin, not
only the binding ones: the inscribed circle follows any one ray that cuts into the pin (a faulty
edge), the fit rejects it as an outlier, and likewise the outer rays of merged silhouettes.  A
pin that is not round (:class:`pipeline.sections.PinSection` in :attr:`Layout.sections`) is
fitted with each ray at the section's support distance along it (:func:`ray_supports_mm`).

The correction of the part's pose is given by eq. 18 from the two pins farthest apart in the
nominal layout, and by a least-squares rigid fit (2-D Procrustes) of all pin centres to the
layout.  Both are reported as a :class:`Correction` in the grip's convention:
``centre = Rot(rotation) @ nominal + offset`` with ``Rot`` the shaft rotation of paper 000 eq. 2,
(x, z) -> (x cos t + z sin t, -x sin t + z cos t).

Input conventions: edge points are (2, n) arrays, u then v, in continuous pixel coordinates
(pixel i covers [i, i + 1)); polarity as :func:`pipeline.features.edges_on_line_L` gives it: -1
where the image goes from bright to dark with increasing u (entering a pin), +1 dark to bright
(leaving).  View angles are the shaft angles of each view from the first view, radians; turning
the part by theta is equivalent to turning the camera by -theta.  Lengths are mm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from itertools import combinations

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .camera import Calibration, ray_directions, rotate_xz
from .sections import PinSection

__all__ = [
    "PIN_OK",
    "PIN_MERGED",
    "PIN_SPLIT",
    "PIN_MISSING",
    "LineEdges",
    "ViewWedges",
    "Layout",
    "Correction",
    "Region",
    "EnvelopeResult",
    "back_projection_rays",
    "view_wedges",
    "exact_regions",
    "chebyshev_centres",
    "raster_mask",
    "raster_regions",
    "refine_raster",
    "ray_supports_mm",
    "circle_fit_to_rays",
    "rigid_fit",
    "correction_eq18",
    "coarse_pose",
    "assign_regions",
    "search_box",
    "estimate_envelope",
]

PIN_OK, PIN_MERGED, PIN_SPLIT, PIN_MISSING = "ok", "merged", "split", "missing"


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class LineEdges:
    """Edge points of one view on line L.

    Parameters
    ----------
    points_uv : (2, n) float
        u then v of each edge point, px, continuous coordinates.
    polarity : (n,) int
        -1 entering a silhouette with increasing u (bright to dark), +1 leaving it.

    Examples
    --------
    The two sides of one pin's silhouette on L (as :func:`pipeline.features.edges_on_line_L`
    returns them):

    >>> import numpy as np
    >>> from pipeline.envelope import LineEdges
    >>> edges = LineEdges(np.array([[658.97, 675.23], [480.0, 480.0]]), np.array([-1, 1]))
    >>> edges.points_uv.shape, edges.polarity.tolist()
    ((2, 2), [-1, 1])
    """

    points_uv: np.ndarray
    polarity: np.ndarray


@dataclass(frozen=True)
class ViewWedges:
    """The silhouette wedges of one view in plane A, frame R.

    Made by :func:`view_wedges`.

    Attributes
    ----------
    angle_rad : float
        The view's shaft angle from the first view, rad.
    axis_distance_mm : float
        Lz, mm.
    origin_xz : ndarray (2,)
        Optical centre of the view in frame R, mm.
    s_left, s_right : ndarray (W,)
        Image slopes x/z (in the view's own, untilted frame) of each wedge's entering and leaving
        ray, ascending; a point is inside wedge w iff its slope lies in [s_left[w], s_right[w]].
    normal_left, normal_right : ndarray (W, 2)
        Unit normals of the two rays in frame R, pointing into the wedge; the wedge is
        {p : normal . (p - origin) >= 0} for both.
    unpaired : int
        Number of edge points that did not pair into a wedge (missing partner edges).

    Methods
    -------
    slopes(points_xz)
        Image slope x/z of points (..., 2), mm, seen from this view, and whether they are in
        front of the optical centre.
    wedge_of(points_xz)
        Index of the wedge holding each point (...,), -1 outside every wedge.

    Examples
    --------
    Two silhouettes and a fifth, unpaired edge in the view at angle 0:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration
    >>> from pipeline.envelope import LineEdges, view_wedges
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> edges = LineEdges(np.array([[600.0, 620.0, 700.0, 720.0, 800.0], [480.0] * 5]), np.array([-1, 1, -1, 1, -1]))
    >>> view = view_wedges(cal, edges, 0.0)
    >>> view.s_left, view.s_right, view.unpaired
    (array([-0.012,  0.018]), array([-0.006,  0.024]), 1)
    >>> view.wedge_of(np.array([[-1.0, 0.0], [2.5, 0.0], [0.0, 0.0]]))
    array([ 0,  1, -1])
    """

    angle_rad: float
    axis_distance_mm: float
    origin_xz: np.ndarray
    s_left: np.ndarray
    s_right: np.ndarray
    normal_left: np.ndarray
    normal_right: np.ndarray
    unpaired: int = 0

    def slopes(self, points_xz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Image slope x/z of points (..., 2) seen from this view, and whether they are in front."""
        q = rotate_xz(points_xz, self.angle_rad)  # the part as the fixed camera sees it
        depth = q[..., 1] + self.axis_distance_mm
        return q[..., 0] / np.where(depth > 0, depth, np.nan), depth > 0

    def wedge_of(self, points_xz: np.ndarray) -> np.ndarray:
        """Index of the wedge holding each point (...,), -1 outside every wedge."""
        if len(self.s_left) == 0:  # a view without silhouettes (a blank image): every point is outside
            return np.full(np.shape(points_xz)[:-1], -1)
        s, front = self.slopes(points_xz)
        idx = np.searchsorted(self.s_left, np.where(front, s, -np.inf), side="right") - 1
        inside = front & (idx >= 0) & (s <= self.s_right[np.clip(idx, 0, None)])
        return np.where(inside, idx, -1)


@dataclass(frozen=True)
class Layout:
    """What the machine knows of the part: nominal pin centres, diameters and cross-sections.

    Parameters
    ----------
    centres_xz : ndarray (N, 2)
        Nominal centres (x, z) in the component frame, mm.
    diameters : ndarray (N,)
        Pin diameters, mm (a rectangular pin's: its inscribed circle's).
    names : tuple of str, optional
        Pin names.  Default: none.
    sections : tuple of PinSection (N,), optional
        Each pin's cross-section in the component frame (:class:`pipeline.sections.PinSection`),
        for the known-radius fit's ray distances (:func:`ray_supports_mm`).  Default None: round
        pins of ``diameters``.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.envelope import Layout
    >>> from pipeline.sections import PinSection
    >>> layout = Layout(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6), ("P1", "P2"))
    >>> layout.centres_xz.shape, layout.names, layout.sections
    ((2, 2), ('P1', 'P2'), None)
    >>> square = Layout(np.array([[0.0, 8.0]]), np.array([0.64]), ("S",), (PinSection.rect(0.64, 0.64),))
    >>> square.sections[0].shape
    'rect'
    """

    centres_xz: np.ndarray
    diameters: np.ndarray
    names: tuple[str, ...] = ()
    sections: tuple[PinSection, ...] | None = None


@dataclass(frozen=True)
class Correction:
    """Pose of the part: ``centre = Rot(rotation_rad) @ nominal + (offset_x_mm, offset_z_mm)``
    (Rot: paper 000 eq. 2).  ``pins`` are the indices of the pins it was computed from.

    Parameters
    ----------
    offset_x_mm, offset_z_mm : float
        The offset (x, z), mm.
    rotation_rad : float
        The rotation rho, rad (a positive rho turns +Z toward +X).
    pins : tuple of int, optional
        Indices of the pins the correction was computed from.  Default: none.

    Methods
    -------
    apply(nominal_xz)
        The centres (..., 2), mm, of nominal points (..., 2), mm, at this pose.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.envelope import Correction
    >>> pose = Correction(0.05, -0.03, np.pi / 2)
    >>> np.round(pose.apply(np.array([[0.0, 1.0], [1.0, 0.0]])), 12) + 0.0
    array([[ 1.05, -0.03],
           [ 0.05, -1.03]])
    """

    offset_x_mm: float
    offset_z_mm: float
    rotation_rad: float
    pins: tuple[int, ...] = ()

    def apply(self, nominal_xz: np.ndarray) -> np.ndarray:
        """Centres (..., 2), mm, of nominal points (..., 2), mm, at this pose."""
        return rotate_xz(nominal_xz, self.rotation_rad) + np.array([self.offset_x_mm, self.offset_z_mm])


@dataclass(frozen=True)
class Region:
    """One connected region of the envelope.

    Made by :func:`exact_regions` (with ``polygon_xz``) or :func:`raster_regions` (with
    ``cells``).

    Attributes
    ----------
    centre_xz : ndarray (2,)
        Representative point, mm (exact: the polygon's vertex mean; raster: the component's cell
        centroid), used to match regions to pins.
    wedges : ndarray (K,) of int
        Index of the wedge of each view the region lies in (raster: at ``centre_xz``, -1 where
        the centroid is outside every wedge of a view).
    polygon_xz : ndarray (m, 2) or None
        Vertices of the convex polygon, mm (exact envelope), or None.
    cells : ndarray (c, 2) or None
        Cell centres, mm (raster envelope), or None.

    Examples
    --------
    One round pin of radius 0.3 mm at (x, z) = (1, 2) mm, seen in four views a quarter turn apart
    by an untilted camera; its exact edges on line L (the row v = 480) come from the tangents:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, rotate_xz
    >>> from pipeline.envelope import LineEdges, exact_regions, view_wedges
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> def line_edges(centres_xz, radius, angle):  # exact line-L edges of round pins in one view
    ...     q = rotate_xz(centres_xz, angle)  # the pins as the fixed camera sees them
    ...     phi = np.arctan2(q[:, 0], q[:, 1] + 121.0)  # direction of each centre from the camera
    ...     half = np.arcsin(radius / np.hypot(q[:, 0], q[:, 1] + 121.0))
    ...     u = 640.0 + cal.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    ...     return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.repeat([-1, 1], len(q)))
    >>> angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    >>> views = [view_wedges(cal, line_edges(np.array([[1.0, 2.0]]), 0.3, a), a) for a in angles]
    >>> (region,) = exact_regions(views, (-1.0, 3.0, 0.0, 4.0))
    >>> region.wedges, region.polygon_xz.shape, region.cells is None
    (array([0, 0, 0, 0]), (8, 2), True)
    >>> np.round(region.centre_xz, 3)
    array([1., 2.])
    """

    centre_xz: np.ndarray
    wedges: np.ndarray
    polygon_xz: np.ndarray | None = None
    cells: np.ndarray | None = field(default=None, repr=False)


@dataclass(frozen=True)
class EnvelopeResult:
    """Per-pin estimates of :func:`estimate_envelope`.

    Attributes
    ----------
    centres_xz : ndarray (N, 2)
        Largest-inscribed-circle centres in frame R, mm (NaN unless status ok).
    radii : ndarray (N,)
        Their radii, mm.
    fit_centres_xz, fit_radii : ndarray (N, 2), ndarray (N,)
        The robust known-radius circle fit to the rays of each pin's wedges
        (:func:`circle_fit_to_rays`), mm; fit_radii is the measured mean ray distance.
    status : ndarray (N,) of str
        ``ok``, ``merged`` (one region holds several pins), ``split`` (several regions within the
        pin's cross-section) or ``missing``.
    region_of_pin : ndarray (N,) of int
        Index into ``regions``, -1 unless ok.
    regions : list of Region
        Every region found (pins and ghosts).
    coarse_pose : Correction
        The pose used to assign regions to pins.
    correction_eq18, correction_rigid : Correction or None
        :class:`Correction` by eq. 18 and by the rigid fit (None with fewer than two ok pins).
    method : str
        ``exact`` or ``raster``.

    Examples
    --------
    Two pins of 0.6 mm at (x, z) = (+-3, 8) mm, the part gripped 0.05 mm off in x, -0.03 mm in z and
    turned by 0.01 rad; exact edges on line L (the row v = 480 of an untilted camera) in six views:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, rotate_xz
    >>> from pipeline.envelope import Correction, Layout, LineEdges, estimate_envelope
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> def line_edges(centres_xz, radius, angle):  # exact line-L edges of round pins in one view
    ...     q = rotate_xz(centres_xz, angle)  # the pins as the fixed camera sees them
    ...     phi = np.arctan2(q[:, 0], q[:, 1] + 121.0)  # direction of each centre from the camera
    ...     half = np.arcsin(radius / np.hypot(q[:, 0], q[:, 1] + 121.0))
    ...     u = 640.0 + cal.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    ...     return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.repeat([-1, 1], len(q)))
    >>> layout = Layout(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6))
    >>> true_xz = Correction(0.05, -0.03, 0.01).apply(layout.centres_xz)
    >>> angles = np.deg2rad([0.0, 40.0, 130.0, 180.0, 220.0, 310.0])
    >>> edges = [line_edges(true_xz, 0.3, a) for a in angles]
    >>> result = estimate_envelope(cal, edges, angles, layout)
    >>> result.method, result.status.tolist(), len(result.regions)
    ('exact', ['ok', 'ok'], 2)
    >>> np.allclose(result.centres_xz, true_xz, atol=1e-9), np.allclose(result.radii, 0.3)
    (True, True)
    """

    centres_xz: np.ndarray
    radii: np.ndarray
    fit_centres_xz: np.ndarray
    fit_radii: np.ndarray
    status: np.ndarray
    region_of_pin: np.ndarray
    regions: list[Region]
    coarse_pose: Correction
    correction_eq18: Correction | None
    correction_rigid: Correction | None
    method: str


# --------------------------------------------------------------------------- rays and wedges


def back_projection_rays(calibration: Calibration, points_uv: np.ndarray, view_angle_rad: float):
    """Back-projection rays of edge points on line L in plane A, frame R (eq. 12-17).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    points_uv : array_like (2, n)
        u then v of the edge points, px.
    view_angle_rad : float
        Shaft angle of the view from the first view, rad.

    Returns
    -------
    origin_xz : ndarray (2,)
        The view's optical centre, mm: (0, -Lz) turned by -theta.
    directions_xz : ndarray (n, 2)
        Unit directions (x, z) of the rays in frame R (the ray's y component, zero for points
        exactly on L, is dropped: the ray is projected onto plane A).
    slopes : ndarray (n,)
        x/z of the directions in the view's own frame (the order of the edges along L).

    Examples
    --------
    The principal point and a point 1000 px right of it; turning the part by a quarter turn
    puts the camera at +X in frame R:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration
    >>> from pipeline.envelope import back_projection_rays
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> points = np.array([[640.0, 1640.0], [480.0, 480.0]])
    >>> origin, directions, slopes = back_projection_rays(cal, points, 0.0)
    >>> origin, np.round(directions, 6), np.round(slopes, 12)
    (array([   0., -121.]), array([[0.      , 1.      ],
           [0.287348, 0.957826]]), array([0. , 0.3]))
    >>> origin, directions, _ = back_projection_rays(cal, points, np.pi / 2)
    >>> np.round(origin, 9) + 0.0, np.round(directions, 6) + 0.0
    (array([121.,   0.]), array([[-1.      ,  0.      ],
           [-0.957826,  0.287348]]))
    """
    uv = np.asarray(points_uv, float).T
    d = ray_directions(calibration, uv)[:, [0, 2]]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    origin = rotate_xz(np.array([0.0, -calibration.axis_distance_mm]), -view_angle_rad)
    return origin, rotate_xz(d, -view_angle_rad), d[:, 0] / d[:, 1]


def view_wedges(calibration: Calibration, edges: LineEdges, view_angle_rad: float) -> ViewWedges:
    """Pair one view's edges along L into silhouette wedges.

    An entering edge (-1) opens a wedge and the next leaving edge (+1) closes it; an edge
    without a partner (a silhouette cut by the image border, a missed edge) is counted in
    ``unpaired`` and dropped.  Overlapping pins give one wider wedge, which still holds both.

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    edges : LineEdges
        The view's edge points on line L, px, with their polarities.
    view_angle_rad : float
        Shaft angle of the view from the first view, rad.

    Returns
    -------
    ViewWedges
        The view's wedges in frame R, ordered along L.

    Examples
    --------
    Two silhouettes and a fifth edge without a partner:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration
    >>> from pipeline.envelope import LineEdges, view_wedges
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> edges = LineEdges(np.array([[600.0, 620.0, 700.0, 720.0, 800.0], [480.0] * 5]), np.array([-1, 1, -1, 1, -1]))
    >>> view = view_wedges(cal, edges, 0.0)
    >>> len(view.s_left), view.unpaired
    (2, 1)
    >>> view.s_left, view.s_right  # x/z of the rays: (u - cx) / f
    (array([-0.012,  0.018]), array([-0.006,  0.024]))
    """
    origin, directions, slopes = back_projection_rays(calibration, edges.points_uv, view_angle_rad)
    order = np.argsort(slopes)
    pol = np.asarray(edges.polarity)[order]
    # a wedge is an entering edge immediately followed (along L) by a leaving one
    opens = np.flatnonzero((pol[:-1] < 0) & (pol[1:] > 0))
    left, right = order[opens], order[opens + 1]
    # (dz, -dx) points toward larger slope (larger u): into the wedge from its left ray
    rot90 = np.array([[0.0, 1.0], [-1.0, 0.0]])
    n_left = directions[left] @ rot90.T
    n_right = -(directions[right] @ rot90.T)
    return ViewWedges(
        float(view_angle_rad),
        calibration.axis_distance_mm,
        origin,
        slopes[left],
        slopes[right],
        n_left,
        n_right,
        int(len(pol) - 2 * len(opens)),
    )


def _half_planes(views: list[ViewWedges], wedges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constraints A p <= b (unit rows) of intersections of one wedge per view.

    Parameters
    ----------
    wedges : (R, K) the wedge of each view, per region (every index valid)

    Returns
    -------
    a : (R, 2K, 2); b : (R, 2K), mm -- view k's left ray in row 2k, its right ray in row 2k + 1
    """
    w = np.asarray(wedges, int).reshape(-1, len(views))
    n = np.stack(
        [np.stack((v.normal_left[w[:, k]], v.normal_right[w[:, k]]), axis=1) for k, v in enumerate(views)], axis=1
    )  # (R, K, 2, 2)
    offset = np.einsum("rkji,ki->rkj", n, np.array([v.origin_xz for v in views]))
    return -n.reshape(len(w), -1, 2), -offset.reshape(len(w), -1)


# --------------------------------------------------------------------------- exact envelope


def _pad(polygons: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Convex polygons of different vertex counts as one (P, M, 2) array, each padded with
    copies of its first vertex (so the closing edge and the padding's zero-length edges keep
    shoelace sums and containment tests unchanged), and their vertex counts (P,)."""
    counts = np.array([len(p) for p in polygons], int)
    out = np.empty((len(polygons), max(int(counts.max(initial=0)), 1), 2))
    for k, p in enumerate(polygons):
        out[k, : len(p)] = p
        out[k, len(p) :] = p[0] if len(p) else np.nan
    return out, counts


def _clip(polygons: np.ndarray, counts: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Padded convex polygons (P, M, 2) (see :func:`_pad`) each clipped to its own half-plane
    {p : a[k] . p <= b[k]} (Sutherland-Hodgman, all polygons at once).

    Returns the clipped polygons, padded the same way, and their vertex counts (P,)."""
    p_count, m = polygons.shape[:2]
    if p_count == 0:
        return polygons, counts
    g = polygons[..., 0] * a[:, None, 0] + polygons[..., 1] * a[:, None, 1] - b[:, None]
    real = np.arange(m) < counts[:, None]
    # vertex i + 1 (the padding repeats vertex 0), by slices: a fancy index is slower
    nxt = np.concatenate((polygons[:, 1:], polygons[:, :1]), axis=1)
    g_nxt = np.concatenate((g[:, 1:], g[:, :1]), axis=1)
    cross = real & (((g < 0) & (g_nxt > 0)) | ((g_nxt < 0) & (g > 0)))
    inside = real & (g <= 0)
    # slot 2i: vertex i if inside; slot 2i + 1: the crossing on edge i -> i + 1; the kept slots
    # move to the front in order, the rest are copies of the first kept one
    keep = np.empty((p_count, m, 2), bool)
    keep[..., 0], keep[..., 1] = inside, cross
    keep = keep.reshape(p_count, 2 * m)
    slot = np.cumsum(keep, axis=1)
    new_counts = slot[:, -1]
    width = max(int(new_counts.max()), 1)
    slot = (slot - 1).reshape(p_count, m, 2)
    out = np.zeros((p_count, width, 2))
    rows, cols = np.nonzero(inside)
    out[rows, slot[rows, cols, 0]] = polygons[rows, cols]
    rows, cols = np.nonzero(cross)
    g_r, g_n = g[rows, cols], g_nxt[rows, cols]
    p, q = polygons[rows, cols], nxt[rows, cols]
    out[rows, slot[rows, cols, 1]] = p + (g_r / (g_r - g_n))[:, None] * (q - p)
    out = np.where((np.arange(width) < new_counts[:, None])[..., None], out, out[:, :1])
    return out, new_counts


def _area(polygons: np.ndarray) -> np.ndarray:
    """Areas (P,) of padded polygons (P, M, 2), mm^2."""
    x, z = polygons[..., 0], polygons[..., 1]
    # vertex i + 1 (the padding repeats vertex 0), by slices: a fancy index is slower
    x_next = np.concatenate((x[:, 1:], x[:, :1]), axis=1)
    z_next = np.concatenate((z[:, 1:], z[:, :1]), axis=1)
    return 0.5 * np.abs(np.sum(x * z_next - z * x_next, axis=1))


def exact_regions(
    views: list[ViewWedges], box_xz: tuple[float, float, float, float], min_area_mm2: float = 1e-8
) -> list[Region]:
    """Regions of the envelope as convex polygons inside a search box.

    Within one view the wedges are disjoint, so every region is the intersection of exactly one
    wedge per view: start from the box and clip each polygon, view by view, by the wedges its
    slope range overlaps (all polygon-wedge pairs of a view clipped at once).

    Parameters
    ----------
    views : list of ViewWedges
        The wedges of every view (K views).
    box_xz : tuple of float
        (x_min, x_max, z_min, z_max), the search box in frame R, mm.
    min_area_mm2 : float, optional
        Polygons smaller than this (slivers from rounding), mm^2, are dropped.  Default 1e-8.

    Returns
    -------
    list of Region
        Every region (pins and ghosts), each with ``polygon_xz``, ``wedges`` (K,) and
        ``centre_xz`` (the vertex mean).

    Examples
    --------
    One round pin of radius 0.3 mm at (x, z) = (1, 2) mm, seen in four views a quarter turn apart
    by an untilted camera; its exact edges on line L (the row v = 480) come from the tangents:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, rotate_xz
    >>> from pipeline.envelope import LineEdges, exact_regions, view_wedges
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> def line_edges(centres_xz, radius, angle):  # exact line-L edges of round pins in one view
    ...     q = rotate_xz(centres_xz, angle)  # the pins as the fixed camera sees them
    ...     phi = np.arctan2(q[:, 0], q[:, 1] + 121.0)  # direction of each centre from the camera
    ...     half = np.arcsin(radius / np.hypot(q[:, 0], q[:, 1] + 121.0))
    ...     u = 640.0 + cal.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    ...     return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.repeat([-1, 1], len(q)))
    >>> angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    >>> views = [view_wedges(cal, line_edges(np.array([[1.0, 2.0]]), 0.3, a), a) for a in angles]
    >>> regions = exact_regions(views, (-1.0, 3.0, 0.0, 4.0))
    >>> len(regions), regions[0].wedges
    (1, array([0, 0, 0, 0]))
    >>> polygon = regions[0].polygon_xz  # about the 0.6 mm square around the pin, corners slightly cut
    >>> len(polygon), bool(np.all(np.hypot(*(polygon - [1.0, 2.0]).T) > 0.3))
    (8, True)
    """
    x0, x1, z0, z1 = box_xz
    polys = np.array([[[x0, z0], [x1, z0], [x1, z1], [x0, z1]]], float)
    counts = np.array([4])
    chosen = np.zeros((1, 0), int)
    for view in views:
        s, front = view.slopes(polys)
        ahead = front.all(axis=1)
        lo, hi = np.where(ahead, s.min(axis=1), np.inf), np.where(ahead, s.max(axis=1), -np.inf)
        pi, wi = np.nonzero((view.s_right[None] >= lo[:, None]) & (view.s_left[None] <= hi[:, None]))
        polys, counts = polys[pi], counts[pi]
        for normals in (view.normal_left, view.normal_right):
            n = normals[wi]
            polys, counts = _clip(polys, counts, -n, -(n @ view.origin_xz))
        keep = (counts >= 3) & (_area(polys) > min_area_mm2)
        polys, counts = polys[keep], counts[keep]
        chosen = np.concatenate((chosen[pi[keep]], wi[keep, None]), axis=1)
    # vertex means: the real vertices summed in order (the padding masked out) over their count
    real = (np.arange(polys.shape[1])[None] < counts[:, None])[..., None]
    means = np.where(real, polys, 0.0).sum(axis=1) / counts[:, None]
    return [Region(m, w, polygon_xz=p[:c]) for m, p, c, w in zip(means, polys, counts, chosen)]


def _chebyshev(a: np.ndarray, b: np.ndarray, feasibility_mm: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Largest inscribed circles of bounded convex regions {p : a_i . p <= b_i} (unit rows).

    The LP max r s.t. a_i . c + r <= b_i has its optimum at a vertex of the (c, r) polytope,
    where three constraints hold with equality: every triple of half-planes is solved at once
    (3x3 systems) and the feasible solution with the largest r is kept -- exact, and for the
    16 half-planes of an 8-view region far cheaper than an LP solver's set-up.

    Parameters
    ----------
    a : (R, H, 2) unit normals; b : (R, H) offsets, mm
    feasibility_mm : slack allowed on the other constraints (rounding)

    Returns
    -------
    centres : (R, 2) mm; radii : (R,) mm (NaN where no triple is feasible: an unbounded or
    empty region)
    """
    i, j, k = _triples(a.shape[1])
    m = np.concatenate((a, np.ones(a.shape[:2] + (1,))), axis=2)  # rows (a_x, a_z, 1)
    r0, r1, r2 = m[:, i], m[:, j], m[:, k]  # (R, T, 3) each: the triple's rows
    c12, c20, c01 = np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)
    det = np.einsum("rti,rti->rt", r0, c12)
    good = np.abs(det) > 1e-12
    # Cramer: the inverse's columns are the cross products over the determinant
    sol = (b[:, i, None] * c12 + b[:, j, None] * c20 + b[:, k, None] * c01) / np.where(good, det, 1.0)[..., None]
    slack = b[:, None, :] - np.einsum("rhi,rti->rth", m, sol)
    ok = good & (slack >= -feasibility_mm).all(axis=2) & (sol[..., 2] >= 0)
    r = np.where(ok, sol[..., 2], -np.inf)
    best = np.argmax(r, axis=1)
    pick = sol[np.arange(len(sol)), best]
    found = np.isfinite(r[np.arange(len(r)), best])
    return np.where(found[:, None], pick[:, :2], np.nan), np.where(found, pick[:, 2], np.nan)


@lru_cache(maxsize=8)
def _triples(h: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All index triples i < j < k below h, as three (T,) arrays."""
    t = np.array(list(combinations(range(h), 3)), int).reshape(-1, 3)
    return t[:, 0], t[:, 1], t[:, 2]


def chebyshev_centres(
    views: list[ViewWedges], regions: list[Region], on_edge_mm: float = 1e-9
) -> tuple[np.ndarray, np.ndarray]:
    """Largest inscribed circles of exact regions: Chebyshev centres of their wedges' half-planes
    (one wedge per view, two half-planes each), exact (:func:`_chebyshev`).

    Only the half-planes that carry an edge of the region's polygon (two of its vertices within
    ``on_edge_mm`` of the line) can bind, so those are solved first; a region whose circle then
    leaves any of its half-planes is solved again on all of them.

    Parameters
    ----------
    views : list of ViewWedges
        The wedges of every view.
    regions : list of Region
        Exact regions (from :func:`exact_regions`), R of them.
    on_edge_mm : float, optional
        Distance within which a polygon vertex counts as on a half-plane's line, mm.
        Default 1e-9.

    Returns
    -------
    centres : ndarray (R, 2)
        Centres of the largest inscribed circles, mm (NaN for an unbounded or empty region).
    radii : ndarray (R,)
        Their radii, mm.

    Examples
    --------
    One round pin of radius 0.3 mm at (x, z) = (1, 2) mm in four views a quarter turn apart (exact
    edges on line L, from the tangents); every wedge is tangent to the pin, so the largest circle
    in the envelope is the pin itself:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, rotate_xz
    >>> from pipeline.envelope import LineEdges, chebyshev_centres, exact_regions, view_wedges
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> def line_edges(centres_xz, radius, angle):  # exact line-L edges of round pins in one view
    ...     q = rotate_xz(centres_xz, angle)  # the pins as the fixed camera sees them
    ...     phi = np.arctan2(q[:, 0], q[:, 1] + 121.0)  # direction of each centre from the camera
    ...     half = np.arcsin(radius / np.hypot(q[:, 0], q[:, 1] + 121.0))
    ...     u = 640.0 + cal.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    ...     return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.repeat([-1, 1], len(q)))
    >>> angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    >>> views = [view_wedges(cal, line_edges(np.array([[1.0, 2.0]]), 0.3, a), a) for a in angles]
    >>> centres, radii = chebyshev_centres(views, exact_regions(views, (-1.0, 3.0, 0.0, 4.0)))
    >>> np.round(centres, 9), np.round(radii, 9)
    (array([[1., 2.]]), array([0.3]))
    """
    if not regions:
        return np.zeros((0, 2)), np.zeros(0)
    a, b = _half_planes(views, np.array([r.wedges for r in regions]))
    polygons, _ = _pad([r.polygon_xz for r in regions])
    near = np.abs(np.einsum("rmi,rhi->rhm", polygons, a) - b[..., None]) <= on_edge_mm
    # padding repeats the first vertex: count distinct vertices on each line
    distinct = np.concatenate(
        (np.ones(polygons.shape[:1] + (1,), bool), np.any(polygons[:, 1:] != polygons[:, :1], axis=2)), axis=1
    )
    edge = (near & distinct[:, None]).sum(axis=2) >= 2
    width = max(int(edge.sum(axis=1).max()), 3)
    order = np.argsort(~edge, axis=1, kind="stable")[:, :width]
    # rows past a region's own edge count repeat its first edge line (a singular triple, skipped)
    order = np.where(np.arange(width)[None] < edge.sum(axis=1)[:, None], order, order[:, :1])
    centres, radii = _chebyshev(np.take_along_axis(a, order[..., None], axis=1), np.take_along_axis(b, order, axis=1))
    slack = b - np.einsum("rhi,ri->rh", a, centres) - radii[:, None]
    redo = ~(slack >= -1e-9).all(axis=1)
    if redo.any():
        centres[redo], radii[redo] = _chebyshev(a[redo], b[redo])
    return centres, radii


# --------------------------------------------------------------------------- raster envelope


def raster_mask(views: list[ViewWedges], box_xz, resolution_mm: float):
    """The virtual imaging plane: cells inside a wedge of every view.

    Parameters
    ----------
    views : list of ViewWedges
        The wedges of every view.
    box_xz : tuple of float
        (x_min, x_max, z_min, z_max), the rastered box in frame R, mm.
    resolution_mm : float
        h, the cell side, mm.

    Returns
    -------
    mask : ndarray (nz, nx) of bool
        Row j at z = z_min + (j + 0.5) h, column i at x = x_min + (i + 0.5) h.
    xs, zs : ndarray (nx,), ndarray (nz,)
        Cell-centre coordinates, mm.

    Examples
    --------
    One round pin of radius 0.3 mm at (x, z) = (1, 2) mm, seen in four views a quarter turn apart
    by an untilted camera; its exact edges on line L (the row v = 480) come from the tangents:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, rotate_xz
    >>> from pipeline.envelope import LineEdges, raster_mask, view_wedges
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> def line_edges(centres_xz, radius, angle):  # exact line-L edges of round pins in one view
    ...     q = rotate_xz(centres_xz, angle)  # the pins as the fixed camera sees them
    ...     phi = np.arctan2(q[:, 0], q[:, 1] + 121.0)  # direction of each centre from the camera
    ...     half = np.arcsin(radius / np.hypot(q[:, 0], q[:, 1] + 121.0))
    ...     u = 640.0 + cal.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    ...     return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.repeat([-1, 1], len(q)))
    >>> angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    >>> views = [view_wedges(cal, line_edges(np.array([[1.0, 2.0]]), 0.3, a), a) for a in angles]
    >>> mask, xs, zs = raster_mask(views, (-1.0, 3.0, 0.0, 4.0), 0.05)
    >>> mask.shape, int(mask.sum())  # about the 0.6 mm square around the pin: 0.36 / 0.05^2 = 144 cells
    ((80, 80), 144)
    >>> xs[:3], zs[:3]
    (array([-0.975, -0.925, -0.875]), array([0.025, 0.075, 0.125]))
    """
    x0, x1, z0, z1 = box_xz
    xs = x0 + (np.arange(max(int(np.ceil((x1 - x0) / resolution_mm)), 1)) + 0.5) * resolution_mm
    zs = z0 + (np.arange(max(int(np.ceil((z1 - z0) / resolution_mm)), 1)) + 0.5) * resolution_mm
    grid = np.stack(np.meshgrid(xs, zs), axis=-1)
    mask = np.ones(grid.shape[:2], bool)
    for view in views:
        mask &= view.wedge_of(grid) >= 0
    return mask, xs, zs


def _distance_peak(mask: np.ndarray, xs: np.ndarray, zs: np.ndarray, h: float):
    """Largest inscribed circle of a binary region from the distance transform (tie rule in the
    module docstring)."""
    padded = np.pad(mask.astype(np.uint8), 1)  # the window's border counts as outside
    dist = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    peak = float(dist.max())
    rows, cols = np.nonzero(dist >= peak - 1e-3)
    return np.array([xs[cols].mean(), zs[rows].mean()]), (peak - 0.5) * h


def raster_regions(views: list[ViewWedges], box_xz, resolution_mm: float) -> list[Region]:
    """Connected regions (8-connectivity) of the raster envelope in the box; centre_xz is the
    component's cell centroid.

    Parameters
    ----------
    views : list of ViewWedges
        The wedges of every view (K views).
    box_xz : tuple of float
        (x_min, x_max, z_min, z_max), the rastered box in frame R, mm.
    resolution_mm : float
        The cell side, mm.

    Returns
    -------
    list of Region
        Every region, each with ``cells`` (its cell centres, mm), ``centre_xz`` and ``wedges``
        (K,), the wedge of each view at the centroid (-1 where it lies outside).

    Examples
    --------
    One round pin of radius 0.3 mm at (x, z) = (1, 2) mm, seen in four views a quarter turn apart
    by an untilted camera; its exact edges on line L (the row v = 480) come from the tangents:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, rotate_xz
    >>> from pipeline.envelope import LineEdges, raster_regions, view_wedges
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> def line_edges(centres_xz, radius, angle):  # exact line-L edges of round pins in one view
    ...     q = rotate_xz(centres_xz, angle)  # the pins as the fixed camera sees them
    ...     phi = np.arctan2(q[:, 0], q[:, 1] + 121.0)  # direction of each centre from the camera
    ...     half = np.arcsin(radius / np.hypot(q[:, 0], q[:, 1] + 121.0))
    ...     u = 640.0 + cal.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    ...     return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.repeat([-1, 1], len(q)))
    >>> angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    >>> views = [view_wedges(cal, line_edges(np.array([[1.0, 2.0]]), 0.3, a), a) for a in angles]
    >>> (region,) = raster_regions(views, (-1.0, 3.0, 0.0, 4.0), 0.05)
    >>> region.cells.shape, region.wedges, np.round(region.centre_xz, 6)
    ((144, 2), array([0, 0, 0, 0]), array([1., 2.]))
    """
    mask, xs, zs = raster_mask(views, box_xz, resolution_mm)
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    regions = []
    for lab in range(1, count):
        rows, cols = np.nonzero(labels == lab)
        cells = np.column_stack((xs[cols], zs[rows]))
        centre = cells.mean(axis=0)
        wedges = np.array([v.wedge_of(centre) for v in views])
        regions.append(Region(centre, wedges, cells=cells))
    return regions


def refine_raster(views: list[ViewWedges], region: Region, coarse_mm: float, resolution_mm: float):
    """Inscribed circle of one raster region re-rastered at ``resolution_mm`` in its own window
    (the region's bounding box plus two coarse cells); only fine cells within one coarse cell of
    the region's coarse cells are kept, so neighbouring regions do not leak in.

    Parameters
    ----------
    views : list of ViewWedges
        The wedges of every view.
    region : Region
        A raster region (from :func:`raster_regions`, with ``cells``).
    coarse_mm : float
        The cell side the region was found at, mm.
    resolution_mm : float
        The fine cell side, mm.

    Returns
    -------
    centre : ndarray (2,)
        Centre of the largest inscribed circle, mm (tie rule in the module docstring).
    radius : float
        Its radius, mm (0 with the region's own centre when no fine cell is left).

    Examples
    --------
    One round pin of radius 0.3 mm at (x, z) = (1, 2) mm in four views a quarter turn apart (exact
    edges on line L, from the tangents), found on 0.05 mm cells and refined on 0.005 mm ones; the
    radius comes out to within a cell:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, rotate_xz
    >>> from pipeline.envelope import LineEdges, raster_regions, refine_raster, view_wedges
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> def line_edges(centres_xz, radius, angle):  # exact line-L edges of round pins in one view
    ...     q = rotate_xz(centres_xz, angle)  # the pins as the fixed camera sees them
    ...     phi = np.arctan2(q[:, 0], q[:, 1] + 121.0)  # direction of each centre from the camera
    ...     half = np.arcsin(radius / np.hypot(q[:, 0], q[:, 1] + 121.0))
    ...     u = 640.0 + cal.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    ...     return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.repeat([-1, 1], len(q)))
    >>> angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    >>> views = [view_wedges(cal, line_edges(np.array([[1.0, 2.0]]), 0.3, a), a) for a in angles]
    >>> (region,) = raster_regions(views, (-1.0, 3.0, 0.0, 4.0), 0.05)
    >>> centre, radius = refine_raster(views, region, 0.05, 0.005)
    >>> np.round(centre, 6), round(radius, 4)
    (array([1., 2.]), 0.2975)
    """
    lo = region.cells.min(axis=0) - 2 * coarse_mm
    hi = region.cells.max(axis=0) + 2 * coarse_mm
    mask, xs, zs = raster_mask(views, (lo[0], hi[0], lo[1], hi[1]), resolution_mm)
    grid = np.stack(np.meshgrid(xs, zs), axis=-1)
    ci = np.floor((grid - lo) / coarse_mm).astype(int)
    own = np.zeros(tuple(np.ceil((hi - lo) / coarse_mm).astype(int) + 1), bool)
    idx = np.floor((region.cells - lo) / coarse_mm).astype(int)
    own[idx[:, 0], idx[:, 1]] = True
    own = cv2.dilate(own.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    ci = np.clip(ci, 0, np.array(own.shape) - 1)
    mask &= own[ci[..., 0], ci[..., 1]]
    if not mask.any():
        return region.centre_xz.copy(), 0.0
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    if count > 2:  # keep the fine component nearest the coarse centroid
        rows, cols = np.nonzero(labels)
        pts = np.column_stack((xs[cols], zs[rows]))
        keep = labels[rows, cols][np.argmin(np.linalg.norm(pts - region.centre_xz, axis=1))]
        mask = labels == keep
    return _distance_peak(mask, xs, zs, resolution_mm)


# --------------------------------------------------------------------------- circle fit


def ray_supports_mm(
    views: list[ViewWedges], wedges: np.ndarray, sections: list[PinSection], rotation_rad: float
) -> np.ndarray:
    """How far each ray of each pin's wedges passes from the pin's axis, by its cross-section, mm.

    A ray bounding the pin (unit normal n into its wedge) is tangent to the section, so it
    passes at the section's support h(-n) from the axis (:meth:`PinSection.support_mm`): a round
    pin's radius for every ray, a rectangle's between its inscribed radius and its
    half-diagonal by the ray's direction against its sides.  The sections are in the component
    frame, which lies in frame R turned by the part's rotation ``rotation_rad`` (the
    :class:`Correction` convention: a direction n in R is ``rotate_xz(n, -rotation_rad)`` in the
    component frame).

    Parameters
    ----------
    views : list of ViewWedges
        The wedges of every view (K views).
    wedges : array_like (P, K) of int
        Wedge of each view per pin (every index valid).
    sections : sequence of PinSection (P,)
        Each pin's cross-section in the component frame.
    rotation_rad : float
        The part's rotation in frame R (a coarse pose's), rad.

    Returns
    -------
    ndarray (P, 2K)
        The support distance of view k's left ray in column 2k, its right ray in 2k + 1, mm.

    Examples
    --------
    A 0.64 mm square pin, sides along x and z, and one wedge 10 px wide right of the principal
    point in two views: at angle 0 its rays are nearly parallel to z and touch the square about
    face on (0.32 mm, a little more by their slopes 0.0075 and 0.0105), at 45 deg corner on (the
    half-diagonal, 0.4525 mm):

    >>> import numpy as np
    >>> from pipeline.camera import Calibration
    >>> from pipeline.envelope import LineEdges, ray_supports_mm, view_wedges
    >>> from pipeline.sections import PinSection
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> edges = LineEdges(np.array([[665.0, 675.0], [480.0, 480.0]]), np.array([-1, 1]))
    >>> views = [view_wedges(cal, edges, a) for a in (0.0, np.pi / 4)]
    >>> np.round(ray_supports_mm(views, np.zeros((1, 2), int), [PinSection.rect(0.64, 0.64)], 0.0), 4)
    array([[0.3224, 0.3233, 0.4525, 0.4525]])
    """
    a, _ = _half_planes(views, wedges)  # a = -n: the direction in which the pin reaches the ray
    in_part = rotate_xz(a, -rotation_rad)
    return np.stack([section.support_mm(d) for section, d in zip(sections, in_part)]).reshape(len(a), -1)


def circle_fit_to_rays(
    views: list[ViewWedges],
    wedges: np.ndarray,
    radii_mm: np.ndarray,
    start_xz: np.ndarray,
    iterations: int = 5,
    reject_sigma: float = 3.0,
    floor_mm: float = 1e-4,
) -> tuple[np.ndarray, np.ndarray]:
    """Robust least-squares circles of known radius tangent to the rays of each pin's wedges.

    Each ray i (unit normal n_i into the wedge, origin o_i) is tangent to the pin when
    n_i . (c - o_i) = r_i with r_i the pin's nominal radius (or, for a pin that is not round, the
    ray's distance from the axis by the pin's section, :func:`ray_supports_mm`): linear in the
    centre c.  Rays of a
    merged silhouette (its outer rays belong to other pins) and faulty edges would drag a plain
    fit, so from ``start_xz`` (the inscribed-circle centre, which only binding rays move) the
    fit keeps the rays whose residual is within ``reject_sigma`` robust standard deviations
    (1.4826 x the median |residual|, at least ``floor_mm``) and refits, ``iterations`` times.

    Parameters
    ----------
    views : list of ViewWedges
        The wedges of every view (K views).
    wedges : array_like (P, K) of int
        Wedge of each view per pin (every index valid).
    radii_mm : array_like (P,) or (P, 2K)
        Known (nominal) radii, mm; or each ray's known distance from the axis (the columns of
        :func:`ray_supports_mm`), mm.
    start_xz : array_like (P, 2)
        Starting centres, mm (the inscribed-circle centres).
    iterations : int, optional
        Reweighted fits.  Default 5.
    reject_sigma : float, optional
        Rays with a residual beyond this many robust standard deviations are rejected.
        Default 3.
    floor_mm : float, optional
        Smallest robust standard deviation, mm.  Default 1e-4.

    Returns
    -------
    centres : ndarray (P, 2)
        Fitted centres, mm (NaN where the kept rays do not determine one).
    radii : ndarray (P,)
        The mean distance from each centre to its kept rays, mm (a measured radius; equals the
        known one when the rays are exact; the mean of the kept rays' known distances for a
        section that is not round).

    Examples
    --------
    One round pin of radius 0.3 mm at (x, z) = (1, 2) mm in four views a quarter turn apart (exact
    edges on line L, from the tangents); from a start 0.02 mm off, the fit lands on the pin:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, rotate_xz
    >>> from pipeline.envelope import LineEdges, circle_fit_to_rays, exact_regions, view_wedges
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> def line_edges(centres_xz, radius, angle):  # exact line-L edges of round pins in one view
    ...     q = rotate_xz(centres_xz, angle)  # the pins as the fixed camera sees them
    ...     phi = np.arctan2(q[:, 0], q[:, 1] + 121.0)  # direction of each centre from the camera
    ...     half = np.arcsin(radius / np.hypot(q[:, 0], q[:, 1] + 121.0))
    ...     u = 640.0 + cal.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    ...     return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.repeat([-1, 1], len(q)))
    >>> angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    >>> views = [view_wedges(cal, line_edges(np.array([[1.0, 2.0]]), 0.3, a), a) for a in angles]
    >>> (region,) = exact_regions(views, (-1.0, 3.0, 0.0, 4.0))
    >>> centres, radii = circle_fit_to_rays(views, region.wedges[None], np.array([0.3]), np.array([[1.02, 1.99]]))
    >>> np.round(centres, 9), np.round(radii, 9)
    (array([[1., 2.]]), array([0.3]))
    """
    a, b = _half_planes(views, wedges)
    n, target = -a, -b + np.asarray(radii_mm, float).reshape(len(b), -1)  # n . c = n . o + r
    c = np.array(start_xz, float).reshape(-1, 2)
    for _ in range(iterations):
        res = np.einsum("phi,pi->ph", n, c) - target
        scale = np.maximum(1.4826 * np.median(np.abs(res), axis=1), floor_mm)
        w = (np.abs(res) <= reject_sigma * scale[:, None]).astype(float)
        nn = np.einsum("ph,phi,phj->pij", w, n, n)
        rhs = np.einsum("ph,phi,ph->pi", w, n, target)
        det = nn[:, 0, 0] * nn[:, 1, 1] - nn[:, 0, 1] * nn[:, 1, 0]
        solvable = np.abs(det) > 1e-12
        inv = np.stack((np.stack((nn[:, 1, 1], -nn[:, 0, 1]), -1), np.stack((-nn[:, 1, 0], nn[:, 0, 0]), -1)), 1)
        c = np.where(
            solvable[:, None], np.einsum("pij,pj->pi", inv, rhs) / np.where(solvable, det, 1.0)[:, None], np.nan
        )
    dist = np.einsum("phi,pi->ph", n, c) + b
    return c, np.sum(w * dist, axis=1) / np.maximum(w.sum(axis=1), 1)


# --------------------------------------------------------------------------- correction


def rigid_fit(nominal_xz: np.ndarray, measured_xz: np.ndarray) -> Correction:
    """Least-squares rigid transform (2-D Procrustes) with measured ~ Rot(rho) nominal + t.

    tan rho = sum (p_z q_x - p_x q_z) / sum p . q over the centred points p (nominal) and q
    (measured); t moves the nominal centroid, turned, onto the measured one.

    Parameters
    ----------
    nominal_xz : array_like (N, 2)
        Nominal pin centres (x, z), mm.
    measured_xz : array_like (N, 2)
        The measured centres of the same pins, mm.

    Returns
    -------
    Correction
        The pose (offset mm, rotation rad), ``pins`` empty.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.envelope import Correction, rigid_fit
    >>> nominal = np.array([[3.0, 8.0], [-3.0, 8.0], [0.0, -5.0]])
    >>> measured = Correction(0.05, -0.03, 0.01).apply(nominal)
    >>> fit = rigid_fit(nominal, measured)
    >>> [round(x, 9) for x in (fit.offset_x_mm, fit.offset_z_mm, fit.rotation_rad)]
    [0.05, -0.03, 0.01]
    """
    p = np.asarray(nominal_xz, float)
    q = np.asarray(measured_xz, float)
    pc, qc = p - p.mean(axis=0), q - q.mean(axis=0)
    # Rot(rho) maps (x, z) to (x c + z s, -x s + z c); maximising sum q . Rot(rho) p gives
    # tan rho = sum (p_z q_x - p_x q_z) / sum p . q
    cos_term = float(np.sum(pc * qc))
    sin_term = float(np.sum(pc[:, 1] * qc[:, 0] - pc[:, 0] * qc[:, 1]))
    rho = float(np.arctan2(sin_term, cos_term))
    t = q.mean(axis=0) - rotate_xz(p.mean(axis=0), rho)
    return Correction(float(t[0]), float(t[1]), rho)


def correction_eq18(nominal_xz: np.ndarray, measured_xz: np.ndarray, usable: np.ndarray) -> Correction | None:
    """Eq. 18: x_bar, z_bar = midpoint of the two usable pins farthest apart in the layout,
    theta = direction of the line through them; returned relative to the layout's same pair
    (offset such that the nominal midpoint maps to the measured one).

    Parameters
    ----------
    nominal_xz : array_like (N, 2)
        Nominal pin centres (x, z), mm.
    measured_xz : ndarray (N, 2)
        Measured centres, mm (rows of unusable pins are not read).
    usable : array_like (N,) of bool
        Pins whose measured centres may be used.

    Returns
    -------
    Correction or None
        The pose, ``pins`` the pair used; None with fewer than two usable pins.

    Examples
    --------
    Of the pins 0 and 2, farthest apart in the layout:

    >>> import numpy as np
    >>> from pipeline.envelope import Correction, correction_eq18
    >>> nominal = np.array([[3.0, 8.0], [-3.0, 8.0], [0.0, -5.0]])
    >>> measured = Correction(0.05, -0.03, 0.01).apply(nominal)
    >>> pose = correction_eq18(nominal, measured, np.array([True, True, True]))
    >>> [round(x, 9) for x in (pose.offset_x_mm, pose.offset_z_mm, pose.rotation_rad)], pose.pins
    ([0.05, -0.03, 0.01], (0, 2))
    >>> print(correction_eq18(nominal, measured, np.array([True, False, False])))
    None
    """
    idx = np.flatnonzero(usable)
    if len(idx) < 2:
        return None
    p = np.asarray(nominal_xz, float)[idx]
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    i, j = np.unravel_index(np.argmax(d), d.shape)
    a, b = idx[i], idx[j]
    c1, c2 = measured_xz[a], measured_xz[b]
    n1, n2 = nominal_xz[a], nominal_xz[b]
    theta = np.arctan2(c1[1] - c2[1], c1[0] - c2[0])  # eq. 18 with atan2
    theta_nominal = np.arctan2(n1[1] - n2[1], n1[0] - n2[0])
    # Rot(rho) turns directions by -rho from +x toward +z
    rho = float(-((theta - theta_nominal + np.pi) % (2 * np.pi) - np.pi))
    t = (c1 + c2) / 2 - rotate_xz((n1 + n2) / 2, rho)
    return Correction(float(t[0]), float(t[1]), rho, (int(a), int(b)))


# --------------------------------------------------------------------------- assignment


def _nearest(points: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.linalg.norm(points[:, None] - targets[None], axis=-1)
    k = np.argmin(d, axis=1)
    return k, d[np.arange(len(points)), k]


def coarse_pose(
    layout: Layout, region_centres: np.ndarray, prior: Correction, search_radius_mm: float, match_tolerance_mm: float
) -> Correction:
    """Pose of the layout that matches the most regions (a vote over translations).

    Every region within ``search_radius_mm`` of a pin's prior position proposes the translation
    that would put that pin on it; the proposal matching most pins to some region within
    ``match_tolerance_mm`` wins (ties: the least squared misfit), then two rigid fits on the
    matched pairs refine it.  Regions' sizes play no part.

    Parameters
    ----------
    layout : Layout
        Nominal pin centres and diameters.
    region_centres : ndarray (R, 2)
        ``centre_xz`` of every region, mm.
    prior : Correction
        The machine's coarse pose of the part.
    search_radius_mm : float
        How far a region may be from a pin's prior position to propose a translation, mm.
    match_tolerance_mm : float
        Largest pin-to-region distance that counts as a match, mm.

    Returns
    -------
    Correction
        The pose; ``prior`` itself when no region is within reach.

    Examples
    --------
    Regions at two pins (moved by the grip) and a ghost between them:

    >>> import numpy as np
    >>> from pipeline.envelope import Correction, Layout, coarse_pose
    >>> layout = Layout(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6))
    >>> regions = np.array([[3.13, 7.94], [0.1, 9.3], [-2.87, 8.0]])
    >>> pose = coarse_pose(layout, regions, Correction(0.0, 0.0, 0.0), 1.5, 0.24)
    >>> [round(x, 4) for x in (pose.offset_x_mm, pose.offset_z_mm, pose.rotation_rad)]
    [0.05, -0.0296, 0.01]
    """
    nominal = layout.centres_xz
    if len(region_centres) == 0:
        return prior
    turned = rotate_xz(nominal, prior.rotation_rad)
    predicted = turned + [prior.offset_x_mm, prior.offset_z_mm]
    d = np.linalg.norm(region_centres[:, None] - predicted[None], axis=-1)  # (R, N)
    r_idx, n_idx = np.nonzero(d <= search_radius_mm)
    if len(r_idx) == 0:
        return prior
    shifts = region_centres[r_idx] - turned[n_idx]  # (C, 2)
    cand = turned[None] + shifts[:, None]  # (C, N, 2)
    # each moved pin's nearest region, searched only within the tolerance (inf beyond it): a tree
    # instead of all C x N x R distances
    bound = np.nextafter(match_tolerance_mm, np.inf)
    dist = cKDTree(region_centres).query(cand.reshape(-1, 2), distance_upper_bound=bound)[0].reshape(cand.shape[:2])
    hits = dist <= match_tolerance_mm
    score = hits.sum(axis=1) - 1e-6 * np.where(hits, dist**2, 0).sum(axis=1) / match_tolerance_mm**2
    best = shifts[np.argmax(score)]
    pose = Correction(float(best[0]), float(best[1]), prior.rotation_rad)
    for _ in range(2):
        k, dist = _nearest(pose.apply(nominal), region_centres)
        use = dist <= match_tolerance_mm
        if use.sum() < 2:
            break
        pose = rigid_fit(nominal[use], region_centres[k[use]])
    return pose


def _distance_to_polygons(points: np.ndarray, polygons: np.ndarray) -> np.ndarray:
    """Euclidean distances (Q,) from points (Q, 2) to padded convex polygons (Q, M, 2) (see
    :func:`_pad`), pair by pair, mm, 0 inside."""
    a = polygons
    ab = np.roll(polygons, -1, axis=1) - a
    ap = points[:, None] - a  # (Q, M, 2)
    length2 = np.sum(ab * ab, axis=-1)
    t = np.clip(np.sum(ap * ab, axis=-1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    edge_d = np.linalg.norm(ap - t[..., None] * ab, axis=-1).min(axis=-1)
    cross = ab[..., 0] * ap[..., 1] - ab[..., 1] * ap[..., 0]
    inside = (cross >= 0).all(axis=-1) | (cross <= 0).all(axis=-1)
    return np.where(inside, 0.0, edge_d)


def _polygon_distances(points: np.ndarray, polygons: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Distances (N, P) from points (N, 2) to padded convex polygons (P, M, 2), mm, exact where a
    point's bounding-box distance to the polygon is within its ``reach`` (N,), inf elsewhere
    (the box distance is a lower bound, so those pairs are farther than ``reach``)."""
    lo, hi = polygons.min(axis=1), polygons.max(axis=1)  # (P, 2)
    gap = np.maximum(np.maximum(lo[None] - points[:, None], points[:, None] - hi[None]), 0.0)  # (N, P, 2)
    i, j = np.nonzero(np.hypot(gap[..., 0], gap[..., 1]) <= reach[:, None] + 1e-9)
    dist = np.full((len(points), len(polygons)), np.inf)
    dist[i, j] = _distance_to_polygons(points[i], polygons[j])
    return dist


def assign_regions(layout: Layout, regions: list[Region], pose: Correction, reach_fraction: float = 0.9):
    """Assign regions to pins from the layout at a pose.

    A pin's candidates are the regions that come within ``reach_fraction`` of its nominal radius
    of its predicted centre.  One candidate claimed by no other pin: ``ok``; one candidate that
    also is the only candidate of another pin: ``merged`` (two pins too close to separate);
    several: ``split``; none: ``missing``.

    Parameters
    ----------
    layout : Layout
        Nominal pin centres and diameters.
    regions : list of Region
        The envelope's regions: all exact (with ``polygon_xz``) or all raster (with ``cells``).
    pose : Correction
        The pose of the layout (from :func:`coarse_pose`).
    reach_fraction : float, optional
        Share of a pin's nominal radius within which a region is a candidate.  Default 0.9.

    Returns
    -------
    status : ndarray (N,) of str
        ``ok``, ``merged``, ``split`` or ``missing`` per pin.
    region_of_pin : ndarray (N,) of int
        Index into ``regions``, -1 unless ok.

    Examples
    --------
    Small square regions at both pins and a ghost; then one region spanning both pins:

    >>> import numpy as np
    >>> from pipeline.envelope import Correction, Layout, Region, assign_regions
    >>> layout = Layout(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6))
    >>> square = 0.25 * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    >>> centres = np.array([[3.13, 7.94], [0.1, 9.3], [-2.87, 8.0]])
    >>> regions = [Region(c, np.zeros(4, int), polygon_xz=c + square) for c in centres]
    >>> status, region_of_pin = assign_regions(layout, regions, Correction(0.05, -0.03, 0.01))
    >>> status.tolist(), region_of_pin
    (['ok', 'ok'], array([0, 2]))
    >>> status, _ = assign_regions(layout, regions[:2], Correction(0.05, -0.03, 0.01))
    >>> status.tolist()
    ['ok', 'missing']
    >>> across = np.array([[-3.2, 7.8], [3.2, 7.8], [3.2, 8.2], [-3.2, 8.2]])
    >>> band = Region(np.array([0.0, 8.0]), np.zeros(4, int), polygon_xz=across)
    >>> assign_regions(layout, [band], Correction(0.0, 0.0, 0.0))[0].tolist()
    ['merged', 'merged']
    """
    predicted = pose.apply(layout.centres_xz)
    reach = reach_fraction * np.asarray(layout.diameters, float) / 2
    if not regions:
        dist = np.full((len(predicted), 0), np.inf)
    elif regions[0].polygon_xz is not None:
        dist = _polygon_distances(predicted, _pad([r.polygon_xz for r in regions])[0], reach)
    else:
        dist = np.array([[np.min(np.linalg.norm(r.cells - p, axis=1)) for r in regions] for p in predicted])
    cands = [list(np.flatnonzero(row <= rho)) for row, rho in zip(dist, reach)]
    claims = np.bincount([c[0] for c in cands if len(c) == 1], minlength=len(regions))
    status = np.empty(len(predicted), dtype=object)
    region_of_pin = np.full(len(predicted), -1)
    for j, near in enumerate(cands):
        if not near:
            status[j] = PIN_MISSING
        elif len(near) > 1:
            status[j] = PIN_SPLIT
        elif claims[near[0]] > 1:
            status[j] = PIN_MERGED
        else:
            status[j], region_of_pin[j] = PIN_OK, near[0]
    return status.astype(str), region_of_pin


# --------------------------------------------------------------------------- the stage


def search_box(layout: Layout, prior: Correction, margin_mm: float) -> tuple[float, float, float, float]:
    """Box around the layout at the prior pose, grown by ``margin_mm`` (the coarse-grip bound
    plus a pin radius).

    Parameters
    ----------
    layout : Layout
        Nominal pin centres and diameters.
    prior : Correction
        The machine's coarse pose of the part.
    margin_mm : float
        The coarse-grip bound, mm; the largest pin radius is added to it.

    Returns
    -------
    tuple of float
        (x_min, x_max, z_min, z_max), mm.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.envelope import Correction, Layout, search_box
    >>> layout = Layout(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6))
    >>> [round(float(x), 3) for x in search_box(layout, Correction(0.0, 0.0, 0.0), 1.5)]
    [-4.8, 4.8, 6.2, 9.8]
    """
    p = prior.apply(layout.centres_xz)
    r = float(np.max(layout.diameters)) / 2 + margin_mm
    return (p[:, 0].min() - r, p[:, 0].max() + r, p[:, 1].min() - r, p[:, 1].max() + r)


def estimate_envelope(
    calibration: Calibration,
    edges_per_view: list[LineEdges],
    view_angles_rad,
    layout: Layout,
    *,
    method: str = "exact",
    resolution_mm: float = 0.002,
    coarse_resolution_mm: float = 0.02,
    prior: Correction = Correction(0.0, 0.0, 0.0),
    grip_bound_mm: float = 1.5,
    match_tolerance_mm: float | None = None,
) -> EnvelopeResult:
    """Pin centres of a part from its edges on line L at several views (paper 001, sec. 3-4).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    edges_per_view : list of LineEdges (K,)
        The edges on line L of each view.
    view_angles_rad : array_like (K,)
        Shaft angle of each view from the first (commanded or fitted), rad.
    layout : Layout
        Nominal pin centres and diameters (and, optionally, cross-sections: the known-radius
        fit then takes each ray's distance from the pin's section, :func:`ray_supports_mm`, with
        the part turned by the coarse pose's rotation).
    method : str, optional
        ``exact`` (polygons and LP; default) or ``raster`` (virtual imaging plane).
    resolution_mm : float, optional
        Raster cell size, mm (``raster`` only).  Default 0.002.
    coarse_resolution_mm : float, optional
        Cell size of the raster's region-finding pass, mm.  Default 0.02.
    prior : Correction, optional
        The machine's coarse pose of the part (default: nominal, on the axis).
    grip_bound_mm : float, optional
        How far the part may be from the prior (search box margin and vote radius), mm.
        Default 1.5.
    match_tolerance_mm : float, optional
        Region-to-pin distance accepted by the pose vote, mm (default: 0.4 of the smallest pin
        diameter, less than the gap a ghost keeps from the pin it borders).

    Returns
    -------
    EnvelopeResult
        Centres in frame R at the first view's pose, mm.

    Raises
    ------
    ValueError
        If ``method`` is unknown or the number of views of edges and of view angles differ.

    Examples
    --------
    Two pins of 0.6 mm at (x, z) = (+-3, 8) mm, the part gripped 0.05 mm off in x, -0.03 mm in z and
    turned by 0.01 rad; exact edges on line L (the row v = 480 of an untilted camera) in six views:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, rotate_xz
    >>> from pipeline.envelope import Correction, Layout, LineEdges, estimate_envelope
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> def line_edges(centres_xz, radius, angle):  # exact line-L edges of round pins in one view
    ...     q = rotate_xz(centres_xz, angle)  # the pins as the fixed camera sees them
    ...     phi = np.arctan2(q[:, 0], q[:, 1] + 121.0)  # direction of each centre from the camera
    ...     half = np.arcsin(radius / np.hypot(q[:, 0], q[:, 1] + 121.0))
    ...     u = 640.0 + cal.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    ...     return LineEdges(np.stack((u, np.full(u.size, 480.0))), np.repeat([-1, 1], len(q)))
    >>> layout = Layout(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6))
    >>> true_xz = Correction(0.05, -0.03, 0.01).apply(layout.centres_xz)
    >>> angles = np.deg2rad([0.0, 40.0, 130.0, 180.0, 220.0, 310.0])
    >>> edges = [line_edges(true_xz, 0.3, a) for a in angles]
    >>> result = estimate_envelope(cal, edges, angles, layout)
    >>> result.status.tolist(), np.allclose(result.centres_xz, true_xz, atol=1e-9)
    (['ok', 'ok'], True)
    >>> rigid = result.correction_rigid
    >>> [round(x, 6) for x in (rigid.offset_x_mm, rigid.offset_z_mm, rigid.rotation_rad)], rigid.pins
    ([0.05, -0.03, 0.01], (0, 1))

    The raster envelope finds the centres to about a cell (2 um) and the circle fit exactly:

    >>> raster = estimate_envelope(cal, edges, angles, layout, method="raster")
    >>> bool(np.abs(raster.centres_xz - true_xz).max() < 0.002), np.allclose(raster.fit_centres_xz, true_xz)
    (True, True)
    """
    if method not in ("exact", "raster"):
        raise ValueError(f"unknown envelope method '{method}' (choose exact or raster)")
    angles = np.asarray(view_angles_rad, float)
    if len(angles) != len(edges_per_view):
        raise ValueError(f"{len(edges_per_view)} views of edges but {len(angles)} view angles")
    tol = 0.4 * float(np.min(layout.diameters)) if match_tolerance_mm is None else match_tolerance_mm
    views = [view_wedges(calibration, e, a) for e, a in zip(edges_per_view, angles)]
    box = search_box(layout, prior, grip_bound_mm)
    if method == "exact":
        regions = exact_regions(views, box)
    else:
        regions = raster_regions(views, box, coarse_resolution_mm)
    centres = np.array([r.centre_xz for r in regions]).reshape(-1, 2)
    pose = coarse_pose(layout, centres, prior, grip_bound_mm, tol)
    status, region_of_pin = assign_regions(layout, regions, pose)
    n = len(layout.centres_xz)
    out_c, out_r = np.full((n, 2), np.nan), np.full(n, np.nan)
    fit_c, fit_r = np.full((n, 2), np.nan), np.full(n, np.nan)
    ok = np.flatnonzero(region_of_pin >= 0)
    if method == "exact":
        c, r = chebyshev_centres(views, [regions[region_of_pin[j]] for j in ok])
        out_c[ok], out_r[ok] = c, r
    else:
        for j in ok:
            out_c[j], out_r[j] = refine_raster(views, regions[region_of_pin[j]], coarse_resolution_mm, resolution_mm)
    if len(ok):
        # the raster centroid of a non-convex component may sit outside it: take the wedges at the centre
        wedges = (
            np.array([regions[region_of_pin[j]].wedges for j in ok])
            if method == "exact"
            else np.array([v.wedge_of(out_c[ok]) for v in views]).T
        )
        inside = (wedges >= 0).all(axis=1)
        sel = ok[inside]
        if layout.sections is None:
            known = np.asarray(layout.diameters, float)[sel] / 2
        else:  # each ray's distance by the pin's section, turned with the part by the coarse pose
            known = ray_supports_mm(views, wedges[inside], [layout.sections[j] for j in sel], pose.rotation_rad)
        fit_c[sel], fit_r[sel] = circle_fit_to_rays(views, wedges[inside], known, out_c[sel])
    usable = status == PIN_OK
    rigid = rigid_fit(layout.centres_xz[usable], out_c[usable]) if usable.sum() >= 2 else None
    if rigid is not None:
        rigid = Correction(
            rigid.offset_x_mm, rigid.offset_z_mm, rigid.rotation_rad, tuple(int(i) for i in np.flatnonzero(usable))
        )
    return EnvelopeResult(
        out_c,
        out_r,
        fit_c,
        fit_r,
        status,
        region_of_pin,
        regions,
        pose,
        correction_eq18(layout.centres_xz, out_c, usable),
        rigid,
        method,
    )
