"""Data layer: the dataset format on disk, its checks, truth.json and the estimate checkpoints.

The format is docs/dataset-format.md.  It imports :mod:`rig.sim` and :mod:`rig.core`.
"""

from ._check import (
    TRUTH_KEYS,
    check_dataset,
    check_estimates,
    check_manifest,
    check_schema,
    check_truth,
    clear_dataset,
    read_json,
    refuse_dataset_file,
)
from ._checkpoint import Checkpoint, code_digest
from ._format import (
    SCHEMA_VERSION,
    completed_views,
    image_path,
    pipeline_entries,
    png_bytes,
    read_exr,
    read_png,
    sha256_file,
    verify_dataset,
    write_exr,
)
from ._import import IMAGE_SUFFIXES, find_images, import_images, read_camera_image
from ._truth import truth_payload

__all__ = [
    "TRUTH_KEYS",
    "read_json",
    "check_schema",
    "check_manifest",
    "check_dataset",
    "check_truth",
    "check_estimates",
    "refuse_dataset_file",
    "clear_dataset",
    "code_digest",
    "Checkpoint",
    "SCHEMA_VERSION",
    "pipeline_entries",
    "sha256_file",
    "image_path",
    "png_bytes",
    "read_png",
    "write_exr",
    "read_exr",
    "completed_views",
    "verify_dataset",
    "truth_payload",
    "IMAGE_SUFFIXES",
    "find_images",
    "read_camera_image",
    "import_images",
]
