"""Render layer: Mitsuba 3 scenes, images and rendered datasets.

The only layer that imports mitsuba or drjit, and only inside :mod:`rig.render._mitsuba`, on
first use.  It imports :mod:`rig.data`, :mod:`rig.sim` and :mod:`rig.core`.
"""

from ._dataset import RENDER_RETRIES, render_dataset, render_view
from ._llvm import MIN_LLVM_MAJOR, ensure_libllvm, find_libllvm
from ._mitsuba import (
    NATIVE_SAMPLERS,
    NOMINAL_GRIP,
    RAY_SAMPLERS,
    SAMPLES_PER_BAND,
    VARIANTS,
    MitsubaRenderer,
    RenderSettings,
    choose_variant,
    mitsuba_variants,
    render_silhouettes,
)

__all__ = [
    "RENDER_RETRIES",
    "render_dataset",
    "render_view",
    "MIN_LLVM_MAJOR",
    "find_libllvm",
    "ensure_libllvm",
    "VARIANTS",
    "RAY_SAMPLERS",
    "NATIVE_SAMPLERS",
    "SAMPLES_PER_BAND",
    "mitsuba_variants",
    "choose_variant",
    "RenderSettings",
    "MitsubaRenderer",
    "NOMINAL_GRIP",
    "render_silhouettes",
]
