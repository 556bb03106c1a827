"""What the pipeline may know of a part: its nominal layout and model from the component spec.

The pipeline keeps its round-pin model unless told otherwise: ``pin_sections="round"`` (the
default) gives it each pin's ``diameter_mm`` only (a rect pin's inscribed circle); ``"spec"``
gives it also the spec's cross-sections (:class:`pipeline.sections.PinSection`, for the
envelope's known-radius fit) and tip end faces (the section shrunk by a chamfer's leg or a
fillet's radius, for the tip-height correction).  Nominal geometry of the part, like its layout:
calibration-like knowledge, never a draw's truth.
"""

from __future__ import annotations

import numpy as np

from pipeline.envelope import Layout
from pipeline.features import PartModel
from pipeline.sections import PinSection
from rig.core import ComponentSpec, PinSpec, RigSpec, UsageError

__all__ = ["SECTION_SOURCES", "part_model", "layout_of"]

# what the pipeline is told of the pins' cross-sections: the round model (the default) or the spec's
SECTION_SOURCES = ("round", "spec")


def _check_source(pin_sections: str) -> None:
    if pin_sections not in SECTION_SOURCES:
        raise UsageError(f"unknown pin sections '{pin_sections}' (choose from {', '.join(SECTION_SOURCES)})")


def _section(pin: PinSpec) -> PinSection:
    """The spec's nominal cross-section of one pin, in the component frame."""
    if pin.section == "rect":
        return PinSection.rect(*pin.side_mm, np.deg2rad(pin.section_rotation_deg))
    return PinSection.round(pin.diameter_mm)


def _end_face(pin: PinSpec) -> PinSection:
    """The flat end face of one pin's tip: the section less a chamfer's leg or a fillet's radius
    (the lowest silhouette point of a rounded tip lies a little out on the fillet, where the line
    of sight grazes it: |y| / D of the fillet's radius farther, D the depth, neglected)."""
    return _section(pin) if pin.tip == "flat" else _section(pin).inset(pin.tip_size_mm)


def part_model(component: ComponentSpec, rig: RigSpec, pin_sections: str = "round") -> PartModel:
    """The nominal part the pipeline knows: layout, diameters and the grip's tip height.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part: its pins' nominal (x, z) positions and diameters, mm.
    rig : rig.core.RigSpec
        The rig: its grip's tip height ``grip.tip_y_mm``, mm.
    pin_sections : {"round", "spec"}, optional
        ``round`` (default): the round model, no end faces; ``spec``: each tip's end face from
        the spec (its section less the chamfer's leg or fillet's radius).

    Returns
    -------
    pipeline.features.PartModel
        ``layout_xz_mm`` (N, 2) and ``diameters_mm`` (N,), mm; ``tip_y_mm``, mm (negative: below
        plane A); ``names`` (N,), the pins' names; ``end_faces`` (N,) or None.

    Raises
    ------
    rig.core.UsageError
        An unknown ``pin_sections``.

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.evaluate import part_model
    >>> model = part_model(load_component("table1-2pin"), load_rig("default"))
    >>> model.names, model.tip_y_mm, model.end_faces
    (('P1', 'P2'), -5.0, None)
    >>> model.layout_xz_mm
    array([[ 6. ,  8. ],
           [-4.5,  8. ]])
    >>> model.nominal_tips_mm()  # (x, y, z) of each tip in frame R without grip error, mm
    array([[ 6. , -5. ,  8. ],
           [-4.5, -5. ,  8. ]])
    >>> square = part_model(load_component("header-2x5-square"), load_rig("default"), "spec")
    >>> square.end_faces[0].shape, [round(s, 9) for s in square.end_faces[0].sides_mm]  # chamfered by 0.1 mm
    ('rect', [0.44, 0.44])
    """
    _check_source(pin_sections)
    return PartModel(
        np.asarray(component.layout_xz_mm, float),
        np.asarray(component.diameters_mm, float),
        float(rig.grip.tip_y_mm),
        tuple(p.name for p in component.pins),
        tuple(_end_face(p) for p in component.pins) if pin_sections == "spec" else None,
    )


def layout_of(component: ComponentSpec, pin_sections: str = "round") -> Layout:
    """What the pipeline may know of a component: its nominal layout.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part.
    pin_sections : {"round", "spec"}, optional
        ``round`` (default): no sections, the round model of the diameters; ``spec``: each pin's
        cross-section from the spec.

    Returns
    -------
    pipeline.envelope.Layout
        ``centres_xz`` (N, 2), the nominal pin centres (x, z) in the component frame, mm;
        ``diameters`` (N,), mm; ``names`` (N,), the pins' names; ``sections`` (N,) or None.

    Raises
    ------
    rig.core.UsageError
        An unknown ``pin_sections``.

    Examples
    --------
    >>> from rig.core import load_component
    >>> from rig.evaluate import layout_of
    >>> layout = layout_of(load_component("table1-2pin"))
    >>> layout.centres_xz, layout.diameters, layout.names, layout.sections
    (array([[ 6. ,  8. ],
           [-4.5,  8. ]]), array([0.6, 0.6]), ('P1', 'P2'), None)
    >>> layout_of(load_component("header-2x5-square"), "spec").sections[0]
    PinSection(shape='rect', sides_mm=(0.64, 0.64), rotation_rad=0.0)
    """
    _check_source(pin_sections)
    sections = tuple(_section(p) for p in component.pins) if pin_sections == "spec" else None
    return Layout(component.layout_xz_mm, component.diameters_mm, tuple(p.name for p in component.pins), sections)
