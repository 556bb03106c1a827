"""Triangle meshes of a component from its spec: pins with their tip shapes, and the body box.

Meshes are in the component frame of the axis frame R's conventions (mm): +Y up along the pins,
pin i's axis through (x_mm, z_mm), its tip (end-face centre) at ``y = tip_y_mm`` and its root at
``tip_y_mm + length_mm``; the body box sits on the roots.  The grip pose and the view's motion are
applied later as one rigid transform (:func:`rig.sim.part_to_axis`).  A part's drawn pins
(:class:`rig.sim.PinDraw`: bent, of a toleranced diameter, out of round) are the revolved pin of
the drawn diameter mapped by each pin's affine frame (:func:`rig.sim.pin_frames`): a cylinder
leaning from its root, elliptic in section, with the same vertex and face count.

Round pins are watertight surfaces of revolution (a ``rect`` pin is its exact prism, the convex
hull of its corners, chamfer included).  A polygon of ``n`` sections drawn through radius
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

from rig.core import ComponentSpec, PinSpec, write_bytes_atomic

from ._body import body_mesh
from ._trial import PinDraw, pin_frames
from ._truth import rect_corners

__all__ = ["PIN_SECTIONS", "ROUNDED_STEPS", "tip_profile", "pin_mesh", "component_meshes", "export_ply"]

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


def pin_mesh(
    pin: PinSpec, tip_y_mm: float, sections: int = PIN_SECTIONS, frame: tuple[np.ndarray, np.ndarray] | None = None
) -> trimesh.Trimesh:
    """Watertight mesh of one pin in the component frame (see the module notes on its radius).

    Parameters
    ----------
    pin : PinSpec
        Position (x_mm, z_mm), diameter, length and tip shape.
    tip_y_mm : float
        Height of the tip's end-face centre, mm (the rig's ``grip.tip_y_mm``); the root is at
        ``tip_y_mm + length_mm``.
    sections : int, optional
        Polygon sections of the surface of revolution (default :data:`PIN_SECTIONS`, 512).
    frame : (tip (3,), map (3, 3)) of ndarray, optional
        A drawn pin's end-face centre and linear map (:func:`rig.sim.pin_frames`): the revolved
        pin (tip at the origin, axis +Y) goes to ``tip + map @ v`` instead of standing at
        (x_mm, tip_y_mm, z_mm) along +Y.

    Returns
    -------
    trimesh.Trimesh
        Vertices in mm, faces outward (a map of positive determinant keeps them so).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component
    >>> from rig.sim import pin_mesh
    >>> mesh = pin_mesh(load_component("table1-2pin").pins[0], tip_y_mm=-5.0, sections=32)
    >>> mesh.is_watertight
    True
    >>> np.round(mesh.bounds[:, 1], 6)  # y: from the tip to the root, 8 mm above it
    array([-5.,  3.])
    """
    if pin.section == "rect":
        return _prism_mesh(pin, tip_y_mm, frame)
    profile = tip_profile(pin)
    profile[:, 0] /= (1.0 + np.cos(np.pi / sections)) / 2.0
    mesh = trimesh.creation.revolve(profile, sections=sections)  # about +Z
    v = mesh.vertices
    # revolve's axis (z) becomes +Y; (x, y) -> (x, z) keeps the surface outward-facing
    if frame is None:
        vertices = np.stack((v[:, 0] + pin.x_mm, v[:, 2] + tip_y_mm, v[:, 1] + pin.z_mm), axis=1)
    else:
        tip, linear = frame
        vertices = np.stack((v[:, 0], v[:, 2], v[:, 1]), axis=1) @ np.asarray(linear, float).T + tip
    return trimesh.Trimesh(vertices, mesh.faces[:, ::-1], process=False)


def _prism_mesh(pin: PinSpec, tip_y_mm: float, frame) -> trimesh.Trimesh:
    """A rect pin: the convex hull of its end face (inset by a chamfer's leg), its full section at
    the chamfer's top and at the root; exact, its silhouette sides are its lateral edges."""
    full = rect_corners([pin])[0]
    rings = [(rect_corners([pin], pin.tip_size_mm)[0], 0.0)] if pin.tip == "chamfered" else []
    rings += [(full, pin.tip_size_mm), (full, pin.length_mm)]
    local = np.concatenate([np.stack((c[:, 0], np.full(4, h), c[:, 1]), axis=1) for c, h in rings])
    if frame is None:
        vertices = local + (pin.x_mm, tip_y_mm, pin.z_mm)
    else:
        tip, linear = frame
        vertices = local @ np.asarray(linear, float).T + tip
    return trimesh.convex.convex_hull(vertices)


def component_meshes(
    component: ComponentSpec, tip_y_mm: float, sections: int = PIN_SECTIONS, pins: PinDraw | None = None
) -> dict[str, trimesh.Trimesh]:
    """Every mesh of a part, keyed ``pin_<name>`` and ``body``, in the component frame.

    Parameters
    ----------
    component : ComponentSpec
    tip_y_mm : float
        Height of the pin tips, mm; the body's bottom face is on the longest pin's root.
    sections : int, optional
        Sections of each pin (:func:`pin_mesh`).
    pins : PinDraw, optional
        One part's drawn pins (:attr:`rig.sim.TrialDraw.pins`; default the nominal ones).

    Returns
    -------
    dict of str -> trimesh.Trimesh
        The pins in spec order, then the body.

    Examples
    --------
    >>> from rig.core import load_component
    >>> from rig.sim import component_meshes
    >>> meshes = component_meshes(load_component("table1-2pin"), tip_y_mm=-5.0, sections=16)
    >>> list(meshes)
    ['pin_P1', 'pin_P2', 'body']
    >>> [round(float(y), 6) for y in meshes["body"].bounds[:, 1]]  # on the roots, 5 mm high
    [3.0, 8.0]
    """
    if pins is None:
        meshes = {f"pin_{p.name}": pin_mesh(p, tip_y_mm, sections) for p in component.pins}
    else:
        tips, maps = pin_frames(component, tip_y_mm, pins)
        meshes = {
            f"pin_{p.name}": pin_mesh(
                p.model_copy(update={"diameter_mm": float(pins.diameters_mm[i])}), 0.0, sections, (tips[i], maps[i])
            )
            for i, p in enumerate(component.pins)
        }
    root_y = tip_y_mm + max(p.length_mm for p in component.pins)
    meshes["body"] = body_mesh(component.body, root_y)
    return meshes


def export_ply(meshes: dict[str, trimesh.Trimesh], folder: str | Path) -> list[Path]:
    """Write each mesh as ``folder/<name>.ply`` (binary), atomically; returns the paths.

    Parameters
    ----------
    meshes : dict of str -> trimesh.Trimesh
        As :func:`component_meshes` gives them.
    folder : str or path-like
        Created when missing; files of the same names are replaced.

    Returns
    -------
    list of pathlib.Path
        The files written, in the meshes' order.

    Raises
    ------
    DiskFullError
        No space left while writing a file.

    Examples
    --------
    >>> import tempfile
    >>> from rig.core import load_component
    >>> from rig.sim import component_meshes, export_ply
    >>> meshes = component_meshes(load_component("table1-2pin"), tip_y_mm=-5.0, sections=16)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     print([p.name for p in export_ply(meshes, folder)])
    ['pin_P1.ply', 'pin_P2.ply', 'body.ply']
    """
    folder = Path(folder)
    return [write_bytes_atomic(folder / f"{name}.ply", mesh.export(file_type="ply")) for name, mesh in meshes.items()]
