"""The dataset format on disk: 16-bit PNGs that read back exactly, image paths, checksums, and the
verification of a finished or interrupted dataset (verify_dataset, completed_views)."""

import hashlib
import json

import numpy as np
import pytest

from rig.core import DatasetError
from rig.data import completed_views, image_path, png_bytes, read_png, sha256_file, verify_dataset


def _manifest(folder):
    return json.loads((folder / "manifest.json").read_text())


def _write_manifest(folder, manifest):
    (folder / "manifest.json").write_text(json.dumps(manifest))


# --------------------------------------------------------------------------- PNG


@pytest.mark.parametrize(
    "values",
    [
        np.array([[0, 1, 255, 256], [4095, 4096, 32768, 65535]]),  # above 8 bits, the 12-bit top code, 16-bit top
        np.random.default_rng(0).integers(0, 2**16, (37, 53)),  # odd sizes, every byte pattern
        np.full((4, 6), 3276),  # a flat backlight
    ],
    ids=["edge values", "random", "flat"],
)
def test_16_bit_digital_numbers_read_back_exactly(tmp_path, values):
    dn = values.astype(np.uint16)
    path = tmp_path / "view_00.png"
    path.write_bytes(png_bytes(dn))
    back = read_png(path)
    assert back.dtype == np.uint16
    assert back.shape == dn.shape  # one channel, rows x columns
    assert np.array_equal(back, dn)


def test_the_same_image_encodes_to_the_same_bytes(tmp_path):
    """A resumed render compares checksums: encoding must be a function of the pixels alone."""
    dn = np.random.default_rng(1).integers(0, 4096, (24, 40)).astype(np.uint16)
    assert png_bytes(dn) == png_bytes(dn.copy())
    other = dn.copy()
    other[0, 0] ^= 1
    assert png_bytes(other) != png_bytes(dn)


def test_a_file_that_is_not_an_image_is_a_dataset_error(tmp_path):
    (tmp_path / "view_00.png").write_bytes(b"\x89PNG but not really")
    with pytest.raises(DatasetError, match="view_00.png: not a readable PNG"):
        read_png(tmp_path / "view_00.png")
    with pytest.raises(DatasetError, match="missing.png: not a readable PNG"):
        read_png(tmp_path / "missing.png")


def test_image_paths_and_checksums(tmp_path):
    assert image_path(0, 0) == "images/trial_0000/view_00.png"
    assert image_path(12345, 11, ".exr") == "images/trial_12345/view_11.exr"
    data = bytes(range(256)) * 10000  # 2.4 MiB: the digest is of every 1 MiB block read, not the first
    (tmp_path / "a.bin").write_bytes(data)
    assert sha256_file(tmp_path / "a.bin") == hashlib.sha256(data).hexdigest()


# --------------------------------------------------------------------------- verify_dataset, completed_views


def test_a_finished_dataset_verifies_and_counts_every_view(dataset):
    assert verify_dataset(dataset) == []
    assert completed_views(dataset) == 2 * 3


def test_verification_names_a_modified_and_a_missing_image(dataset):
    modified, missing = image_path(0, 1), image_path(1, 2)
    image = read_png(dataset / modified)
    image[0, 0] ^= 1
    (dataset / modified).write_bytes(png_bytes(image))
    (dataset / missing).unlink()
    assert verify_dataset(dataset) == [f"{modified}: checksum mismatch", f"{missing}: missing"]
    assert completed_views(dataset) == 6  # the manifest still lists them: only verification looks at files


def test_an_interrupted_render_has_views_not_rendered_yet(dataset):
    manifest = _manifest(dataset)
    unrendered = [image_path(1, 1), image_path(1, 2)]
    for name in unrendered:
        del manifest["checksums"][name]
        (dataset / name).unlink()
    manifest["complete"] = False
    _write_manifest(dataset, manifest)
    assert completed_views(dataset) == 4
    assert verify_dataset(dataset) == [f"{name}: not rendered yet" for name in unrendered]


def test_exr_files_are_verified_but_not_counted_as_views(dataset):
    manifest = _manifest(dataset)
    exr = image_path(0, 0, ".exr")
    (dataset / exr).write_bytes(b"linear render")
    manifest["checksums"][exr] = sha256_file(dataset / exr)
    _write_manifest(dataset, manifest)
    assert completed_views(dataset) == 6
    assert verify_dataset(dataset) == []
    (dataset / exr).write_bytes(b"another render")
    assert verify_dataset(dataset) == [f"{exr}: checksum mismatch"]


@pytest.mark.parametrize(
    "content", [None, b"", b'{"checksums": {', b"\xff\xfe binary"], ids=["none", "empty", "cut", "binary"]
)
def test_no_views_are_completed_without_a_readable_manifest(tmp_path, content):
    if content is not None:
        (tmp_path / "manifest.json").write_bytes(content)
    assert completed_views(tmp_path) == 0


@pytest.mark.parametrize(
    ("sensor", "told"),
    [
        ({}, [0.0] * 5),
        ({"distortion": (-0.1, 0.05, 0.0, 0.0, 0.0)}, [-0.1, 0.05, 0.0, 0.0, 0.0]),
        ({"distortion": (-0.1, 0.05, 0.0, 0.0, 0.0), "calibration_includes_distortion": False}, [0.0] * 5),
        (
            {"distortion": (-0.1, 0.05, 0.0, 0.0, 0.0), "calibration_distortion": (-0.09, 0.05, 1e-4, 0.0, 0.0)},
            [-0.09, 0.05, 1e-4, 0.0, 0.0],
        ),
    ],
)
def test_the_manifest_tells_the_pipeline_the_lens_as_calibrated(sensor, told):
    from rig.core import SensorSpec, load_component, load_rig
    from rig.data import pipeline_entries

    rig = load_rig("default").model_copy(update={"sensor": SensorSpec(**sensor)})
    entries = pipeline_entries(load_component("table1-2pin"), rig, [0.0], (0, 0, 1280, 960))
    assert entries["calibration"]["distortion"] == told


def test_a_calibrated_lens_beside_an_excluded_calibration_is_refused():
    from pydantic import ValidationError

    from rig.core import SensorSpec

    with pytest.raises(ValidationError, match="calibration_includes_distortion must stay true"):
        SensorSpec(
            distortion=(-0.1, 0.0, 0.0, 0.0, 0.0),
            calibration_includes_distortion=False,
            calibration_distortion=(-0.1, 0.0, 0.0, 0.0, 0.0),
        )
