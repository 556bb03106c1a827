"""A component's body given as a mesh file: reading, placing and the checks a spec gets.

The file (STL, OBJ, PLY or GLB; read by trimesh, a GLB's meshes concatenated) is in its own units
and frame; the placement maps a vertex ``v`` to ``scale * R v + offset`` in the *root frame* of the
component: x and z as the pins' (the gripper's axis at the origin), y = 0 on the longest pin's root
and +Y away from the tips, where the box body's bottom face lies.  ``R = Rz(c) Ry(b) Rx(a)`` for
``rotation_deg = (a, b, c)``: rotations about the fixed x, then y, then z axes (extrinsic xyz),
each counter-clockwise seen from the axis's positive end.

The checks: the mesh must be watertight (every edge shared by exactly two faces, after merging
coincident vertices), and no pin, as bent and as thick as its spec lets a part's draw make it,
may enter its interior below the pin's root (:func:`pin_hits_body`).
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import numpy as np
import trimesh

__all__ = ["MESH_SUFFIXES", "read_mesh", "placement_matrix", "open_edge_count", "pin_hits_body"]

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".glb")


TOUCH_MM = 1e-4  # contact closer than 0.1 um counts as touching (an STL stores float32 vertices)


GENERATORS = 32  # lines along each pin's side tested against the mesh, plus its axis


@functools.lru_cache(maxsize=16)
def _read(path: str, sha256: str):
    mesh = trimesh.load(path, force="mesh", process=True)
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray, str]:
    """Vertices (V, 3), faces (F, 3) and the file's SHA-256 (hex) of a mesh file, unplaced.

    Raises
    ------
    ValueError
        No such file, a suffix trimesh is not asked to read, or a file that holds no triangles
        (the message is one line naming the file).

    Examples
    --------
    >>> import tempfile, trimesh
    >>> from pathlib import Path
    >>> from rig.core import read_mesh
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "cube.stl"
    ...     _ = trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(path)
    ...     vertices, faces, sha = read_mesh(path)
    >>> vertices.shape, faces.shape, len(sha)
    ((8, 3), (12, 3), 64)
    """
    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"mesh {path}: a {path.suffix or 'suffix-less'} file (read {', '.join(MESH_SUFFIXES)})")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"mesh {path}: cannot be read ({(exc.strerror or str(exc)).lower()})") from None
    sha = hashlib.sha256(raw).hexdigest()
    try:
        vertices, faces = _read(str(path), sha)
    except Exception as exc:  # trimesh raises what its readers raise
        raise ValueError(f"mesh {path}: not a readable mesh ({type(exc).__name__}: {exc})") from None
    if len(faces) == 0:
        raise ValueError(f"mesh {path}: holds no triangles")
    return vertices.copy(), faces.copy(), sha


def placement_matrix(scale: float, offset_mm, rotation_deg) -> np.ndarray:
    """4x4 map from a mesh file's coordinates to the root frame: ``scale * Rz Ry Rx v + offset``.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import placement_matrix
    >>> m = placement_matrix(10.0, (0.0, 1.0, 0.0), (0.0, 0.0, 90.0))
    >>> np.round(m @ [1.0, 0.0, 0.0, 1.0], 12) + 0.0  # x turns to +y about z, scaled, then shifted
    array([ 0., 11.,  0.,  1.])
    """
    a, b, c = np.deg2rad(np.asarray(rotation_deg, float))
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = scale * (rz @ ry @ rx)
    m[:3, 3] = offset_mm
    return m


def open_edge_count(faces: np.ndarray) -> int:
    """Edges not shared by exactly two faces (0 for a watertight mesh).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import open_edge_count
    >>> tetrahedron = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    >>> open_edge_count(tetrahedron), open_edge_count(tetrahedron[:3])
    (0, 3)
    """
    edges = np.sort(np.asarray(faces).reshape(-1, 3)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.count_nonzero(counts != 2))


def _line_hits(vertices: np.ndarray, faces: np.ndarray, bottoms: np.ndarray, slopes: np.ndarray) -> list[np.ndarray]:
    """Heights y where each line ``bottoms[i] + (y - bottoms[i, 1]) (slopes[i, 0], 1, slopes[i, 1])``
    crosses the mesh's surface, for lines through ``bottoms`` (L, 3) rising with (dx/dy, dz/dy) ``slopes`` (L, 2)."""
    tri = vertices[faces]  # (F, 3, 3)
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    hits = []
    for bottom, (sx, sz) in zip(bottoms, slopes):
        # Moller-Trumbore: bottom + lam d = a + s e1 + t e2, d = (sx, 1, sz) so lam is the rise in y
        d = np.array([sx, 1.0, sz])
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        keep = np.abs(det) > 1e-18  # a face seen edge-on along the line adds no crossing
        q, det_k = bottom - a[keep], det[keep]
        s = np.einsum("ij,ij->i", q, p[keep]) / det_k
        qe = np.cross(q, e1[keep])
        t = (qe @ d) / det_k
        lam = np.einsum("ij,ij->i", qe, e2[keep]) / det_k
        inside = (s >= 0) & (t >= 0) & (s + t <= 1)
        hits.append(bottom[1] + lam[inside])
    return hits


def pin_hits_body(
    vertices: np.ndarray,
    faces: np.ndarray,
    x_mm: float,
    z_mm: float,
    radius_mm: float,
    tip_y_mm: float,
    tilt_bound_deg: float = 0.0,
) -> str | None:
    """Why the room a pin (root at y = 0 of the root frame) may take meets the body's interior, or None.

    The rule: the pin, a solid within ``radius_mm`` of its axis, from its root at (``x_mm``, 0,
    ``z_mm``) down to its tip ``-tip_y_mm`` along the axis (``tip_y_mm`` < 0), its axis leaning
    from the vertical by up to ``tilt_bound_deg`` in any direction, must lie outside the body;
    the body may touch it (within :data:`TOUCH_MM`) and may hold it above the root, where the pin
    enters the body.  The axes such pins can have fill a cone about the vertical (apex at the
    root, half-angle ``theta`` = ``tilt_bound_deg``) and their solids lie within ``radius_mm``
    ``r`` of it, so within the frustum whose radius at depth ``s`` below the root is
    ``r / cos(theta) + s tan(theta)`` (the cone moved up by ``r / sin(theta)``, whose side is
    ``r`` from the cone's) down to the lowest point a leaning pin's end face reaches,
    ``max(L cos(a) + r sin(a))`` over leans ``a`` <= ``theta`` for ``L = -tip_y_mm``; with no
    lean it is the straight pin's cylinder.  Tested on the frustum's axis and :data:`GENERATORS`
    lines along its side (a crossing of any of them below the root, or a bottom point inside the
    body) and on the mesh's vertices (one inside the frustum): a body that cuts into it between
    two lines without a vertex inside misses the test by at most ``R (1 - cos(pi / 32))``, 0.5 %
    of its radius ``R`` there.

    Examples
    --------
    >>> import trimesh
    >>> from rig.core import pin_hits_body
    >>> box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))  # y from -1 to 1
    >>> pin_hits_body(box.vertices, box.faces, 5.0, 0.0, 0.3, -8.0) is None  # beside the box
    True
    >>> pin_hits_body(box.vertices, box.faces, 0.0, 0.0, 0.3, -8.0)
    'crosses the body 1 mm below its root'
    >>> pin_hits_body(box.vertices, box.faces, 1.35, 0.0, 0.3, -8.0) is None  # 0.05 mm beside it
    True
    >>> pin_hits_body(box.vertices, box.faces, 1.35, 0.0, 0.3, -8.0, tilt_bound_deg=5.0)  # leaning in
    'crosses the body 1 mm below its root'
    """
    vertices, faces = np.asarray(vertices, float), np.asarray(faces, np.int64)
    r = radius_mm * (1.0 - 1e-6)  # a body flush with the pin's side touches it
    theta, length = np.deg2rad(tilt_bound_deg), -tip_y_mm
    lean = min(theta, np.arctan2(r, length))  # the lean whose end face reaches lowest
    depth = length * np.cos(lean) + r * np.sin(lean)
    top, slope = r / np.cos(theta), np.tan(theta)  # the frustum's radius at the root, its widening per mm
    phi = np.linspace(0.0, 2 * np.pi, GENERATORS, endpoint=False)
    ring = np.concatenate(([[0.0, 0.0]], np.stack((np.cos(phi), np.sin(phi)), axis=1)))  # the axis, then the side
    reach = np.concatenate(([0.0], np.full(GENERATORS, top + slope * depth)))
    bottoms = np.stack((x_mm + reach * ring[:, 0], np.full(len(ring), -depth), z_mm + reach * ring[:, 1]), axis=1)
    slopes = -slope * ring * (reach > 0)[:, None]  # the side narrows toward the root, the axis stays vertical
    for heights in _line_hits(vertices, faces, bottoms, slopes):
        crossing = heights[(heights > -depth + TOUCH_MM) & (heights < -TOUCH_MM)]
        if len(crossing):
            return f"crosses the body {-crossing.min():.4g} mm below its root"
        if np.count_nonzero(heights > -depth + TOUCH_MM) % 2:  # odd: the bottom is inside a closed surface
            return "has its tip inside the body"
    v = vertices
    below = -v[:, 1]
    near = np.hypot(v[:, 0] - x_mm, v[:, 2] - z_mm) < top + slope * below - TOUCH_MM
    within = near & (below < depth - TOUCH_MM) & (below > TOUCH_MM)
    if np.any(within):
        return f"holds a body vertex at y {v[within][0, 1]:.4g} mm, below its root"
    return None
