"""Report layer: one static, self-contained HTML page of a dataset or a sweep."""

from ._build import build_report, write_report
from ._common import Report, failure_section, provenance_section, reason_of, reason_table, specs_details
from ._dataset import ENVELOPE_STAGES, OPEN_PINS, POSE_STAGES, dataset_report, stage_medians
from ._html import CSS, IMAGE_CHECK, definitions, esc, fmt, image, num, page, paragraph, section, table, text_cell
from ._occlusion import CHECK_KEYS, PAYLOAD_KEYS, commanded_view_verdicts, load_occlusion, occlusion_section
from ._plots import error_vs_axis_png, pitch_histogram_png, tip_errors_png
from ._sweep import NUMERIC_AXES, OCCLUSION_COMPONENTS, TIMING_COLUMNS, load_sweep_outputs, sweep_report, varied_axes

__all__ = [
    "build_report",
    "write_report",
    "Report",
    "reason_of",
    "reason_table",
    "failure_section",
    "specs_details",
    "provenance_section",
    "POSE_STAGES",
    "ENVELOPE_STAGES",
    "OPEN_PINS",
    "stage_medians",
    "dataset_report",
    "CSS",
    "IMAGE_CHECK",
    "esc",
    "fmt",
    "num",
    "text_cell",
    "table",
    "image",
    "section",
    "paragraph",
    "definitions",
    "page",
    "PAYLOAD_KEYS",
    "CHECK_KEYS",
    "load_occlusion",
    "commanded_view_verdicts",
    "occlusion_section",
    "tip_errors_png",
    "error_vs_axis_png",
    "pitch_histogram_png",
    "NUMERIC_AXES",
    "TIMING_COLUMNS",
    "OCCLUSION_COMPONENTS",
    "load_sweep_outputs",
    "varied_axes",
    "sweep_report",
]
