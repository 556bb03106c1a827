"""What the pipeline may know of a part: its nominal layout and model from the component spec."""

from __future__ import annotations

import numpy as np

from pipeline.envelope import Layout
from pipeline.features import PartModel
from rig.core import ComponentSpec, RigSpec

__all__ = ["part_model", "layout_of"]


def part_model(component: ComponentSpec, rig: RigSpec) -> PartModel:
    """The nominal part the pipeline knows: layout, diameters and the grip's tip height.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part: its pins' nominal (x, z) positions and diameters, mm.
    rig : rig.core.RigSpec
        The rig: its grip's tip height ``grip.tip_y_mm``, mm.

    Returns
    -------
    pipeline.features.PartModel
        ``layout_xz_mm`` (N, 2) and ``diameters_mm`` (N,), mm; ``tip_y_mm``, mm (negative: below
        plane A); ``names`` (N,), the pins' names.

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.evaluate import part_model
    >>> model = part_model(load_component("table1-2pin"), load_rig("default"))
    >>> model.names, model.tip_y_mm
    (('P1', 'P2'), -5.0)
    >>> model.layout_xz_mm
    array([[ 6. ,  8. ],
           [-4.5,  8. ]])
    >>> model.nominal_tips_mm()  # (x, y, z) of each tip in frame R without grip error, mm
    array([[ 6. , -5. ,  8. ],
           [-4.5, -5. ,  8. ]])
    """
    return PartModel(
        np.asarray(component.layout_xz_mm, float),
        np.asarray(component.diameters_mm, float),
        float(rig.grip.tip_y_mm),
        tuple(p.name for p in component.pins),
    )


def layout_of(component: ComponentSpec) -> Layout:
    """What the pipeline may know of a component: its nominal layout.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part.

    Returns
    -------
    pipeline.envelope.Layout
        ``centres_xz`` (N, 2), the nominal pin centres (x, z) in the component frame, mm;
        ``diameters`` (N,), mm; ``names`` (N,), the pins' names.

    Examples
    --------
    >>> from rig.core import load_component
    >>> from rig.evaluate import layout_of
    >>> layout = layout_of(load_component("table1-2pin"))
    >>> layout.centres_xz, layout.diameters, layout.names
    (array([[ 6. ,  8. ],
           [-4.5,  8. ]]), array([0.6, 0.6]), ('P1', 'P2'))
    """
    return Layout(component.layout_xz_mm, component.diameters_mm, tuple(p.name for p in component.pins))
