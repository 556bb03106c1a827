"""A component's body given as a mesh file: reading, placing and the checks a spec gets.

The file (STL, OBJ, PLY or GLB; read by trimesh, a GLB's meshes concatenated) is in its own units
and frame; the placement maps a vertex ``v`` to ``scale * R v + offset`` in the *root frame* of the
component: x and z as the pins' (the gripper's axis at the origin), y = 0 on the longest pin's root
and +Y away from the tips, where the box body's bottom face lies.  ``R = Rz(c) Ry(b) Rx(a)`` for
``rotation_deg = (a, b, c)``: rotations about the fixed x, then y, then z axes (extrinsic xyz),
each counter-clockwise seen from the axis's positive end.

The checks: the mesh must be watertight (every edge shared by exactly two faces, after merging
coincident vertices), and no pin may enter its interior below the pin's root (:func:`pin_hits_body`).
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


def _vertical_hits(vertices: np.ndarray, faces: np.ndarray, xz: np.ndarray) -> list[np.ndarray]:
    """Heights y where each vertical line through ``xz`` (L, 2) crosses the mesh's surface."""
    tri = vertices[faces]  # (F, 3, 3)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    # barycentric coordinates of each line's (x, z) in each triangle's (x, z) projection
    e1, e2 = (b - a)[:, [0, 2]], (c - a)[:, [0, 2]]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]  # (F,)
    keep = np.abs(det) > 1e-18  # a face seen edge-on from below adds no crossing
    a, b, c, e1, e2, det = a[keep], b[keep], c[keep], e1[keep], e2[keep], det[keep]
    d = xz[:, None, :] - a[None, :, [0, 2]]  # (L, F, 2)
    s = (d[..., 0] * e2[:, 1] - d[..., 1] * e2[:, 0]) / det
    t = (e1[:, 0] * d[..., 1] - e1[:, 1] * d[..., 0]) / det
    inside = (s >= 0) & (t >= 0) & (s + t <= 1)
    y = a[:, 1] + s * (b[:, 1] - a[:, 1]) + t * (c[:, 1] - a[:, 1])
    return [y[i][inside[i]] for i in range(len(xz))]


def pin_hits_body(
    vertices: np.ndarray, faces: np.ndarray, x_mm: float, z_mm: float, radius_mm: float, tip_y_mm: float
) -> str | None:
    """Why a pin's solid (root at y = 0 of the root frame) meets the body's interior, or None.

    The rule: the pin, a cylinder of ``radius_mm`` about the vertical line through
    (``x_mm``, ``z_mm``) from its tip at ``tip_y_mm`` (< 0) up to its root at y = 0, must lie
    outside the body; the body may touch it (within :data:`TOUCH_MM`) and may hold it above the
    root, where the pin enters the body.  Tested on the pin's axis and :data:`GENERATORS` lines
    along its side (a crossing of any of them below the root, or the tip inside the body) and on
    the mesh's vertices (one inside the pin's solid): a body that cuts into the pin between two
    lines without a vertex inside misses the test by at most ``r (1 - cos(pi / 32))``, 0.5 % of
    the radius.

    Examples
    --------
    >>> import trimesh
    >>> from rig.core import pin_hits_body
    >>> box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))  # y from -1 to 1
    >>> pin_hits_body(box.vertices, box.faces, 5.0, 0.0, 0.3, -8.0) is None  # beside the box
    True
    >>> pin_hits_body(box.vertices, box.faces, 0.0, 0.0, 0.3, -8.0)
    'crosses the body 1 mm below its root'
    """
    vertices, faces = np.asarray(vertices, float), np.asarray(faces, np.int64)
    r = radius_mm * (1.0 - 1e-6)  # a body flush with the pin's side touches it
    phi = np.linspace(0.0, 2 * np.pi, GENERATORS, endpoint=False)
    xz = np.concatenate(([[x_mm, z_mm]], np.stack((x_mm + r * np.cos(phi), z_mm + r * np.sin(phi)), axis=1)))
    for heights in _vertical_hits(vertices, faces, xz):
        crossing = heights[(heights > tip_y_mm + TOUCH_MM) & (heights < -TOUCH_MM)]
        if len(crossing):
            return f"crosses the body {-crossing.min():.4g} mm below its root"
        if np.count_nonzero(heights > tip_y_mm + TOUCH_MM) % 2:  # odd: the tip is inside a closed surface
            return "has its tip inside the body"
    v = vertices
    near = np.hypot(v[:, 0] - x_mm, v[:, 2] - z_mm) < r - TOUCH_MM
    within = near & (v[:, 1] > tip_y_mm + TOUCH_MM) & (v[:, 1] < -TOUCH_MM)
    if np.any(within):
        return f"holds a body vertex at y {v[within][0, 1]:.4g} mm, below its root"
    return None
