"""The dataset format on disk: schema version, image paths, image encoding and checksums (docs/dataset-format.md)."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np
import OpenEXR

from rig.core import ComponentSpec, DatasetError, RigSpec, atomic_path
from rig.sim import Camera, background_dn, rig_calibration

__all__ = [
    "SCHEMA_VERSION",
    "PIXEL_CONVENTION",
    "pipeline_entries",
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
PIXEL_CONVENTION = "pixel i covers [i, i+1); image pixel (i, j) is sensor pixel (x0 + i, y0 + j)"


def pipeline_entries(component: ComponentSpec, rig: RigSpec, commanded_deg, window_px) -> dict:
    """The manifest's entries that a pipeline run may know, in the manifest's order.

    ``calibration`` (the rig's calibration, with the lens distortion the machine was calibrated to,
    ``rig.sensor.calibrated_distortion``: the true lens, another one, or five zeros),
    ``commanded_deg``, ``image`` (window, resolution, pixel convention, bit depth, black and
    background levels in DN) and ``pins`` (their names).
    :func:`rig.render.render_dataset` writes them into manifest.json, and a rendered sweep hands
    them to the estimators in memory.

    Parameters
    ----------
    component, rig : specs
    commanded_deg : sequence of float
        (K,) commanded shaft angles, deg.
    window_px : (x0, y0, width, height)
        The image's window on the sensor, px.

    Returns
    -------
    dict

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> entries = pipeline_entries(load_component("table1-2pin"), load_rig("default"), [0.0, 45.0], (0, 0, 1280, 960))
    >>> list(entries), entries["image"]["bit_depth"], entries["pins"]
    (['calibration', 'commanded_deg', 'image', 'pins'], 12, ['P1', 'P2'])
    """
    return {
        "calibration": {**asdict(rig_calibration(rig)), "distortion": list(rig.sensor.calibrated_distortion)},
        "commanded_deg": list(commanded_deg),
        "image": {
            "window_px": list(window_px),
            "resolution_px": list(Camera.from_spec(rig).resolution_px),
            "pixel_convention": PIXEL_CONVENTION,
            "bit_depth": rig.sensor.bit_depth,
            "black_level_dn": rig.sensor.black_level_dn,
            "background_dn": background_dn(rig.sensor),
        },
        "pins": [p.name for p in component.pins],
    }


def sha256_file(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes, hex.

    Parameters
    ----------
    path : str or path-like
        The file (read in 1 MiB blocks).

    Returns
    -------
    str
        64 hexadecimal digits, as the manifest's ``checksums`` hold them.

    Raises
    ------
    OSError
        The file cannot be read (FileNotFoundError for a missing one).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.data import sha256_file
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     _ = (Path(folder) / "a.txt").write_bytes(b"abc")
    ...     print(sha256_file(Path(folder) / "a.txt"))
    ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def image_path(trial: int, view: int, suffix: str = ".png") -> str:
    """Path of a view's image relative to the dataset folder.

    Parameters
    ----------
    trial : int
        The trial's index (4 digits, more when needed).
    view : int
        The view's index in commanded order (2 digits).
    suffix : str, optional
        ``.png`` (default) for the digital image, ``.exr`` for the linear render.

    Returns
    -------
    str
        ``images/trial_TTTT/view_KK.SUFFIX``, with ``/`` separators (as the manifest lists it).

    Examples
    --------
    >>> from rig.data import image_path
    >>> image_path(3, 1)
    'images/trial_0003/view_01.png'
    >>> image_path(12, 7, ".exr")
    'images/trial_0012/view_07.exr'
    """
    return f"images/trial_{trial:04d}/view_{view:02d}{suffix}"


def png_bytes(dn: np.ndarray) -> bytes:
    """A dataset image (uint16 digital numbers) encoded as PNG.

    Parameters
    ----------
    dn : (h, w) ndarray of uint16
        Digital numbers as the camera delivers them (a 12-bit camera's 0..4095, not shifted).

    Returns
    -------
    bytes
        A single-channel 16-bit PNG (OpenCV's encoder; the same array gives the same bytes).

    Raises
    ------
    RuntimeError
        OpenCV could not encode the array.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from rig.data import png_bytes, read_png
    >>> dn = np.array([[0, 4095, 65535]], dtype=np.uint16)
    >>> png_bytes(dn)[1:4]
    b'PNG'
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     _ = (Path(folder) / "view_00.png").write_bytes(png_bytes(dn))
    ...     back = read_png(Path(folder) / "view_00.png")
    >>> back.dtype, np.array_equal(back, dn)
    (dtype('uint16'), True)
    """
    ok, buf = cv2.imencode(".png", dn)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def read_png(path: str | os.PathLike) -> np.ndarray:
    """A dataset image as stored: uint16 digital numbers.

    Read with OpenCV's ``IMREAD_UNCHANGED``: the image's own depth and channels are kept (the
    checks of :func:`rig.data.check_dataset` refuse anything but 16-bit greyscale).

    Parameters
    ----------
    path : str or path-like
        A PNG file.

    Returns
    -------
    (h, w) ndarray
        uint16 for a dataset image.

    Raises
    ------
    DatasetError
        The file is missing or not a readable image.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.core import DatasetError
    >>> from rig.data import read_png
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     _ = (Path(folder) / "view_00.png").write_bytes(b"not a PNG")
    ...     try:
    ...         read_png(Path(folder) / "view_00.png")
    ...     except DatasetError as exc:
    ...         print(str(exc).endswith("view_00.png: not a readable PNG"))
    True
    """

    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DatasetError(f"{path}: not a readable PNG")
    return image


def write_exr(path: Path, linear: np.ndarray) -> None:
    """A linear render as a float32 single-channel EXR, written atomically.

    Parameters
    ----------
    path : pathlib.Path
        The file (``view_KK.exr``); its folders are created.
    linear : (h, w) array_like of float
        Radiance relative to the backlight, stored as float32 channel ``Y`` (ZIP compression).

    Raises
    ------
    DiskFullError
        No space left; no partial file is left.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from rig.data import read_exr, write_exr
    >>> linear = np.array([[1.0, 0.5], [0.0, 0.25]], dtype=np.float32)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_exr(Path(folder) / "view_00.exr", linear)
    ...     print(np.array_equal(read_exr(Path(folder) / "view_00.exr"), linear))
    True
    """
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp, OpenEXR.File(header, {"Y": np.ascontiguousarray(linear, np.float32)}) as exr:
        exr.write(str(tmp))


def read_exr(path: str | os.PathLike) -> np.ndarray:
    """The linear render stored by :func:`write_exr`.

    Parameters
    ----------
    path : str or path-like
        An EXR file with a ``Y`` channel.

    Returns
    -------
    (h, w) ndarray of float32

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from rig.data import read_exr, write_exr
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_exr(Path(folder) / "view_00.exr", np.ones((3, 4)))
    ...     back = read_exr(Path(folder) / "view_00.exr")
    >>> back.shape, back.dtype
    ((3, 4), dtype('float32'))
    """
    with OpenEXR.File(str(path)) as exr:
        return np.array(exr.channels()["Y"].pixels)


def completed_views(folder: str | os.PathLike) -> int:
    """Views of a dataset folder whose image the manifest lists with a checksum (0 without a
    readable manifest): what a rerun of ``rig render`` verifies instead of rendering.

    Only the manifest is read (the images are not checked: :func:`verify_dataset` does that).

    Parameters
    ----------
    folder : str or path-like
        A dataset folder, finished or interrupted.

    Returns
    -------
    int
        The number of ``.png`` entries in the manifest's ``checksums`` (EXR files do not count).

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from rig.data import completed_views, image_path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     print(completed_views(folder), end=" ")  # no manifest yet
    ...     checksums = {image_path(0, 0): "0" * 64, image_path(0, 0, ".exr"): "1" * 64}
    ...     _ = (Path(folder) / "manifest.json").write_text(json.dumps({"checksums": checksums}))
    ...     print(completed_views(folder))
    0 1
    """
    try:
        manifest = json.loads((Path(folder) / "manifest.json").read_text())
    except (OSError, ValueError):
        return 0
    return sum(name.endswith(".png") for name in manifest.get("checksums", {}))


def verify_dataset(folder: str | os.PathLike) -> list[str]:
    """Problems with a dataset's files (an empty list: every listed image matches its checksum).

    Parameters
    ----------
    folder : str or path-like
        A dataset folder with a ``manifest.json`` (``checksums`` and ``views``).

    Returns
    -------
    list of str
        One line per problem: ``NAME: missing``, ``NAME: checksum mismatch`` (both for files the
        manifest has a checksum for) and ``NAME: not rendered yet`` (listed in ``views`` without
        a checksum), NAME relative to the folder.

    Raises
    ------
    FileNotFoundError, json.JSONDecodeError, KeyError
        No manifest, or one that is not JSON or lacks ``checksums`` or ``views`` (use
        :func:`rig.data.check_manifest` for a one-line :class:`DatasetError`).

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from rig.core import write_bytes_atomic
    >>> from rig.data import image_path, sha256_file, verify_dataset
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     first = write_bytes_atomic(Path(folder) / image_path(0, 0), b"view 0")
    ...     manifest = {"views": [{"trial": 0, "files": [image_path(0, 0), image_path(0, 1)]}],
    ...                 "checksums": {image_path(0, 0): sha256_file(first)}}
    ...     _ = (Path(folder) / "manifest.json").write_text(json.dumps(manifest))
    ...     print(verify_dataset(folder))
    ...     _ = first.write_bytes(b"edited")
    ...     print(verify_dataset(folder)[0])
    ['images/trial_0000/view_01.png: not rendered yet']
    images/trial_0000/view_00.png: checksum mismatch
    """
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
