"""Render layer: Mitsuba 3 scenes, images and rendered datasets.

The only layer that imports mitsuba or drjit, and only inside :mod:`rig.render._mitsuba`, on
first use.  It imports :mod:`rig.data`, :mod:`rig.sim` and :mod:`rig.core`.
"""

from ._dataset import RenderRun, render_dataset, render_view
from ._llvm import ensure_libllvm
from ._mitsuba import (
    SAMPLINGS,
    SHINY_REFLECTIONS,
    TIN_ETA,
    TIN_K,
    TIN_WAVELENGTH_NM,
    MitsubaRenderer,
    RenderSettings,
    mitsuba_variants,
    render_silhouettes,
)

__all__ = [
    "RenderRun",
    "render_dataset",
    "render_view",
    "ensure_libllvm",
    "mitsuba_variants",
    "SAMPLINGS",
    "TIN_WAVELENGTH_NM",
    "TIN_ETA",
    "TIN_K",
    "SHINY_REFLECTIONS",
    "RenderSettings",
    "MitsubaRenderer",
    "render_silhouettes",
]
