"""Triangle meshes of a component from its spec: pins with their tip shapes, and the body box.

Meshes are in the component frame of the axis frame R's conventions (mm): +Y up along the pins,
pin i's axis through (x_mm, z_mm), its tip (end-face centre) at ``y = tip_y_mm`` and its root at
``tip_y_mm + length_mm``; the body box sits on the roots.  The grip pose and the view's motion are
applied later as one rigid transform (:func:`rig.sim.part_to_axis`).

Pins are watertight surfaces of revolution.  A polygon of ``n`` sections drawn through radius
``rho`` has a silhouette half-width between ``rho cos(pi/n)`` and ``rho`` depending on the view, so
the vertices are put at ``rho = r / ((1 + cos(pi/n)) / 2)``: the silhouette is then within
``r (1 - cos(pi/n)) / 2`` of the true cylinder's at every view (3e-6 mm, 1e-4 px at the default
rig with 512 sections).  A pin spec's silhouette is therefore exact to far below the 0.01 px the
rendering is held to; Mitsuba's analytic ``cylinder`` is not used because it intersects in float32
in the JIT variants (docs/commands/mesh.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from rig.core import BodySpec, ComponentSpec, PinSpec, write_bytes_atomic

__all__ = ["PIN_SECTIONS", "ROUNDED_STEPS", "tip_profile", "pin_mesh", "body_mesh", "component_meshes", "export_ply"]

PIN_SECTIONS = 512


ROUNDED_STEPS = 16  # profile segments of a rounded tip's quarter circle


def tip_profile(pin: PinSpec) -> np.ndarray:
    """(M, 2) profile (radius, height above the tip) of a pin from its tip centre to its root centre, mm."""
    r, c, length = pin.diameter_mm / 2, pin.tip_size_mm, pin.length_mm
    if pin.tip == "flat":
        rim = [(r, 0.0)]
    elif pin.tip == "chamfered":
        rim = [(r - c, 0.0), (r, c)]
    else:  # rounded: quarter circle of radius c centred at (r - c, c)
        phi = np.linspace(-np.pi / 2, 0.0, ROUNDED_STEPS + 1)
        rim = list(zip(r - c + c * np.cos(phi), c + c * np.sin(phi)))
    return np.array([(0.0, 0.0), *rim, (r, length), (0.0, length)])


def pin_mesh(pin: PinSpec, tip_y_mm: float, sections: int = PIN_SECTIONS) -> trimesh.Trimesh:
    """Watertight mesh of one pin in the component frame (see the module notes on its radius)."""
    profile = tip_profile(pin)
    profile[:, 0] /= (1.0 + np.cos(np.pi / sections)) / 2.0
    mesh = trimesh.creation.revolve(profile, sections=sections)  # about +Z
    v = mesh.vertices
    # revolve's axis (z) becomes +Y; (x, y) -> (x, z) keeps the surface outward-facing
    vertices = np.stack((v[:, 0] + pin.x_mm, v[:, 2] + tip_y_mm, v[:, 1] + pin.z_mm), axis=1)
    return trimesh.Trimesh(vertices, mesh.faces[:, ::-1], process=False)


def body_mesh(body: BodySpec, bottom_y_mm: float) -> trimesh.Trimesh:
    """The body box, its bottom face at ``bottom_y_mm`` (the pins' roots)."""
    (cx, cz), (sx, sz), h = body.center_mm, body.size_mm, body.height_mm
    box = trimesh.creation.box(extents=(sx, h, sz))
    box.apply_translation((cx, bottom_y_mm + h / 2, cz))
    return box


def component_meshes(
    component: ComponentSpec, tip_y_mm: float, sections: int = PIN_SECTIONS
) -> dict[str, trimesh.Trimesh]:
    """Every mesh of a part, keyed ``pin_<name>`` and ``body``, in the component frame."""
    meshes = {f"pin_{p.name}": pin_mesh(p, tip_y_mm, sections) for p in component.pins}
    root_y = tip_y_mm + max(p.length_mm for p in component.pins)
    meshes["body"] = body_mesh(component.body, root_y)
    return meshes


def export_ply(meshes: dict[str, trimesh.Trimesh], folder: str | Path) -> list[Path]:
    """Write each mesh as ``folder/<name>.ply`` (binary), atomically; returns the paths."""
    folder = Path(folder)
    return [write_bytes_atomic(folder / f"{name}.ply", mesh.export(file_type="ply")) for name, mesh in meshes.items()]
