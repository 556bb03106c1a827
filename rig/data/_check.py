"""Checks of a dataset folder before anything is estimated or scored from it, in one place.

Every problem is raised as :class:`rig.core.DatasetError` with a one-line message that names the
file and what is wrong with it.  :func:`check_dataset` verifies what a pipeline run reads (the
manifest, and every image against it: listed, present, SHA-256, shape = the manifest's window,
16-bit greyscale, values within the camera's bit depth), before a single trial is estimated;
:func:`check_truth` what scoring reads.  :func:`clear_dataset` is the clean-up before a dataset is
replaced (``rig render --force``): it removes only what the rig wrote.  The format is
docs/dataset-format.md.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import cv2
import numpy as np

from rig.core import ComponentSpec, DatasetError, RigSpec, SpecError, printable, remove_temporaries, validation_reason

from ._checkpoint import remove_checkpoints
from ._format import SCHEMA_VERSION, sha256_file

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
]

MAX_JSON_BYTES = 256 << 20  # a manifest of 10^5 views is ~20 MB; beyond this it is not ours


# keys of truth.json (rig.data.truth_payload): none may appear in what the pipeline reads
TRUTH_KEYS = frozenset(
    {
        "offset_x_mm",
        "offset_z_mm",
        "rotation_rad",
        "true_angles_rad",
        "true_angle_rad",
        "shaft_angles_rad",
        "shaft_angle_rad",
        "runout_mm",
        "tips_mm",
        "tip_mm",
        "axes",
        "plane_a_crossings_mm",
        "pin_draws",
        "tip_center_uv",
        "tip_bottom_uv",
        "edges_L_uv",
        "tip_center_uv_distorted",
        "tip_bottom_uv_distorted",
        "edges_L_uv_distorted",
        "silhouette_lines_uv",
        "edges_L_free",
        "truth",
    }
)


# files the rig writes into a dataset folder besides the images the manifest lists
OWN_FILES = ("manifest.json", "truth.json", "score.json")


OWN_PATTERNS = ("estimates-*.json",)


def read_json(path: str | os.PathLike) -> dict:
    """A JSON object from a file, or a one-line DatasetError naming the file.

    Parameters
    ----------
    path : str or path-like
        A JSON file the rig wrote (a manifest, truth.json, estimates), at most 256 MiB.

    Returns
    -------
    dict
        The file's top-level object.

    Raises
    ------
    DatasetError
        The file is missing (or a folder), too large, not UTF-8, not JSON (the line and column are
        named), nested too deeply, or not a JSON object.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.core import DatasetError
    >>> from rig.data import read_json
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "score.json"
    ...     _ = path.write_text('{"methods": {}}')
    ...     print(read_json(path))
    ...     _ = path.write_text("[1, 2]")
    ...     try:
    ...         read_json(path)
    ...     except DatasetError as exc:
    ...         print(str(exc).split(": ", 1)[1])
    {'methods': {}}
    expected a JSON object, got list
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: not found" + (" (a folder)" if path.is_dir() else ""))
    size = path.stat().st_size
    if size > MAX_JSON_BYTES:
        raise DatasetError(f"{path}: {size} bytes is too large (limit {MAX_JSON_BYTES}); not a rig file")
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{path}: not UTF-8 text (byte {exc.start}): not a JSON file") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: malformed JSON (line {exc.lineno} column {exc.colno}: {exc.msg})") from None
    except RecursionError:
        raise DatasetError(f"{path}: malformed JSON (nested too deeply)") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def check_schema(path: Path, data: dict) -> None:
    """Refuse a file without a schema_version this rig reads.

    Parameters
    ----------
    path : pathlib.Path
        The file, for the message.
    data : dict
        Its content.

    Raises
    ------
    DatasetError
        ``schema_version`` is missing or not a whole number, newer than
        :data:`rig.data.SCHEMA_VERSION`, or below 1.

    Examples
    --------
    >>> from pathlib import Path
    >>> from rig.core import DatasetError
    >>> from rig.data import SCHEMA_VERSION, check_schema
    >>> check_schema(Path("set/manifest.json"), {"schema_version": SCHEMA_VERSION})
    >>> try:
    ...     check_schema(Path("set/manifest.json"), {"schema_version": SCHEMA_VERSION + 1})
    ... except DatasetError as exc:
    ...     print("newer than this rig reads" in str(exc))
    True
    """
    version = data.get("schema_version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise DatasetError(f"{path}: schema_version: missing or not a whole number (got {version!r})")
    if version > SCHEMA_VERSION:
        raise DatasetError(
            f"{path}: schema_version {version} is newer than this rig reads ({SCHEMA_VERSION}); "
            f"use the rig that wrote it or a newer one"
        )
    if version < 1:
        raise DatasetError(f"{path}: schema_version {version} is not a known version")


def _find_truth(obj, where: str = "") -> str | None:
    """Where the first truth key sits in a JSON value ("" for none)."""
    if isinstance(obj, dict):
        for key, value in obj.items():
            at = f"{where}.{key}" if where else str(key)
            if key in TRUTH_KEYS:
                return at
            found = _find_truth(value, at)
            if found:
                return found
    elif isinstance(obj, list):
        for i, value in enumerate(obj):
            found = _find_truth(value, f"{where}[{i}]")
            if found:
                return found
    return None


def _finite_numbers(value, n: int | None = None) -> bool:
    if not isinstance(value, list) or (n is not None and len(value) != n):
        return False
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)


def _inside(folder: Path, name) -> bool:
    """A relative path that stays inside the folder (no absolute path, no ``..``)."""
    if not isinstance(name, str) or not name or os.path.isabs(name):
        return False
    return ".." not in Path(name).parts


def check_manifest(folder: str | os.PathLike, manifest: dict | None = None) -> dict:
    """The manifest of a dataset folder, checked for what a pipeline run reads; images not opened.

    Checked: the schema version, that no key of truth.json (:data:`rig.data.TRUTH_KEYS`) appears
    anywhere in it, the tables and lists it must hold, ``complete``, the component and rig specs
    in ``settings``, the calibration's numbers, at least 2 finite commanded angles, the image
    window, bit depth and levels, one pin name per pin, and per trial one image path inside the
    folder per commanded angle, each trial once, as many trials as ``settings.trials`` says.

    Parameters
    ----------
    folder : str or path-like
        The dataset folder (it must hold ``manifest.json``).
    manifest : dict, optional
        The manifest already read (default: read ``folder/manifest.json``).

    Returns
    -------
    dict
        The manifest.

    Raises
    ------
    DatasetError
        Not a dataset folder, malformed or incomplete manifest, a newer schema, ground truth in
        the manifest, or views that disagree with the commanded angles; the message names
        ``manifest.json`` and the field (``views[0]``, ``calibration.focal_length_mm``, ...).

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from rig.core import DatasetError
    >>> from rig.data import check_manifest
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     leaky = {"schema_version": 1, "views": [{"trial": 0, "files": [], "tips_mm": [[0.0, -5.0, 8.0]]}]}
    ...     _ = (Path(folder) / "manifest.json").write_text(json.dumps(leaky))
    ...     try:
    ...         check_manifest(folder)
    ...     except DatasetError as exc:
    ...         print(str(exc).split("; ")[0].split("manifest.json: ")[1])
    carries ground truth (views[0].tips_mm)
    """

    folder = Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"{folder}: " + ("is a file, not a dataset folder" if folder.exists() else "no such folder"))
    path = folder / "manifest.json"
    if not path.is_file():
        raise DatasetError(f"{path}: not found: not a dataset folder")
    m = read_json(path) if manifest is None else manifest
    check_schema(path, m)
    found = _find_truth(m)
    if found:
        raise DatasetError(
            f"{path}: carries ground truth ({printable(found)}); the pipeline must never see it: truth "
            f"belongs in truth.json only"
        )
    for key, kind in (
        ("settings", dict),
        ("calibration", dict),
        ("commanded_deg", list),
        ("image", dict),
        ("pins", list),
        ("views", list),
        ("checksums", dict),
    ):
        if not isinstance(m.get(key), kind):
            raise DatasetError(f"{path}: {key}: missing or not a {'table' if kind is dict else 'list'}")
    if m.get("complete") is not True:
        raise DatasetError(f"{path}: incomplete (an interrupted render?); rerun rig render to finish it")
    for key, model in (("component", ComponentSpec), ("rig", RigSpec)):
        try:
            model.model_validate(m["settings"].get(key))
        except Exception as exc:  # noqa: BLE001 - pydantic's ValidationError, reported in one line
            errors = getattr(exc, "errors", None)
            field, reason = validation_reason(errors()[0], model) if errors else ("", str(exc))
            raise DatasetError(
                str(SpecError(path, f"settings.{key}" + (f".{field}" if field else ""), reason))
            ) from None
    cal = m["calibration"]
    for key, n in (
        ("focal_length_mm", None),
        ("pixel_pitch_mm", None),
        ("axis_distance_mm", None),
        ("principal_point_px", 2),
        ("axis_tilt_rad", 2),
        ("distortion", 5),
    ):
        value = cal.get(key, [0.0] * 5 if key == "distortion" else None)
        ok = _finite_numbers(value, n) if n else _finite_numbers([value]) and value > 0
        if not ok:
            raise DatasetError(
                f"{path}: calibration.{key}: expected "
                + (f"{n} finite numbers" if n else "a positive number")
                + f" (got {value!r:.60})"
            )
    commanded = m["commanded_deg"]
    if not _finite_numbers(commanded) or len(commanded) < 2:
        raise DatasetError(f"{path}: commanded_deg: needs at least 2 finite angles, deg (got {commanded!r:.60})")
    image = m["image"]
    window = image.get("window_px")
    if not (
        isinstance(window, list)
        and len(window) == 4
        and all(isinstance(v, int) and not isinstance(v, bool) for v in window)
        and window[2] > 0
        and window[3] > 0
    ):
        raise DatasetError(f"{path}: image.window_px: expected [x0, y0, width, height], whole pixels (got {window!r})")
    if image.get("bit_depth") not in (8, 12, 16):
        raise DatasetError(f"{path}: image.bit_depth: expected 8, 12 or 16 (got {image.get('bit_depth')!r})")
    levels = [image.get("black_level_dn"), image.get("background_dn")]
    if not _finite_numbers(levels) or not levels[1] > levels[0]:
        raise DatasetError(
            f"{path}: image: black_level_dn and background_dn must be finite with background above black (got {levels})"
        )
    n_pins = len(m["settings"]["component"]["pins"])
    if len(m["pins"]) != n_pins:
        raise DatasetError(f"{path}: pins: {len(m['pins'])} names for the component's {n_pins} pins")
    seen = set()
    for i, entry in enumerate(m["views"]):
        if (
            not isinstance(entry, dict)
            or not isinstance(entry.get("files"), list)
            or isinstance(entry.get("trial"), bool)
            or not isinstance(entry.get("trial"), int)
        ):
            raise DatasetError(f"{path}: views[{i}]: expected {{trial, files}}")
        if entry["trial"] in seen:
            raise DatasetError(f"{path}: views[{i}]: trial {entry['trial']} is listed twice")
        seen.add(entry["trial"])
        if len(entry["files"]) != len(commanded):
            raise DatasetError(
                f"{path}: views[{i}]: trial {entry['trial']} lists {len(entry['files'])} images "
                f"for {len(commanded)} commanded angles"
            )
        bad = next((n for n in entry["files"] if not _inside(folder, n)), None)
        if bad is not None:
            raise DatasetError(f"{path}: views[{i}]: {bad!r} is not a path inside the dataset folder")
    if not m["views"]:
        raise DatasetError(f"{path}: views: no trials")
    trials = m["settings"].get("trials")
    if isinstance(trials, int) and trials != len(m["views"]):
        raise DatasetError(f"{path}: views: {len(m['views'])} trials listed, settings.trials says {trials}")
    return m


def check_image(path: Path, digest: str | None, window, bit_depth: int) -> None:
    """One image against the manifest: listed, present, SHA-256, shape, 16-bit grey, values.

    Parameters
    ----------
    path : pathlib.Path
        The image file.
    digest : str or None
        Its SHA-256 in the manifest's ``checksums`` (None: not listed).
    window : sequence of int
        The manifest's ``image.window_px`` (x0, y0, w, h); the image must be h x w.
    bit_depth : int
        The camera's bits: no value may exceed 2**bit_depth - 1.

    Raises
    ------
    DatasetError
        No checksum, missing, checksum mismatch, not a readable PNG, not one channel, another
        size than the window, not 16-bit, or values beyond the bit depth.
    """

    if digest is None:
        raise DatasetError(f"{path}: has no checksum in the manifest; it cannot be verified")
    if not path.is_file():
        raise DatasetError(f"{path}: missing (listed in the manifest)")
    if sha256_file(path) != digest:
        raise DatasetError(f"{path}: does not match its SHA-256 in the manifest (truncated or modified)")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DatasetError(f"{path}: not a readable PNG")
    width, height = window[2], window[3]
    if image.ndim != 2:
        raise DatasetError(f"{path}: has {image.shape[2]} channels; dataset images are greyscale")
    if image.shape != (height, width):
        raise DatasetError(
            f"{path}: is {image.shape[1]}x{image.shape[0]} px; the manifest's window is {width}x{height}"
        )
    if image.dtype != np.uint16:
        bits = 8 * image.dtype.itemsize
        raise DatasetError(f"{path}: is {'an' if bits == 8 else 'a'} {bits}-bit PNG; dataset images are 16-bit")
    top = int(image.max())
    if top > 2**bit_depth - 1:
        raise DatasetError(
            f"{path}: holds values up to {top}, above the {bit_depth}-bit camera's "
            f"{2**bit_depth - 1} (image.bit_depth in the manifest)"
        )


def check_dataset(folder: str | os.PathLike) -> dict:
    """The manifest of a dataset whose every image has been verified, ready for the pipeline.

    :func:`check_manifest`, then every image the views list: listed in ``checksums``, present,
    matching its SHA-256, a 16-bit single-channel PNG of the window's size with no value above
    the bit depth's top code.

    Parameters
    ----------
    folder : str or path-like
        The dataset folder.

    Returns
    -------
    dict
        The manifest (as read).

    Raises
    ------
    DatasetError
        One line: the file and the problem (any of :func:`check_manifest`'s, or an image's).

    Examples
    --------
    A one-trial dataset of two 4 x 3 px views, written by hand:

    >>> import tempfile
    >>> from dataclasses import asdict
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from rig.core import DatasetError, load_component, load_rig, round_trip, write_bytes_atomic, write_json_atomic
    >>> from rig.data import check_dataset, image_path, png_bytes, sha256_file
    >>> from rig.sim import rig_calibration
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> image = png_bytes(np.full((3, 4), 3276, np.uint16))
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     files = [image_path(0, k) for k in range(2)]
    ...     sums = {n: sha256_file(write_bytes_atomic(Path(folder) / n, image)) for n in files}
    ...     _ = write_json_atomic(Path(folder) / "manifest.json", {
    ...         "schema_version": 1, "complete": True, "pins": ["P1", "P2"], "commanded_deg": [0.0, 90.0],
    ...         "settings": {"component": part.model_dump(mode="json"), "rig": rig.model_dump(mode="json")},
    ...         "calibration": round_trip(asdict(rig_calibration(rig))), "views": [{"trial": 0, "files": files}],
    ...         "image": {"window_px": [0, 0, 4, 3], "bit_depth": 12, "black_level_dn": 0.0, "background_dn": 3276.0},
    ...         "checksums": sums})
    ...     print(check_dataset(folder)["pins"])
    ...     _ = (Path(folder) / files[1]).write_bytes(image[:-4])  # truncated
    ...     try:
    ...         check_dataset(folder)
    ...     except DatasetError as exc:
    ...         print(str(exc).split(": ")[1])
    ['P1', 'P2']
    does not match its SHA-256 in the manifest (truncated or modified)
    """
    folder = Path(folder)
    m = check_manifest(folder)
    window, bits = m["image"]["window_px"], m["image"]["bit_depth"]
    for entry in m["views"]:
        for name in entry["files"]:
            check_image(folder / name, m["checksums"].get(name), window, bits)
    return m


def check_truth(folder: str | os.PathLike, manifest: dict | None = None) -> dict:
    """truth.json of a dataset, checked against its manifest (when given) for what scoring reads.

    Parameters
    ----------
    folder : str or path-like
        The dataset folder (it must hold ``truth.json``).
    manifest : dict, optional
        The checked manifest beside it: the truth must hold the same trials and pin names.

    Returns
    -------
    dict
        The truth, as read.

    Raises
    ------
    DatasetError
        No truth.json, not a JSON object, a schema this rig does not read, no trials, a trial
        without its index or its (N, 3) finite ``tips_mm``, or (with ``manifest``) other trials
        or pins than the manifest's.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np
    >>> from rig.core import DatasetError, load_component, load_rig, write_json_atomic
    >>> from rig.data import check_truth, truth_payload
    >>> truth = truth_payload(load_component("table1-2pin"), load_rig("default"), np.deg2rad([0.0, 90.0]), 0, 1)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     _ = write_json_atomic(f"{folder}/truth.json", truth)
    ...     print(len(check_truth(folder)["trials"][0]["tips_mm"]))
    ...     try:
    ...         check_truth(folder, {"pins": ["P1", "P2"], "views": [{"trial": 0}, {"trial": 1}]})
    ...     except DatasetError as exc:
    ...         print(str(exc).split(": ")[1])
    2
    does not belong to the manifest beside it (trials or pins differ)
    """
    path = Path(folder) / "truth.json"
    if not path.is_file():
        raise DatasetError(f"{path}: not found: nothing to score against")
    truth = read_json(path)
    check_schema(path, truth)
    trials = truth.get("trials")
    if not isinstance(trials, list) or not trials:
        raise DatasetError(f"{path}: trials: missing or empty")
    n_pins = len(truth.get("pins") or [])
    for i, t in enumerate(trials):
        tips = t.get("tips_mm") if isinstance(t, dict) else None
        if (
            not isinstance(t, dict)
            or isinstance(t.get("trial"), bool)
            or not isinstance(t.get("trial"), int)
            or not isinstance(tips, list)
            or len(tips) != n_pins
            or not all(_finite_numbers(p, 3) for p in tips)
        ):
            raise DatasetError(f"{path}: trials[{i}]: expected trial and tips_mm ({n_pins} x 3 finite mm)")
    if manifest is not None:
        listed = sorted(e["trial"] for e in manifest["views"])
        have = sorted(t["trial"] for t in trials)
        if listed != have or truth.get("pins") != manifest.get("pins"):
            raise DatasetError(f"{path}: does not belong to the manifest beside it (trials or pins differ)")
    return truth


def check_estimates(path: str | os.PathLike, truth: dict) -> dict:
    """An estimates-METHOD.json, checked for what scoring reads: its trials are the truth's.

    Parameters
    ----------
    path : str or path-like
        The estimates file (written by ``rig estimate``).
    truth : dict
        The checked truth (:func:`check_truth`).

    Returns
    -------
    dict
        The estimates, as read.

    Raises
    ------
    DatasetError
        Not a JSON object with ``method`` and ``trials``, or a trial that truth.json does not
        hold.

    Examples
    --------
    >>> import tempfile
    >>> from rig.core import DatasetError, write_json_atomic
    >>> from rig.data import check_estimates
    >>> truth = {"trials": [{"trial": 0}, {"trial": 1}]}
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = write_json_atomic(f"{folder}/estimates-joint.json", {"method": "joint", "trials": [{"trial": 1}]})
    ...     print(check_estimates(path, truth)["method"])
    ...     _ = write_json_atomic(path, {"method": "joint", "trials": [{"trial": 5}]})
    ...     try:
    ...         check_estimates(path, truth)
    ...     except DatasetError as exc:
    ...         print(str(exc).split(": ", 1)[1])
    joint
    trials[0]: not a trial of truth.json
    """
    path = Path(path)
    est = read_json(path)
    if not isinstance(est.get("trials"), list) or not isinstance(est.get("method"), str):
        raise DatasetError(f"{path}: expected method and trials (written by rig estimate)")
    known = {t["trial"] for t in truth["trials"]}
    for i, t in enumerate(est["trials"]):
        if not isinstance(t, dict) or t.get("trial") not in known:
            raise DatasetError(f"{path}: trials[{i}]: not a trial of truth.json")
    return est


def refuse_dataset_file(target: str | os.PathLike | None, folder: str | os.PathLike) -> None:
    """Refuse an output path that is one of a dataset's own files (its manifest, truth or an image).

    Parameters
    ----------
    target : str or path-like or None
        The output path asked for (None: nothing to check).
    folder : str or path-like
        The dataset folder.

    Raises
    ------
    DatasetError
        ``target`` is the dataset's manifest.json or truth.json, or inside its images.

    Examples
    --------
    >>> from rig.core import DatasetError
    >>> from rig.data import refuse_dataset_file
    >>> refuse_dataset_file("set/estimates-joint.json", "set")  # beside the dataset: fine
    >>> refuse_dataset_file(None, "set")
    >>> try:
    ...     refuse_dataset_file("set/truth.json", "set")
    ... except DatasetError as exc:
    ...     print(str(exc).split("truth.json ", 1)[1])
    would overwrite the dataset's truth.json; choose another output path
    """
    if target is None:
        return
    folder, target = Path(folder).resolve(), Path(target).resolve()
    if target.parent == folder and target.name in ("manifest.json", "truth.json"):
        raise DatasetError(f"{target} would overwrite the dataset's {target.name}; choose another output path")
    if (folder / "images") in target.parents:
        raise DatasetError(f"{target} is inside the dataset's images; choose another output path")


def _own_names(folder: Path, manifest: dict) -> set[str]:
    names = set(OWN_FILES)
    for pattern in OWN_PATTERNS:
        names |= {p.name for p in folder.glob(pattern)}
    for entry in manifest.get("views") or []:
        names |= {n for n in (entry.get("files") or []) if _inside(folder, n)} if isinstance(entry, dict) else set()
    names |= {n for n in (manifest.get("checksums") or {}) if _inside(folder, n)}
    return names


def clear_dataset(folder: str | os.PathLike) -> tuple[list[str], list[str]]:
    """Remove the dataset in ``folder`` before it is replaced (``rig render --force``): only what the rig wrote.

    Removed: manifest.json, truth.json, score.json, estimates-*.json, the images the old
    manifest lists (then the image folders left empty), the estimate runs' checkpoints
    (``.NAME-KEY.partial/``) and the temporaries a killed writer left.  Anything else stays.

    Parameters
    ----------
    folder : str or path-like
        The dataset folder (one without a manifest loses only the rig's fixed names).

    Returns
    -------
    removed, kept : list of str
        Relative paths (sorted) of the files removed and of the files left in the folder.

    Raises
    ------
    DatasetError
        The old manifest cannot be read, so which files are ours is unknown.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from rig.data import clear_dataset, image_path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     d = Path(folder)
    ...     (d / image_path(0, 0)).parent.mkdir(parents=True)
    ...     _ = (d / image_path(0, 0)).write_bytes(b"png")
    ...     _ = (d / "notes.txt").write_text("mine")
    ...     manifest = {"schema_version": 1, "views": [{"trial": 0, "files": [image_path(0, 0)]}], "checksums": {}}
    ...     _ = (d / "manifest.json").write_text(json.dumps(manifest))
    ...     _ = (d / "estimates-joint.json").write_text("{}")
    ...     removed, kept = clear_dataset(d)
    ...     print(removed, kept, (d / "images").exists())
    ['estimates-joint.json', 'images/trial_0000/view_00.png', 'manifest.json'] ['notes.txt'] False
    """
    folder = Path(folder)
    path = folder / "manifest.json"
    manifest = {}
    if path.exists():
        try:
            manifest = read_json(path)
            check_schema(path, manifest)
        except DatasetError as exc:
            raise DatasetError(
                f"{exc}; only a dataset whose manifest can be read is replaced (the rig must know "
                f"which files are its own): move the folder away by hand"
            ) from None

    removed = [str(p.relative_to(folder)) for p in remove_checkpoints(folder) + remove_temporaries(folder, True)]
    for name in sorted(_own_names(folder, manifest)):
        target = folder / name
        if target.is_file() or target.is_symlink():
            target.unlink()
            removed.append(name)
    images = folder / "images"
    dirs = [p for p in images.rglob("*") if p.is_dir() and not p.is_symlink()] + [images] if images.is_dir() else []
    for d in sorted(dirs, key=lambda p: -len(p.parts)):  # deepest first: a folder emptied by its children goes too
        if not any(d.iterdir()):
            d.rmdir()
    kept = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() or p.is_symlink())
    return sorted(removed), kept
