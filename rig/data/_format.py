"""The dataset format on disk: schema version, image paths, image encoding and checksums (docs/dataset-format.md)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import cv2
import numpy as np
import OpenEXR

from rig.core import DatasetError, atomic_path

__all__ = [
    "SCHEMA_VERSION",
    "sha256_file",
    "image_path",
    "png_bytes",
    "read_png",
    "write_exr",
    "read_exr",
    "completed_views",
    "verify_dataset",
]

SCHEMA_VERSION = 1


def sha256_file(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def image_path(trial: int, view: int, suffix: str = ".png") -> str:
    """Path of a view's image relative to the dataset folder."""
    return f"images/trial_{trial:04d}/view_{view:02d}{suffix}"


def png_bytes(dn: np.ndarray) -> bytes:
    """A dataset image (uint16 digital numbers) encoded as PNG."""
    ok, buf = cv2.imencode(".png", dn)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def read_png(path: str | os.PathLike) -> np.ndarray:
    """A dataset image as stored: uint16 digital numbers."""

    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DatasetError(f"{path}: not a readable PNG")
    return image


def write_exr(path: Path, linear: np.ndarray) -> None:
    """A linear render as a float32 single-channel EXR, written atomically."""
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp, OpenEXR.File(header, {"Y": np.ascontiguousarray(linear, np.float32)}) as exr:
        exr.write(str(tmp))


def read_exr(path: str | os.PathLike) -> np.ndarray:
    """The linear render stored by :func:`write_exr`."""
    with OpenEXR.File(str(path)) as exr:
        return np.array(exr.channels()["Y"].pixels)


def completed_views(folder: str | os.PathLike) -> int:
    """Views of a dataset folder whose image the manifest lists with a checksum (0 without a
    readable manifest): what a rerun of ``rig render`` verifies instead of rendering."""
    try:
        manifest = json.loads((Path(folder) / "manifest.json").read_text())
    except (OSError, ValueError):
        return 0
    return sum(name.endswith(".png") for name in manifest.get("checksums", {}))


def verify_dataset(folder: str | os.PathLike) -> list[str]:
    """Problems with a dataset's files (an empty list: every listed image matches its checksum)."""
    folder = Path(folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    problems = []
    for name, digest in manifest["checksums"].items():
        path = folder / name
        if not path.is_file():
            problems.append(f"{name}: missing")
        elif sha256_file(path) != digest:
            problems.append(f"{name}: checksum mismatch")
    listed = {n for v in manifest["views"] for n in v["files"]}
    problems += [f"{n}: not rendered yet" for n in sorted(listed - set(manifest["checksums"]))]
    return problems
