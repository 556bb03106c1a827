"""Pin-tip features and line-L edges of one backlit view.

Per view (a normalised image, background about 1, pin about 0, see :func:`pipeline.edges.normalise`):

1. *Silhouettes*: connected components of the pixels below the half level, searched on every
   ``search_step_rows``-th row of the band from line L to below the predicted tips (pins are
   vertical, so a sparse set of rows keeps each silhouette connected and its column span exact);
   each component's lowest row is then refined to the pixel on its centre column.  The band holds
   the pins only, so each component is one pin, or several pins whose silhouettes touch or
   overlap.
2. *Assignment*: the nominal layout at the commanded angle (no grip error) predicts every tip's
   image; the grip shifts them all by nearly the same amount, so the common shift is the one of
   all found-minus-predicted candidates that matches most pins, and the pins are then assigned to
   components with the Hungarian method (:func:`scipy.optimize.linear_sum_assignment`) on the
   shifted predictions, gated at a pin's image width.  A pin without a component is *hidden*; a
   component that holds two or more pins -- the one assigned to it and every pin without a
   component of its own whose shifted prediction overlaps its columns -- is *merged*, and all of
   those pins are withheld (``valid`` False), never averaged.  A pin assigned to a component of
   its own is never counted in a neighbour's: two components do not touch, while the nominal
   prediction can be a few px off against the common shift (the grip's rotation and offset move
   the pins differently) and reach into the neighbour's columns.
3. *Tip feature* of every assigned pin: u from the silhouette's mid-line over a band of rows just
   above the tip (each row's left and right sub-pixel edges; the direction to the pin centre
   bisects the two tangent directions, so u_c = cx + f tan((atan a_L + atan a_R) / 2)).  The
   edges' windows stay inside the row's *clear columns*, those no silhouette beside the pin's
   reaches in that row (up to the column before a neighbour's partly covered one; a neighbour
   whose tip ends higher bounds only the rows down to its tip): a pin whose neighbour is closer
   than the default window allows is measured with the largest half window that fits (at least
   1 px; the area operator is exact for any window whose ends lie on the plateaus), so
   silhouettes 3-5 px apart are measured, not dropped, and never with the neighbour's samples (a
   1 px half window needs two clear columns between the partly covered ones: a gap of 2-3 px,
   by the sub-pixel phase).
   v from the bottom edge measured on the columns at the mid-line, corrected for the pin radius:
   the lowest silhouette point is the near rim of the end face, at depth z - rho instead of z, so
   it images at f |y| / (z - rho) from the principal row and the centre, at f |y| / z, is
   f |y| rho / (z (z - rho)) px higher (about f |y| rho / z^2 for rho << z; f in px, |y| the
   tip's distance from plane A).  rho is the pin's radius, or, given the end faces
   (:attr:`PartModel.end_faces`), the end face's boundary distance toward the camera
   (:meth:`PartModel.rim_distances_mm`: a chamfered tip's face is smaller than the pin, a
   square's reaches farther corner on).
4. *Edges on line L* (the image of plane A, the plane through the optical centre perpendicular to
   the calibrated axis; paper 001, eq. 9-11): every silhouette edge crossing it, each the
   mean of its crossings of the image rows a few rows either side of L, carried to L along the
   image direction of the axis (a pin's side is a straight line there).

Coordinates are sensor pixels, continuous (pixel i covers [i, i + 1)); an image that is a crop
passes its window origin.  The features are found in the image as it is and returned as ideal
(pinhole) points of the calibration: with lens distortion the tips are undistorted
(:func:`pipeline.camera.undistort_points`) and the line-L edges undistorted and carried back onto
L (:func:`pipeline.camera.undistort_line_L`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from .camera import (
    Calibration,
    project,
    rotate_about_axis,
    rotate_xz,
    to_camera,
    undistort_line_L,
    undistort_points,
)
from .edges import EdgeOptions, profile_edges, sample_line
from .sections import PinSection

__all__ = [
    "PartModel",
    "FeatureOptions",
    "ViewFeatures",
    "NominalView",
    "line_L",
    "axis_lean",
    "edges_on_line_L",
    "rows_of_interest",
    "extract_view",
]


@dataclass(frozen=True)
class PartModel:
    """The nominal part as the pipeline knows it.

    Parameters
    ----------
    layout_xz_mm : ndarray (N, 2)
        Pin positions (x, z) in the part frame, mm (frame R with no grip error).
    diameters_mm : ndarray (N,)
        Pin diameters, mm.
    tip_y_mm : float
        Height of the pin tips in frame R (negative: below plane A), mm.
    names : tuple of str (N,)
        Pin names, for messages.
    end_faces : tuple of PinSection (N,), optional
        Each tip's flat end face in the part frame (:class:`pipeline.sections.PinSection`; a
        chamfered tip's: the section shrunk by the chamfer's leg), for the tip-height correction
        (:meth:`rim_distances_mm`).  Default None: round, of ``diameters_mm``.

    Attributes
    ----------
    n_pins : int
        N, the number of pins (of names).

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.features import PartModel
    >>> model = PartModel(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6), -5.0, ("P1", "P2"))
    >>> model.n_pins
    2
    >>> model.nominal_tips_mm()
    array([[ 3., -5.,  8.],
           [-3., -5.,  8.]])
    """

    layout_xz_mm: np.ndarray
    diameters_mm: np.ndarray
    tip_y_mm: float
    names: tuple[str, ...]
    end_faces: tuple[PinSection, ...] | None = None

    @property
    def n_pins(self) -> int:
        """N, the number of pins."""
        return len(self.names)

    def nominal_tips_mm(self) -> np.ndarray:
        """(N, 3) nominal tips (x, tip_y_mm, z) in frame R, mm."""
        xz = np.asarray(self.layout_xz_mm, float)
        return np.stack((xz[:, 0], np.full(len(xz), self.tip_y_mm), xz[:, 1]), axis=1)

    def rim_distances_mm(self, calibration: Calibration, commanded_rad: float) -> np.ndarray:
        """(N,) how far each end face's boundary is from the pin's axis toward the camera, mm.

        The lowest silhouette point of a flat end face below plane A is its boundary's point
        nearest the optical centre (0, 0, -Lz) (images lower the nearer it is), found along the
        horizontal line of sight from the optical centre to the end face's centre, nominal part
        at the commanded angle: the radius for a round face
        (:meth:`pipeline.sections.PinSection.radial_mm` of the line of sight in the part frame
        otherwise).

        Parameters
        ----------
        calibration : Calibration
            The calibrated camera and axis (its Lz).
        commanded_rad : float
            The view's shaft angle from the first view, rad.

        Returns
        -------
        ndarray (N,)
            Distances, mm; ``diameters_mm / 2`` without ``end_faces``.

        Examples
        --------
        A 0.44 mm square end face at x = 0 seen face on at angle 0 (0.22 mm) and an eighth of a
        turn later about corner on (the line of sight leans 2.6 deg from the diagonal: short of
        the half-diagonal 0.3111 mm), and the round model:

        >>> import numpy as np
        >>> from pipeline.camera import Calibration
        >>> from pipeline.features import PartModel
        >>> from pipeline.sections import PinSection
        >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
        >>> model = PartModel(np.array([[0.0, 8.0]]), np.array([0.64]), -5.0, ("S",), (PinSection.rect(0.44, 0.44),))
        >>> np.round([model.rim_distances_mm(cal, 0.0)[0], model.rim_distances_mm(cal, np.pi / 4)[0]], 4)
        array([0.22  , 0.2981])
        >>> PartModel(np.array([[0.0, 8.0]]), np.array([0.64]), -5.0, ("S",)).rim_distances_mm(cal, 0.0)
        array([0.32])
        """
        if self.end_faces is None:
            return np.asarray(self.diameters_mm, float) / 2
        at_view = rotate_xz(np.asarray(self.layout_xz_mm, float), commanded_rad)  # as the fixed camera sees it
        sight = rotate_xz(at_view + [0.0, calibration.axis_distance_mm], -commanded_rad)  # in the part frame
        sight /= np.linalg.norm(sight, axis=1, keepdims=True)
        return np.array([face.radial_mm(d) for face, d in zip(self.end_faces, sight)])


@dataclass(frozen=True)
class FeatureOptions:
    """Options of the feature extraction.

    Parameters
    ----------
    edge : EdgeOptions, optional
        Operator and window of the sub-pixel edges.
    band_rows : int, optional
        Rows of the mid-line band just above the tip, px.  Default 12.
    band_gap_rows : int, optional
        Rows left out between the band and the tip's lowest row (the end face's rim), px.
        Default 3.
    bottom_columns : int, optional
        Columns either side of the mid-line whose bottom edges are averaged, px.  Default 1.
    min_area_px : int, optional
        Smaller dark components are dirt or noise, not pins, px^2.  Default 20.
    search_step_rows : int, optional
        Row spacing of the component search, px (1: every row).  Default 8.
    line_band_rows : int, optional
        Image rows either side of line L whose edges are averaged, px (0: L only).  Default 4.

    Raises
    ------
    ValueError
        If ``search_step_rows`` is below 1 or ``line_band_rows`` is negative.

    Examples
    --------
    >>> from pipeline.features import FeatureOptions
    >>> FeatureOptions(search_step_rows=1).edge.operator
    'area'
    >>> FeatureOptions(search_step_rows=0)
    Traceback (most recent call last):
        ...
    ValueError: search_step_rows must be >= 1 and line_band_rows >= 0
    """

    edge: EdgeOptions = EdgeOptions()
    band_rows: int = 12
    band_gap_rows: int = 3
    bottom_columns: int = 1
    min_area_px: int = 20
    search_step_rows: int = 8
    line_band_rows: int = 4

    def __post_init__(self) -> None:
        if self.search_step_rows < 1 or self.line_band_rows < 0:
            raise ValueError("search_step_rows must be >= 1 and line_band_rows >= 0")


@dataclass(frozen=True)
class ViewFeatures:
    """Features of one view, as :func:`extract_view` returns them.

    Parameters
    ----------
    tips_uv : ndarray (N, 2)
        Tip-centre image (u, v) of each nominal pin, px, sensor coordinates; NaN where not
        measured.
    valid : ndarray (N,) of bool
        The observation may enter the pose fit.
    hidden : ndarray (N,) of bool
        No silhouette was assigned to the pin.
    merged : ndarray (N,) of bool
        The pin's silhouette touches or overlaps another pin's (withheld).
    edges_L_uv : ndarray (2, n)
        Edge points on line L, u then v, px.
    edges_L_polarity : ndarray (n,) of int
        -1 bright to dark going along L (left edge), +1 dark to bright.
    shift_px : ndarray (2,)
        Common image shift (du, dv) of the found tips from the nominal prediction, px (NaN when
        no silhouette was found).

    Examples
    --------
    A view in which no pin shows: every pin is hidden, none valid.

    >>> import numpy as np
    >>> from pipeline.camera import Calibration
    >>> from pipeline.features import PartModel, extract_view
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> model = PartModel(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6), -5.0, ("P1", "P2"))
    >>> features = extract_view(np.ones((160, 200)), cal, model, 0.0, origin_px=(540, 470))
    >>> features.hidden, features.valid, features.edges_L_uv.shape
    (array([ True,  True]), array([False, False]), (2, 0))
    """

    tips_uv: np.ndarray
    valid: np.ndarray
    hidden: np.ndarray
    merged: np.ndarray
    edges_L_uv: np.ndarray
    edges_L_polarity: np.ndarray
    shift_px: np.ndarray


def line_L(calibration: Calibration) -> tuple[float, float]:
    """Line L as v = v0 + slope (u - cx), px: the image of plane A.

    Plane A has normal n = T (0, 1, 0) in the camera frame and holds the optical centre, so an
    image point (a, b) = ((u - cx) / f, -(v - cy) / f) is on it where n0 a + n1 b + n2 = 0.

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.

    Returns
    -------
    v0 : float
        v of L at u = cx, px.
    slope : float
        dv / du (dimensionless).

    Examples
    --------
    Without tilt, L is the principal row; tipping the axis toward the camera moves it down:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration
    >>> from pipeline.features import line_L
    >>> [round(float(x), 6) for x in line_L(Calibration(16.0, 0.0048, (640.0, 480.0), 121.0))]
    [480.0, 0.0]
    >>> tilted = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (np.deg2rad(0.4), np.deg2rad(-0.3)))
    >>> [round(float(x), 6) for x in line_L(tilted)]
    [503.271435, 0.005236]
    """
    n = calibration.rotation[:, 1]
    cy = calibration.principal_point_px[1]
    return cy + calibration.focal_length_px * n[2] / n[1], n[0] / n[1]


def axis_lean(calibration: Calibration, uv_px: np.ndarray) -> np.ndarray:
    """du/dv of the image of a line parallel to the calibrated axis through each sensor point.

    With d = T (0, 1, 0) the axis in the camera frame, a point X + s d images at
    du/ds = (f d0 - (u - cx) d2) / z and dv/ds = -(f d1 + (v - cy) d2) / z, so the image direction
    does not depend on the depth z (every parallel line meets the axis's vanishing point).

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    uv_px : array_like (..., 2)
        Sensor points (u, v), px.

    Returns
    -------
    ndarray (...)
        du/dv, dimensionless (0 for an untilted axis).

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.camera import Calibration
    >>> from pipeline.features import axis_lean
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> axis_lean(cal, [[100.0, 900.0]]) + 0.0
    array([0.])
    >>> tilted = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (np.deg2rad(0.4), np.deg2rad(-0.3)))
    >>> np.round(axis_lean(tilted, [[640.0, 480.0], [100.0, 900.0]]), 6)
    array([-0.005236, -0.006362])
    """
    uv = np.asarray(uv_px, float)
    return _lean(calibration, uv[..., 0], uv[..., 1])


def _lean(calibration: Calibration, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`axis_lean` of the points (u, v), px, given as two arrays."""
    d = calibration.rotation[:, 1]
    f = calibration.focal_length_px
    cx, cy = calibration.principal_point_px
    return (f * d[0] - (u - cx) * d[2]) / (-f * d[1] - (v - cy) * d[2])


def edges_on_line_L(
    normalised: np.ndarray,
    calibration: Calibration,
    origin_px=(0, 0),
    options: EdgeOptions = EdgeOptions(),
    band_rows: int = 4,
    match_px: float = 1.5,
):
    """Every silhouette edge crossing line L, averaged over the image rows of a band around L.

    Each edge is found on L itself (bilinear samples along L).  With ``band_rows`` > 0 it is then
    re-measured on the image rows whose centres lie within band_rows + 1/2 of L at the edge (those
    inside the image; rows, not lines parallel to L, so that the samples' noise is independent):
    a pin's side is straight, along the image of the axis (:func:`axis_lean`), so each row's
    crossing is carried along that direction to L, and the edge is the mean of the carried row
    crossings of its polarity within ``match_px`` of it.  This cuts an edge's noise by about
    sqrt(2 band_rows + 1) against one row.

    Parameters
    ----------
    normalised : array_like (H, W)
        Normalised image (a crop at ``origin_px`` of the sensor), background about 1, pin about 0.
    calibration : Calibration
        The calibrated camera and axis.
    origin_px : tuple of int, optional
        (x0, y0), sensor pixel of the image's pixel (0, 0).  Default (0, 0).
    options : EdgeOptions, optional
        Operator and window of the sub-pixel edges.
    band_rows : int, optional
        Rows either side of L, px (0: the samples along L only).  Default 4.
    match_px : float, optional
        Largest u difference on L between an edge and a carried row crossing, px.  Default 1.5.

    Returns
    -------
    points : ndarray (2, n)
        u then v in sensor px, on L, in the order of the edges along L.
    polarity : ndarray (n,) of int
        -1 where the image goes from bright to dark along increasing u, +1 dark to bright.

    Raises
    ------
    ValueError
        If line L does not cross the image from its left to its right border.

    Examples
    --------
    Two pins of 0.6 mm at (x, z) = (+-3, 8) mm, imaged as area-covered silhouettes in a crop of
    the sensor; their four sides on L (here the row v = 480):

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, project
    >>> from pipeline.features import PartModel, edges_on_line_L
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> model = PartModel(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6), -5.0, ("P1", "P2"))
    >>> tips_uv = project(cal, model.nominal_tips_mm())  # the view at angle 0
    >>> half = cal.focal_length_px * 0.3 / 129.0  # half a pin's image width at depth 129 mm, px
    >>> bottom = tips_uv[:, 1] + cal.focal_length_px * 5.0 * 0.3 / (129.0 * 128.7)  # the near rim
    >>> origin = (540, 470)  # a 200 x 160 px crop of the sensor
    >>> u, v = origin[0] + np.arange(200.0), origin[1] + np.arange(160.0)
    >>> cover = [np.outer(np.clip(b - v, 0, 1), np.clip(np.minimum(c + half, u + 1) - np.maximum(c - half, u), 0, 1))
    ...          for c, b in zip(tips_uv[:, 0], bottom)]  # the share of each pixel a pin covers
    >>> image = 1.0 - np.maximum(*cover)
    >>> points, polarity = edges_on_line_L(image, cal, origin)
    >>> np.round(points, 3)
    array([[554.729, 570.233, 709.767, 725.271],
           [480.   , 480.   , 480.   , 480.   ]])
    >>> polarity
    array([-1,  1, -1,  1])
    >>> np.allclose(points[0], np.sort(np.r_[tips_uv[:, 0] - half, tips_uv[:, 0] + half]), atol=1e-6)
    True
    >>> edges_on_line_L(image, cal, (540, 500))
    Traceback (most recent call last):
        ...
    ValueError: line L (v = 480.0 px at u = cx) is not inside the image rows 500..660
    """
    x0, y0 = origin_px
    h, w = normalised.shape
    v0, slope = line_L(calibration)
    cx = calibration.principal_point_px[0]
    # start and end on the crop's left and right borders: along a row the samples are pixel centres
    start = np.array([0.0, v0 + slope * (x0 - cx) - y0])
    end = np.array([float(w), v0 + slope * (x0 + w - cx) - y0])
    if not (0 <= start[1] <= h and 0 <= end[1] <= h):
        raise ValueError(f"line L (v = {v0:.1f} px at u = cx) is not inside the image rows {y0}..{y0 + h}")
    profile, _ = sample_line(normalised, start, end, step_px=(w / max(int(w), 2)))
    v_top, v_bottom = sorted((start[1], end[1]))
    rows = np.arange(max(int(np.floor(v_top - band_rows - 0.5)), 0), min(int(np.ceil(v_bottom + band_rows + 0.5)), h))
    if band_rows > 0 and profile.size == w:
        # L's samples and the band's rows as one stack (each profile's edges are its own): one
        # call's fixed cost instead of two
        both = profile_edges(np.vstack((profile, normalised[rows])), options)
        on_l, found = both.of_profiles(0, 1), both.of_profiles(1, len(rows) + 1)
    else:
        on_l = profile_edges(profile[None, :], options)
        found = profile_edges(normalised[rows], options) if band_rows > 0 else None
    length = float(np.hypot(*(end - start)))
    t = on_l.position_px * (length / profile.size)
    direction = (end - start) / length
    u_l = start[0] + direction[0] * t + x0
    if band_rows > 0 and u_l.size:
        u = found.position_px + x0
        v = rows[found.profile] + 0.5 + y0
        lean = _lean(calibration, u, v)
        off_l = v - (v0 + slope * (u - cx))  # rows below L at the crossing
        u_carried = u - lean * off_l / (1.0 - slope * lean)  # along the axis's image to L
        member = (
            (np.abs(u_carried[None, :] - u_l[:, None]) < match_px)
            & (found.polarity[None, :] == on_l.polarity[:, None])
            & (np.abs(off_l) <= band_rows + 0.5)[None, :]
        )
        count = member.sum(axis=1)
        u_l = np.where(count > 0, (member * u_carried[None, :]).sum(axis=1) / np.maximum(count, 1), u_l)
    uv = np.empty((u_l.size, 2))  # as np.stack lays it out, without its overhead
    uv[:, 0], uv[:, 1] = u_l, v0 + slope * (u_l - cx)
    return undistort_line_L(calibration, uv).T, on_l.polarity


def _components(normalised: np.ndarray, r_lo: int, r_hi: int, step: int, level: float, min_area_px: int):
    """Dark 8-connected components on every ``step``-th row of rows [r_lo, r_hi).

    Each component is the region inside one outer border (:func:`cv2.findContours`, several times
    faster than labelling every pixel); its area is the count of dark sampled pixels in its
    bounding box (an integral image), times ``step``.  A component on one searched row only is a
    speck, not a pin (pins reach from line L to far below it).

    Returns (M, 3) int: column span [u_lo, u_hi) and lowest dark row, refined to the pixel on the
    component's centre column (image rows).
    """
    dark = (normalised[r_lo:r_hi:step] < level).astype(np.uint8)
    borders, _ = cv2.findContours(dark, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    box = np.array([cv2.boundingRect(b) for b in borders], np.int64).reshape(-1, 4)  # x, y, w, h
    summed = cv2.integral(dark)
    x, y, x1, y1 = box[:, 0], box[:, 1], box[:, 0] + box[:, 2], box[:, 1] + box[:, 3]
    area = summed[y1, x1] - summed[y, x1] - summed[y1, x] + summed[y, x]
    s = box[(area * step >= min_area_px) & (box[:, 3] >= min(2, len(dark)))]  # pins span many searched rows
    u_lo = s[:, 0]
    u_hi = u_lo + s[:, 2]
    sparse_bottom = r_lo + step * (s[:, 1] + s[:, 3] - 1)
    # the rows below the last sampled dark row, down to the next sampled (bright) row
    below = np.minimum(sparse_bottom[:, None] + np.arange(step), r_hi - 1)
    still_dark = normalised[below, ((u_lo + u_hi) // 2)[:, None]] < level
    still_dark[:, 0] = True
    extra = np.cumprod(still_dark, axis=1).sum(axis=1) - 1  # the dark run's length, less one
    out = np.empty((len(s), 3), np.int64)  # as np.stack lays it out, without its overhead
    out[:, 0], out[:, 1], out[:, 2] = u_lo, u_hi, below[np.arange(len(s)), extra]
    return out[u_lo.argsort(kind="stable")]  # components left to right


def _common_shift(found_uv: np.ndarray, predicted_uv: np.ndarray, gate_px: float) -> np.ndarray:
    """The shift of all found-minus-predicted candidates that brings the most pins within the gate
    (ties: smallest summed distance), refined as the median over the matched pairs.

    Candidate c shifts the predictions by cand[c] = found[i] - predicted[j], so found tip m lies
    cand[k] - cand[c] (k = (m, n)) from shifted prediction n: each candidate's nearest distance
    per found tip is the smallest over the candidates k whose u lies within the gate of cand[c]'s
    (the pairs beyond count for no candidate's score), taken from the u-sorted candidates."""
    diff = found_uv[:, None, :] - predicted_uv[None, :, :]  # (M, N, 2)
    n_found, n_pred = diff.shape[:2]
    cand = diff.reshape(-1, 2)  # (C, 2), C = M N
    n_cand = len(cand)
    u, v = cand[:, 0].copy(), cand[:, 1].copy()  # contiguous: their takes are several times faster
    order = np.argsort(u, kind="stable")
    u_sorted = u[order]
    reach = gate_px * (1 + 1e-6) + 1e-9  # a margin over the gate for the rounding of the u differences
    lo = np.searchsorted(u_sorted, u - reach, "left")
    count = np.searchsorted(u_sorted, u + reach, "right") - lo
    c = np.repeat(np.arange(n_cand), count)
    k = order[np.arange(c.size) - np.repeat(np.cumsum(count) - count - lo, count)]
    dx = u[k] - np.repeat(u, count)
    dy = v[k] - np.repeat(v, count)
    # the smallest squared distance per (candidate, found tip); the root is monotonic
    key = c * n_found + k // n_pred
    # in the smallest unsigned type that holds the keys: a stable sort of 16-bit keys is a radix
    # sort, several times faster, and any stable sort gives the same order
    by_key = np.argsort(key.astype(np.min_scalar_type(n_cand * n_found)), kind="stable")
    key, squared = key[by_key], (dx * dx + dy * dy)[by_key]
    starts = np.empty(key.size, bool)
    starts[0] = True
    np.not_equal(key[1:], key[:-1], out=starts[1:])
    first = starts.nonzero()[0]
    nearest2 = np.full(n_cand * n_found, np.inf)
    nearest2[key[first]] = np.minimum.reduceat(squared, first)
    nearest = np.sqrt(nearest2.reshape(n_cand, n_found))
    within = nearest < gate_px
    n_within = within.sum(axis=1)
    score = n_within - np.where(within, nearest, 0).sum(axis=1) / (gate_px * (n_within + 1))
    best = cand[int(np.argmax(score))]
    e = diff - best
    d_best = np.sqrt(e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1])  # the norm over the last axis, bitwise
    rows, cols = linear_sum_assignment(d_best)
    ok = d_best[rows, cols] < gate_px
    if ok.any():  # the median of the matched pairs' shifts (the mean of the middle two for an even count)
        pairs = np.sort(diff[rows[ok], cols[ok]], axis=0)
        mid = len(pairs) // 2
        best = pairs[mid] if len(pairs) % 2 else (pairs[mid - 1] + pairs[mid]) / 2
    return best


def _outermost(found, n_profiles, offset):
    """Per profile the leftmost falling and the rightmost rising edge, plus ``offset`` (NaN if none)."""
    falling = found.polarity < 0
    right = np.full(n_profiles, np.nan)
    np.fmax.at(right, found.profile[~falling], found.position_px[~falling] + offset[found.profile[~falling]])
    left_rev = np.full(n_profiles, np.nan)
    np.fmax.at(left_rev, found.profile[falling], -(found.position_px[falling] + offset[found.profile[falling]]))
    return -left_rev, right


def rows_of_interest(
    calibration: Calibration,
    model: PartModel,
    commanded_rad: float,
    window_px,
    options: FeatureOptions | None = None,
    nominal: NominalView | None = None,
) -> tuple[int, int]:
    """Sensor rows [v0, v1) that :func:`extract_view` reads for one view: the line-L band down to
    below the nominal tips (widened by the pins' image width), inside the image window.

    Normalising only these rows instead of the whole frame is what keeps a full 1280 x 960 frame
    cheap; the result does not depend on the rows left out.

    Parameters
    ----------
    calibration : Calibration
        The calibrated camera and axis.
    model : PartModel
        The nominal part.
    commanded_rad : float
        Commanded shaft angle of the view from the first view's, rad.
    window_px : tuple of int
        (x0, y0, w, h) of the image on the sensor, px.
    options : FeatureOptions, optional
        ``line_band_rows`` widens the band around L.  Default: ``FeatureOptions()``.
    nominal : NominalView, optional
        The nominal tips at this view, if already computed for :func:`extract_view`.

    Returns
    -------
    v0, v1 : int
        The first and one past the last sensor row, px, clipped to [y0, y0 + h].

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.camera import Calibration
    >>> from pipeline.features import PartModel, rows_of_interest
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> model = PartModel(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6), -5.0, ("P1", "P2"))
    >>> rows_of_interest(cal, model, 0.0, (0, 0, 1280, 960))
    (474, 643)
    """
    options = FeatureOptions() if options is None else options
    x0, y0, w, h = window_px
    nominal = NominalView.at(calibration, model, commanded_rad) if nominal is None else nominal
    width_px, tips_uv = nominal.width_px, nominal.tips_uv
    v_l, slope = line_L(calibration)
    cx = calibration.principal_point_px[0]
    v_l_lo = v_l + min(slope * (x0 - cx), slope * (x0 + w - cx))
    v0 = int(np.floor(v_l_lo)) - options.line_band_rows - 2
    v1 = int(np.ceil(tips_uv[:, 1].max() + 2 * width_px.max())) + 2
    return min(max(v0, y0), y0 + h), min(max(v1, y0), y0 + h)  # scalars: np.clip's overhead is 7x


@dataclass(frozen=True)
class NominalView:
    """The nominal part's tips at one view, as :func:`rows_of_interest` and :func:`extract_view`
    both need them; compute it once per view with :meth:`at` and hand it to both.

    Parameters
    ----------
    depth_mm : ndarray (N,)
        Depth of each nominal tip in the camera frame, mm.
    width_px : ndarray (N,)
        Image width of each pin at its tip's depth, px.
    tips_uv : ndarray (N, 2)
        Sensor image of each nominal tip, px.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.camera import Calibration
    >>> from pipeline.features import NominalView, PartModel
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> model = PartModel(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6), -5.0, ("P1", "P2"))
    >>> NominalView.at(cal, model, 0.0).width_px.round(2)
    array([15.5, 15.5])
    """

    depth_mm: np.ndarray
    width_px: np.ndarray
    tips_uv: np.ndarray

    @classmethod
    def at(cls, calibration: Calibration, model: PartModel, commanded_rad: float) -> NominalView:
        """The nominal tips of ``model`` at the commanded shaft angle ``commanded_rad``, rad."""
        nominal_at_view = rotate_about_axis(model.nominal_tips_mm(), commanded_rad)
        depth = to_camera(calibration, nominal_at_view)[:, 2]
        width_px = calibration.focal_length_px * np.asarray(model.diameters_mm, float) / depth
        return cls(depth, width_px, project(calibration, nominal_at_view))


def extract_view(
    normalised: np.ndarray,
    calibration: Calibration,
    model: PartModel,
    commanded_rad: float,
    origin_px=(0, 0),
    options: FeatureOptions = FeatureOptions(),
    nominal: NominalView | None = None,
) -> ViewFeatures:
    """Tip features, the withheld-pin flags and the line-L edges of one view (see the module notes).

    Parameters
    ----------
    normalised : array_like (H, W)
        Normalised image, background about 1, pin about 0; it must hold line L and the pins
        only, not the part's body.
    calibration : Calibration
        The calibrated camera and axis.
    model : PartModel
        The nominal part.
    commanded_rad : float
        Commanded shaft angle of this view from the first view's, rad.
    origin_px : tuple of int, optional
        (x0, y0), sensor pixel of the image's pixel (0, 0).  Default (0, 0).
    options : FeatureOptions, optional
        Options of the search, the edges and the tip features.
    nominal : NominalView, optional
        The nominal tips at this view, if already computed for :func:`rows_of_interest`.

    Returns
    -------
    ViewFeatures
        Tips in sensor px (NaN where not measured), the valid, hidden and merged flags, and the
        edges on line L.

    Raises
    ------
    ValueError
        If line L does not cross the image (see :func:`edges_on_line_L`).

    Examples
    --------
    Two pins of 0.6 mm at (x, z) = (+-3, 8) mm, tips 5 mm below plane A, imaged as
    area-covered silhouettes in a crop of the sensor:

    >>> import numpy as np
    >>> from pipeline.camera import Calibration, project
    >>> from pipeline.features import PartModel, extract_view
    >>> cal = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)
    >>> model = PartModel(np.array([[3.0, 8.0], [-3.0, 8.0]]), np.full(2, 0.6), -5.0, ("P1", "P2"))
    >>> tips_uv = project(cal, model.nominal_tips_mm())  # the view at angle 0
    >>> half = cal.focal_length_px * 0.3 / 129.0  # half a pin's image width at depth 129 mm, px
    >>> bottom = tips_uv[:, 1] + cal.focal_length_px * 5.0 * 0.3 / (129.0 * 128.7)  # the near rim
    >>> origin = (540, 470)  # a 200 x 160 px crop of the sensor
    >>> u, v = origin[0] + np.arange(200.0), origin[1] + np.arange(160.0)
    >>> cover = [np.outer(np.clip(b - v, 0, 1), np.clip(np.minimum(c + half, u + 1) - np.maximum(c - half, u), 0, 1))
    ...          for c, b in zip(tips_uv[:, 0], bottom)]  # the share of each pixel a pin covers
    >>> image = 1.0 - np.maximum(*cover)
    >>> features = extract_view(image, cal, model, 0.0, origin_px=origin)
    >>> features.valid, features.hidden, features.merged
    (array([ True,  True]), array([False, False]), array([False, False]))
    >>> np.round(features.tips_uv, 2)
    array([[717.52, 609.2 ],
           [562.48, 609.2 ]])
    >>> np.allclose(features.tips_uv, tips_uv, atol=0.005)
    True
    >>> features.edges_L_uv.shape, features.edges_L_polarity
    ((2, 4), array([-1,  1, -1,  1]))
    """
    img = np.ascontiguousarray(normalised, np.float32)  # the tip features index it flat
    x0, y0 = origin_px
    n = model.n_pins
    cx = calibration.principal_point_px[0]
    nominal = NominalView.at(calibration, model, commanded_rad) if nominal is None else nominal
    depth, width_px, tips_uv = nominal.depth_mm, nominal.width_px, nominal.tips_uv
    predicted = tips_uv - np.array([x0, y0], float)  # image coordinates
    # du/dv of an axis-parallel pin's image (non-zero with a tilted axis): carries the band's
    # mid-line down to the tip
    lean = axis_lean(calibration, predicted + np.array([x0, y0], float))

    # search only the rows from line L to well below the predicted tips (the pins' region of interest)
    v_l, slope = line_L(calibration)
    v_l_lo = v_l + min(slope * (x0 - cx), slope * (x0 + img.shape[1] - cx)) - y0
    r_lo = int(min(max(np.floor(v_l_lo) - 1, 0), img.shape[0]))  # scalars: np.clip's overhead is 7x
    r_hi = int(min(max(np.ceil(predicted[:, 1].max() + 2 * width_px.max()), r_lo), img.shape[0]))
    span = _components(img, r_lo, r_hi, options.search_step_rows, options.edge.level, options.min_area_px)
    tips = np.full((n, 2), np.nan)
    hidden = np.ones(n, bool)
    merged = np.zeros(n, bool)
    shift = np.full(2, np.nan)
    if len(span):
        found_uv = np.empty((len(span), 2))  # as np.stack lays it out, without its overhead
        found_uv[:, 0], found_uv[:, 1] = (span[:, 0] + span[:, 1]) / 2.0, span[:, 2] + 1.0
        gate = float(width_px.max())
        shift = _common_shift(found_uv, predicted, gate)
        shifted = predicted + shift
        du = found_uv[:, None, 0] - shifted[None, :, 0]
        dv = found_uv[:, None, 1] - shifted[None, :, 1]
        d = np.sqrt(du * du + dv * dv)  # the norm over (du, dv), bitwise
        rows_a, cols_a = linear_sum_assignment(d)
        ok = d[rows_a, cols_a] < gate
        comp_of_pin = np.full(n, -1)
        comp_of_pin[cols_a[ok]] = rows_a[ok]
        # a component holds the pin assigned to it and every pin without a component of its own
        # whose shifted tip image overlaps its columns; one that holds several is merged.  A pin
        # with its own component is not counted in its neighbour's: separate components do not
        # touch, however close the nominal prediction (off by the grip's rotation) puts them
        u_shifted, half_width = shifted[:, 0], width_px / 2
        overlaps = (u_shifted + half_width > span[:, None, 0] - 1) & (u_shifted - half_width < span[:, None, 1] + 1)
        inside = overlaps & (comp_of_pin < 0)[None, :]
        own = (comp_of_pin >= 0).nonzero()[0]
        inside[comp_of_pin[own], own] = True
        crowded = inside.sum(axis=1) >= 2
        merged = inside[crowded].any(axis=0)
        hidden = (comp_of_pin < 0) & ~merged
        measure = np.nonzero((comp_of_pin >= 0) & ~merged)[0]
        if measure.size:
            tips[measure] = _tip_features(
                img,
                span,
                comp_of_pin[measure],
                calibration,
                (x0, y0),
                depth[measure],
                lean[measure],
                model.rim_distances_mm(calibration, commanded_rad)[measure],
                model.tip_y_mm,
                options,
            )
    tips = undistort_points(calibration, tips)
    valid = np.isfinite(tips).all(axis=1) & ~merged & ~hidden
    edges, polarity = edges_on_line_L(img, calibration, (x0, y0), options.edge, options.line_band_rows)
    return ViewFeatures(tips, valid, hidden, merged, edges, polarity, shift)


_NO_BOUND = np.iinfo(np.int64).max  # no component on the right


def _clear_columns(span: np.ndarray, comp: np.ndarray, rows: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Per pin and band row the columns [c0, c1) that no silhouette beside the pin's reaches there.

    ``span`` (M, 3) all components, ``comp`` (P,) the pins' components, ``rows`` (P, B) their band
    rows.  A component reaches every row from line L down to one below its lowest (its tip's
    partly covered row); c0 is one past the partly covered column next to the nearest such
    component wholly on the left, c1 one before that next to the nearest on the right (the image's
    border where there is none), both clipped to [0, ``width``] (the image's columns).  A component
    sharing columns with the pin's lies above or below it (else they would be one), not beside it,
    and does not bound it.  Returns c0, c1 (P, B).
    """
    u_lo, u_hi, bottom = span.T
    big = _NO_BOUND
    # (M, P, B), reduced over the components' leading axis: one vector operation per component
    # (a reduction over a short last axis pays numpy's per-output cost; integers, any order is exact)
    reaches = bottom[:, None, None] + 1 >= rows[None]
    on_left = (u_hi[:, None] <= u_lo[comp][None, :])[:, :, None] & reaches
    on_right = (u_lo[:, None] >= u_hi[comp][None, :])[:, :, None] & reaches
    c0 = np.where(on_left, (u_hi + 1)[:, None, None], 0).max(axis=0, initial=0)
    c1 = np.where(on_right, (u_lo - 1)[:, None, None], big).min(axis=0, initial=big)
    # clipped by np.minimum and np.maximum: np.clip's overhead is several times theirs
    return np.minimum(np.maximum(c0, 0), width), np.minimum(np.maximum(c1, 0), width)


def _nanmean_rows(values: np.ndarray) -> np.ndarray:
    """Each row's mean over its non-NaN entries (rows with at least one), as ``np.nanmean(axis=1)``
    computes it (the sum with NaN as 0 over the count) without its overhead."""
    nan = np.isnan(values)
    return np.where(nan, 0.0, values).sum(axis=1) / (~nan).sum(axis=1)


def _tip_features(img, span_all, comp, calibration, origin, depth_mm, lean, rim_mm, tip_y_mm, options):
    """(P, 2) u, v sensor px of the tip centres of P pins, whose silhouettes are components
    ``comp`` (P,) of ``span_all`` (M, 3) (NaN where the edges fail); all pins' profiles are measured
    in one stack.

    Each band row's edge windows stay inside that row's clear columns (:func:`_clear_columns`): a
    pin whose neighbour is closer there than the default window allows is measured with the
    largest half window that fits (at least 1 px: the area operator is exact for any window whose
    ends lie on the plateaus), never with samples of the neighbour."""
    x0, y0 = origin
    h, w_img = img.shape
    span = span_all[comp]
    n_pins = len(span)
    fx = calibration.focal_length_px
    cx = calibration.principal_point_px[0]
    u_lo, u_hi, bottom = span.T
    half = options.edge.half_window_px
    w = half + 2
    # mid-line band: band_rows rows ending band_gap_rows above the lowest row, each across the span
    rows = bottom[:, None] - options.band_gap_rows - options.band_rows + 1 + np.arange(options.band_rows)
    in_image = rows >= 0
    # a falling edge's window starts half px before its last bright column u_lo - 1, a rising
    # edge's ends half + 1 px after its last dark column u_hi - 1: both inside the clear columns
    clear_lo, clear_hi = _clear_columns(span_all, comp, rows, w_img)
    half_row = np.minimum(half, np.minimum(u_lo[:, None] - 1 - clear_lo, clear_hi - 1 - u_hi[:, None])).ravel()
    lo = np.maximum(u_lo[:, None] - w, clear_lo).ravel()
    hi = np.minimum(u_hi[:, None] + w, clear_hi).ravel()
    # one width for all rows: a row's profile is padded with its last (background) column, no edge
    cols = np.minimum(lo[:, None] + np.arange(np.max(hi - lo)), hi[:, None] - 1)
    flat = img.reshape(-1)  # indexed flat: 2-D fancy indexing is several times slower
    profiles = flat[np.maximum(rows, 0).reshape(-1, 1) * w_img + cols]
    offset = lo.astype(float)
    left = np.full(len(profiles), np.nan)
    right = np.full(len(profiles), np.nan)
    for hw in np.unique(half_row[half_row >= 1]):  # rows beside a close neighbour: smaller windows, a stack each
        pick = np.flatnonzero(half_row == hw)
        found = profile_edges(profiles[pick], replace(options.edge, half_window_px=int(hw)))
        left[pick], right[pick] = _outermost(found, len(pick), offset[pick])
    left, right = left.reshape(n_pins, -1), right.reshape(n_pins, -1)
    good = np.isfinite(left) & np.isfinite(right) & in_image
    a_l = (left + x0 - cx) / fx
    a_r = (right + x0 - cx) / fx
    u_mid = np.where(good, cx + fx * np.tan((np.arctan(a_l) + np.arctan(a_r)) / 2), np.nan)  # per row
    any_good = good.any(axis=1)
    u_mean = np.where(any_good, _nanmean_rows(np.where(any_good[:, None], u_mid, 0.0)), np.nan)
    # bottom edge on the columns at the mid-line: the image's columns are the profiles
    mid = np.where(any_good, np.floor(np.where(any_good, u_mean, 0.0) - x0), 0).astype(np.int64)
    bcols = np.clip(mid[:, None] + np.arange(-options.bottom_columns, options.bottom_columns + 1), 0, w_img - 1)
    r0, r1 = np.maximum(bottom - 2 * w, 0), np.minimum(bottom + 2 * w, h)
    brows = np.minimum(r0[:, None] + np.arange(4 * w), r1[:, None] - 1)
    columns = flat[brows[:, None, :] * w_img + bcols[:, :, None]].reshape(-1, brows.shape[1])
    found = profile_edges(columns, options.edge)
    rising = found.polarity > 0  # dark (pin) to bright going down
    lowest = np.full(len(columns), np.nan)
    np.fmax.at(lowest, found.profile[rising], found.position_px[rising])
    lowest = lowest.reshape(n_pins, -1)
    has_bottom = np.isfinite(lowest).any(axis=1) & any_good
    v_bottom = r0 + _nanmean_rows(np.where(has_bottom[:, None], lowest, 0.0)) + y0
    # the lowest silhouette point is the near rim at depth z - rho: the centre images higher
    v_c = v_bottom - fx * abs(tip_y_mm) * rim_mm / (depth_mm * (depth_mm - rim_mm))
    u_c = _nanmean_rows(np.where(any_good[:, None], u_mid + lean[:, None] * (v_c[:, None] - (rows + 0.5 + y0)), 0.0))
    return np.where(has_bottom[:, None], np.stack((u_c, v_c), axis=1), np.nan)
