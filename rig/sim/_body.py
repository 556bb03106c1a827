"""The part's body as a triangle mesh in the component frame: the box, or the spec's mesh, on the roots.

One construction for everything that sees the body: the renders' scene
(:func:`rig.sim.component_meshes`), the occlusion planner's occluders
(:func:`rig.sim.body_occluders_xz`) and the truth's section by plane A (:func:`rig.sim.views_truth`).
"""

from __future__ import annotations

import trimesh

from rig.core import BodySpec

__all__ = ["body_mesh"]


def body_mesh(body: BodySpec, bottom_y_mm: float) -> trimesh.Trimesh:
    """The body, its root frame's y = 0 at ``bottom_y_mm`` (the longest pin's root).

    A box body has its bottom face there; a mesh body is its placed file
    (:meth:`rig.core.BodySpec.mesh_in_root_frame`) shifted up by ``bottom_y_mm``.
    """
    if body.is_mesh:
        vertices, faces = body.mesh_in_root_frame()
        return trimesh.Trimesh(vertices + (0.0, bottom_y_mm, 0.0), faces, process=False)
    (cx, cz), (sx, sz), h = body.center_mm, body.size_mm, body.height_mm
    box = trimesh.creation.box(extents=(sx, h, sz))
    box.apply_translation((cx, bottom_y_mm + h / 2, cz))
    return box
