"""Evaluation layer: the pipeline run on a dataset's images (never its truth), and the scores.

It runs without a renderer: it imports :mod:`rig.data`, :mod:`rig.sim`, :mod:`rig.core` and
:mod:`pipeline`, never :mod:`rig.render`.
"""

from ._envelope import (
    ANGLE_SOURCES,
    ENVELOPES,
    HEADLINE_ENVELOPE,
    correction_at_shaft_zero,
    envelope_trial,
    estimate_envelope_dataset,
    row_pitch_mm,
    score_envelope,
)
from ._estimate import (
    TIMING_FIELDS,
    assess_fit,
    estimate_dataset,
    estimate_trial,
    estimates_path,
    fit_trial,
    load_manifest,
    manifest_calibration,
    manifest_specs,
    open_dataset,
    score_estimates,
    view_features,
    without_timings,
)
from ._estimators import ESTIMATORS, run_estimator
from ._failures import REASONS, angle_check, volume_check, volume_limits_mm
from ._model import SECTION_SOURCES, layout_of, part_model
from ._score import abs_stats, max_error_statistic, nan_bounds, pitch_errors
from ._score_dataset import score_dataset

__all__ = [
    "ENVELOPES",
    "ANGLE_SOURCES",
    "HEADLINE_ENVELOPE",
    "correction_at_shaft_zero",
    "estimate_envelope_dataset",
    "envelope_trial",
    "row_pitch_mm",
    "score_envelope",
    "load_manifest",
    "manifest_calibration",
    "manifest_specs",
    "open_dataset",
    "view_features",
    "TIMING_FIELDS",
    "without_timings",
    "estimate_dataset",
    "estimate_trial",
    "assess_fit",
    "fit_trial",
    "score_estimates",
    "estimates_path",
    "ESTIMATORS",
    "run_estimator",
    "REASONS",
    "volume_limits_mm",
    "angle_check",
    "volume_check",
    "SECTION_SOURCES",
    "part_model",
    "layout_of",
    "max_error_statistic",
    "nan_bounds",
    "pitch_errors",
    "abs_stats",
    "score_dataset",
]
