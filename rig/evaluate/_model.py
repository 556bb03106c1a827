"""What the pipeline may know of a part: its nominal layout and model from the component spec."""

from __future__ import annotations

import numpy as np

from pipeline.envelope import Layout
from pipeline.features import PartModel
from rig.core import ComponentSpec, RigSpec

__all__ = ["part_model", "layout_of"]


def part_model(component: ComponentSpec, rig: RigSpec) -> PartModel:
    """The nominal part the pipeline knows: layout, diameters and the grip's tip height."""
    return PartModel(
        np.asarray(component.layout_xz_mm, float),
        np.asarray(component.diameters_mm, float),
        float(rig.grip.tip_y_mm),
        tuple(p.name for p in component.pins),
    )


def layout_of(component: ComponentSpec) -> Layout:
    """What the pipeline may know of a component: its nominal layout."""
    return Layout(component.layout_xz_mm, component.diameters_mm, tuple(p.name for p in component.pins))
