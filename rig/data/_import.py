"""A dataset from a folder of camera images: the manifest, the images as dataset PNGs, checksums, no truth.

The images are a real machine's (or anyone's) mono frames, 8- or 16-bit PNG or TIFF, laid out as
one folder per part (a trial: its images in name order are the views, in the order of the
commanded angles), a single folder of one part's views, or a flat folder named by a pattern
such as ``part{trial}_view{view}.tif``.  Every image is checked before anything is written:
readable, one channel, 8- or 16-bit unsigned, of the window's size, of the container the
camera's bit depth needs (8-bit files for an 8-bit camera, 16-bit files for a 12- or 16-bit
one) and with no value above its top code.  The digital numbers are stored unchanged as the
dataset's 16-bit PNGs (docs/dataset-format.md); the manifest holds what a rendered set's holds
that the pipeline reads (the specs, the calibration of the rig spec, the commanded angles, the
window and the sensor's levels) and, per view, the source file and its SHA-256.  There is no
truth.json: such a dataset is estimated and reported, never scored.
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path

import cv2
import numpy as np

from rig.core import (
    ComponentSpec,
    DatasetError,
    FolderOccupiedError,
    RigSpec,
    folder_lock,
    is_temporary,
    remove_temporaries,
    write_bytes_atomic,
    write_json_atomic,
)

from ._check import clear_dataset
from ._format import SCHEMA_VERSION, image_path, pipeline_entries, png_bytes, sha256_file

__all__ = ["IMAGE_SUFFIXES", "find_images", "read_camera_image", "import_images"]

IMAGE_SUFFIXES = (".png", ".tif", ".tiff")


_log = logging.getLogger(__name__)


_LISTED = 10  # refused images named one per line before the error that counts them


def _natural(name: str) -> list:
    """Sort key that orders ``view_2`` before ``view_10``."""
    return [int(s) if s.isdigit() else s.lower() for s in re.split(r"(\d+)", name)]


def _images_in(folder: Path) -> list[Path]:
    return sorted(
        (
            p
            for p in folder.iterdir()
            if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")
        ),
        key=lambda p: _natural(p.name),
    )


def find_images(images_dir: str | os.PathLike, views: int, pattern: str | None = None) -> list[list[Path]]:
    """Each trial's image files, in view order.

    Parameters
    ----------
    images_dir : str or path-like
        A folder of trial folders (sorted by name; each one's images by name), a folder of one
        trial's images, or (with ``pattern``) a flat folder of every trial's images.
    views : int
        K, the number of commanded angles: every trial must have exactly K images.
    pattern : str, optional
        A file name with ``{trial}`` and ``{view}`` standing for whole numbers
        (``part{trial}_view{view}.png``); trials in the order of their numbers, views too.

    Returns
    -------
    list of list of pathlib.Path
        (T, K) image paths.

    Raises
    ------
    DatasetError
        No such folder, no images, a pattern without both fields, or a trial with another number
        of images than angles.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.data import find_images
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     for t in (1, 2):
    ...         for k in (0, 1, 2):
    ...             _ = (Path(folder) / f"part{t}_view{k}.png").write_bytes(b"")
    ...     found = find_images(folder, 3, "part{trial}_view{view}.png")
    ...     print([[p.name for p in trial] for trial in found][1])
    ['part2_view0.png', 'part2_view1.png', 'part2_view2.png']
    """
    folder = Path(images_dir)
    if not folder.is_dir():
        raise DatasetError(
            f"{folder}: " + ("is a file, not a folder of images" if folder.exists() else "no such folder")
        )
    if pattern is not None:
        if pattern.count("{trial}") != 1 or pattern.count("{view}") != 1:
            raise DatasetError(f"--pattern {pattern!r}: needs {{trial}} and {{view}} once each")
        regex = re.compile(
            re.escape(pattern).replace(r"\{trial\}", r"(?P<trial>\d+)").replace(r"\{view\}", r"(?P<view>\d+)")
        )
        by_trial: dict[int, dict[int, Path]] = {}
        for p in folder.iterdir():
            m = regex.fullmatch(p.name)
            if m and p.is_file():
                by_trial.setdefault(int(m["trial"]), {})[int(m["view"])] = p
        if not by_trial:
            raise DatasetError(f"{folder}: no file matches the pattern {pattern!r}")
        trials = [[v[k] for k in sorted(v)] for _, v in sorted(by_trial.items())]
        labels = [f"trial {t}" for t in sorted(by_trial)]
    else:
        subfolders = sorted((p for p in folder.iterdir() if p.is_dir()), key=lambda p: _natural(p.name))
        loose = _images_in(folder)
        if subfolders and loose:
            raise DatasetError(
                f"{folder}: holds both images and folders; give one folder per part, or one part's images"
            )
        groups = subfolders or [folder]
        trials = [_images_in(g) for g in groups]
        labels = [str(g) for g in groups]
    for label, files in zip(labels, trials):
        if len(files) != views:
            raise DatasetError(
                f"{label}: holds {len(files)} images (png, tif) for {views} commanded angles; one image per angle"
            )
    return trials


def read_camera_image(path: Path, window_px, bit_depth: int) -> np.ndarray:
    """One camera image, checked for the dataset: its digital numbers as uint16.

    Parameters
    ----------
    path : pathlib.Path
        An 8- or 16-bit mono PNG or TIFF (read by OpenCV with ``IMREAD_UNCHANGED``).
    window_px : (x0, y0, w, h)
        Where the images sit on the sensor, px: each must be h x w.
    bit_depth : int
        The camera's bits (the rig's ``sensor.bit_depth``): 8 wants 8-bit files, 12 and 16 want
        16-bit files; no value may pass 2**bit_depth - 1.

    Returns
    -------
    (h, w) ndarray of uint16

    Raises
    ------
    DatasetError
        One line naming the file: unreadable, colour, a float or 32-bit image, another size, a
        container that does not match the bit depth, or values above the top code.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import cv2, numpy as np
    >>> from rig.core import DatasetError
    >>> from rig.data import read_camera_image
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "view_00.tif"
    ...     _ = cv2.imwrite(str(path), np.full((3, 4), 4000, np.uint16))
    ...     print(read_camera_image(path, (0, 0, 4, 3), 12).max())
    ...     try:
    ...         read_camera_image(path, (0, 0, 5, 3), 12)
    ...     except DatasetError as exc:
    ...         print(str(exc).split(": ", 1)[1])
    4000
    is 4x3 px; the window is 5x3 px (--window-px, default the rig's sensor)
    """
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DatasetError(f"{path}: not a readable PNG or TIFF image")
    if image.ndim != 2:
        raise DatasetError(f"{path}: has {image.shape[2]} channels; camera images must be mono (one channel)")
    if image.dtype not in (np.uint8, np.uint16):
        raise DatasetError(f"{path}: is a {image.dtype} image; camera images must be 8- or 16-bit unsigned integers")
    width, height = window_px[2], window_px[3]
    if image.shape != (height, width):
        raise DatasetError(
            f"{path}: is {image.shape[1]}x{image.shape[0]} px; the window is {width}x{height} px "
            f"(--window-px, default the rig's sensor)"
        )
    bits = 8 * image.dtype.itemsize
    if (bits == 8) != (bit_depth == 8):
        raise DatasetError(
            f"{path}: is an {bits}-bit image; the rig's {bit_depth}-bit camera (sensor.bit_depth) "
            f"delivers {'8' if bit_depth == 8 else '16'}-bit files"
            if bits == 8
            else f"{path}: is a {bits}-bit image; the rig's camera is 8-bit (sensor.bit_depth)"
        )
    top = int(image.max())
    if top > 2**bit_depth - 1:
        raise DatasetError(
            f"{path}: holds values up to {top}, above the {bit_depth}-bit camera's {2**bit_depth - 1} "
            f"(sensor.bit_depth; an image scaled to 16 bits must be shifted back)"
        )
    return image.astype(np.uint16)


def import_images(
    images_dir: str | os.PathLike,
    component: ComponentSpec,
    rig: RigSpec,
    commanded_deg,
    out: str | os.PathLike,
    *,
    window_px=None,
    pattern: str | None = None,
    software: dict | None = None,
    force: bool = False,
) -> Path:
    """Make a dataset (no truth) from a folder of camera images; nothing is written if one is refused.

    Parameters
    ----------
    images_dir : str or path-like
        The images (:func:`find_images` gives the layouts).
    component, rig : specs
        The part's nominal model and the rig (calibration, shaft model, sensor levels and bit
        depth) the pipeline is told about.
    commanded_deg : sequence of float
        (K,) the commanded shaft angle of each view, deg, at least 2.
    out : str or path-like
        The dataset folder: new or empty (or, with ``force``, one whose rig files are replaced).
    window_px : (x0, y0, w, h), optional
        Where the images sit on the sensor, px (default the whole sensor).
    pattern : str, optional
        File-name pattern with ``{trial}`` and ``{view}`` for a flat folder.
    software : dict, optional
        Library versions recorded in the manifest.
    force : bool, optional
        Replace what the rig wrote in ``out`` (:func:`rig.data.clear_dataset`), as ``rig render --force``.

    Returns
    -------
    pathlib.Path
        ``out/manifest.json``.

    Raises
    ------
    DatasetError
        A refused image or layout (one line naming the file); with several bad images each is
        logged on its own line and the error counts them.
    FolderOccupiedError
        ``out`` is not empty (without ``force``).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import cv2, numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.data import check_dataset, import_images
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     for k in range(2):
    ...         _ = cv2.imwrite(f"{folder}/view_{k}.tif", np.full((3, 4), 3276, np.uint16))
    ...     manifest = import_images(folder, part, rig, [0.0, 90.0], Path(folder) / "set", window_px=(300, 400, 4, 3))
    ...     print(check_dataset(manifest.parent)["views"][0]["files"], (manifest.parent / "truth.json").exists())
    ['images/trial_0000/view_00.png', 'images/trial_0000/view_01.png'] False
    """
    commanded = [float(a) for a in commanded_deg]
    if len(commanded) < 2:
        raise DatasetError(f"--angles: needs at least 2 commanded angles (got {len(commanded)})")
    width, height = rig.camera.resolution_px
    window = [int(v) for v in (window_px or (0, 0, width, height))]
    if (
        window[2] <= 0
        or window[3] <= 0
        or window[0] < 0
        or window[1] < 0
        or window[0] + window[2] > width
        or (window[1] + window[3] > height)
    ):
        raise DatasetError(f"--window-px {window}: must lie on the rig's {width}x{height} sensor")
    trials = find_images(images_dir, len(commanded), pattern)
    bits = rig.sensor.bit_depth
    problems = []
    for path in (p for files in trials for p in files):  # all checked before anything is written
        try:
            read_camera_image(path, window, bits)
        except DatasetError as exc:
            problems.append(str(exc))
    if len(problems) == 1:
        raise DatasetError(problems[0] + "; nothing written")
    if problems:
        for p in problems[:_LISTED]:
            _log.error("%s", p)
        more = f", the first {_LISTED} above" if len(problems) > _LISTED else ", each above"
        raise DatasetError(f"{images_dir}: {len(problems)} images refused{more}; nothing written")

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out}: is a file, not a folder")
    if out.exists() and any(not is_temporary(p.name) for p in out.iterdir()):
        if not force:
            raise FolderOccupiedError(f"{out} is not empty; refusing to overwrite it: write to another folder")
        clear_dataset(out)
    source = Path(images_dir)
    views = [
        {
            "trial": t,
            "files": [image_path(t, k) for k in range(len(commanded))],
            "sources": [{"file": str(p.relative_to(source)), "sha256": sha256_file(p)} for p in files],
        }
        for t, files in enumerate(trials)
    ]
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "settings": {
            "component": component.model_dump(mode="json"),
            "rig": rig.model_dump(mode="json"),
            "commanded_deg": commanded,
            "trials": len(trials),
            "window_px": window,
            "source": "import",
            "images_dir": str(source),
            "pattern": pattern,
        },
        **pipeline_entries(component, rig, commanded, window),
        "views": views,
        "software": software or {},
        "checksums": {},
        "complete": False,
    }
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out, "rig import"):
        remove_temporaries(out, recursive=True)
        write_json_atomic(out / "manifest.json", manifest)  # lists the images, so --force can clear a killed run
        for entry, files in zip(views, trials):
            for name, path in zip(entry["files"], files):
                dn = read_camera_image(path, window, bits)  # read again: a large set is not held in memory
                manifest["checksums"][name] = sha256_file(write_bytes_atomic(out / name, png_bytes(dn)))
        manifest["complete"] = True
        write_json_atomic(out / "manifest.json", manifest)
    return out / "manifest.json"
