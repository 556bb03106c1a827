"""Data layer: the dataset format on disk, its checks, truth.json and the estimate checkpoints.

It imports :mod:`rig.sim` and :mod:`rig.core`.
"""

from ._check import (
    MAX_JSON_BYTES,
    OWN_FILES,
    OWN_PATTERNS,
    TRUTH_KEYS,
    check_dataset,
    check_estimates,
    check_image,
    check_manifest,
    check_schema,
    check_truth,
    clear_dataset,
    read_json,
    refuse_dataset_file,
)
from ._checkpoint import Checkpoint, code_digest, remove_checkpoints
from ._format import (
    SCHEMA_VERSION,
    completed_views,
    image_path,
    png_bytes,
    read_exr,
    read_png,
    sha256_file,
    verify_dataset,
    write_exr,
)
from ._truth import truth_payload

__all__ = [
    "MAX_JSON_BYTES",
    "TRUTH_KEYS",
    "OWN_FILES",
    "OWN_PATTERNS",
    "read_json",
    "check_schema",
    "check_manifest",
    "check_image",
    "check_dataset",
    "check_truth",
    "check_estimates",
    "refuse_dataset_file",
    "clear_dataset",
    "code_digest",
    "remove_checkpoints",
    "Checkpoint",
    "SCHEMA_VERSION",
    "sha256_file",
    "image_path",
    "png_bytes",
    "read_png",
    "write_exr",
    "read_exr",
    "completed_views",
    "verify_dataset",
    "truth_payload",
]
