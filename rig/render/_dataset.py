"""Regression image sets: render a part's trials into a dataset folder, resume, verify.

A dataset (docs/dataset-format.md) is a folder holding

* ``manifest.json``: what the pipeline may know: the specs, the calibration (with the lens
  distortion when the rig's sensor says the calibration includes it), the commanded angles,
  the image window, the sensor's digital scale, the seeds and render settings, the software
  versions and the SHA-256 of every image;
* ``truth.json``: what it must not: per trial the grip pose, true view angles, runout, the true
  pin tips and axes in frame R, and per view the analytic image truth of :func:`rig.sim.view_truth`;
* ``images/trial_TTTT/view_KK.png``: 16-bit PNG of the digital numbers (as the camera delivers
  them, not shifted: a 12-bit camera gives 0..4095); with ``exr`` also ``view_KK.exr``, the
  linear render (after distortion, before noise) as float32.

Trial t draws its grip, angle errors and runout from ``trial_rng(seed, t)`` through
:func:`rig.sim.draw_trial`, as :func:`rig.sim.simulate_trial` does, so rendered trial t is the
analytic trial t of the same seed.
Sensor noise and the renderer's samples have their own streams (spawn keys (t, 1, k) and
(t, 2, k)).  Nothing already in a dataset is rewritten: a rerun with the same settings verifies
completed views by checksum and renders only the missing ones; different settings are refused.
"""

from __future__ import annotations

import logging
import os
from dataclasses import asdict
from pathlib import Path
from typing import NamedTuple

import numpy as np

from rig.core import (
    ComponentSpec,
    DatasetError,
    FolderOccupiedError,
    RigSpec,
    folder_lock,
    is_temporary,
    progress_bar,
    raise_if_stopped,
    remove_temporaries,
    round_trip,
    write_bytes_atomic,
    write_json_atomic,
)
from rig.data import (
    SCHEMA_VERSION,
    check_schema,
    clear_dataset,
    image_path,
    pipeline_entries,
    png_bytes,
    read_json,
    sha256_file,
    truth_payload,
    write_exr,
)
from rig.sim import (
    Camera,
    GripPose,
    crop_window,
    describe_scene,
    distort_image,
    draw_pins,
    has_distortion,
    illuminate,
    part_to_axis,
    pin_rng,
    to_digital,
    trial_rng,
)

from ._mitsuba import MitsubaRenderer, RenderSettings, announce_variant, choose_variant

__all__ = ["RENDER_RETRIES", "RenderRun", "render_dataset", "render_view"]

_log = logging.getLogger(__name__)

RENDER_RETRIES = 1  # extra attempts for a view whose render raises


class RenderRun(NamedTuple):
    """What :func:`render_dataset` did: the manifest's path, the views it rendered and the views of
    an earlier run of the same dataset that it verified and kept (a replaced dataset's are not counted)."""

    manifest: Path
    rendered: int
    verified: int


def _view_rngs(seed: int, trial: int, view: int) -> tuple[np.random.Generator, int]:
    noise = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(trial, 1, view)))
    render_seed = int(np.random.SeedSequence(seed, spawn_key=(trial, 2, view)).generate_state(1)[0])
    return noise, render_seed


def _settings_record(component, rig, commanded_deg, seed, trials, settings, window, exr, variant) -> dict:
    """What makes two runs the same dataset (compared on resume)."""
    return {
        "component": component.model_dump(mode="json"),
        "rig": rig.model_dump(mode="json"),
        "commanded_deg": list(commanded_deg),
        "seed": seed,
        "trials": trials,
        "render": {**asdict(settings), "variant": variant},
        "window_px": list(window),
        "exr": exr,
    }


def render_dataset(
    component: ComponentSpec,
    rig: RigSpec,
    out: str | os.PathLike,
    *,
    trials: int,
    commanded_deg,
    seed: int = 0,
    spp: int | None = None,
    sampling: str = "adaptive",
    crop: bool = True,
    exr: bool = False,
    variant: str | None = None,
    progress: bool = True,
    software: dict | None = None,
    renderer_factory=None,
    force: bool = False,
) -> Path:
    """Render (or resume) the dataset of ``trials`` trials of a part into folder ``out``.

    Parameters
    ----------
    component : rig.core.ComponentSpec
        The part.
    rig : rig.core.RigSpec
        The rig: camera, sensor, grip, shaft and runout models, ``[render]`` settings.
    out : str or os.PathLike
        Folder (created; an existing dataset there is resumed when its settings match).
    trials : int
        Number of trials, at least 1.
    commanded_deg : sequence of float, shape (K,)
        Commanded shaft angles, deg.
    seed : int, optional
        Run seed (trial t draws from ``trial_rng(seed, t)``).
    spp : int, optional
        Samples per pixel (default: the rig's ``[render]`` table).
    sampling : {"adaptive", "full"}, optional
        ``adaptive`` (default): the full count only for the pixels a silhouette may touch, the
        rest from a first pass (:class:`RenderSettings`); ``full``: every pixel. Recorded in the
        manifest's render settings.
    crop : bool, optional
        Render and store only :func:`rig.sim.crop_window` (its origin is in the manifest).
    exr : bool, optional
        Also store the linear image as EXR.
    variant : str, optional
        Mitsuba variant (default automatic).
    progress : bool, optional
        Show a progress bar of the views on stderr (default true).
    software : dict, optional
        Software versions for the manifest (:func:`rig.core.software_versions`).
    renderer_factory : callable, optional
        ``renderer_factory(scene, settings, variant)`` -> a renderer with ``set_pose`` and
        ``render`` (default :class:`MitsubaRenderer`; tests inject failures).
    force : bool, optional
        Replace a different dataset in ``out``, removing only the rig's own files there.

    Returns
    -------
    RenderRun
        ``manifest``, the manifest's path ``out/manifest.json``; ``rendered``, the views rendered
        now; ``verified``, the views an earlier run had finished (checked by checksum, kept).

    Raises
    ------
    rig.core.DatasetError
        Fewer than 1 trial, a view that keeps failing to render, or a stored image that fails its
        checksum.
    rig.core.UsageError
        Render settings the renderer refuses (an spp that is not a square for the sampler, an
        unknown sampling).
    rig.core.FolderOccupiedError
        The folder holds something else (unless ``force``).
    rig.core.FolderBusyError
        Another process is rendering into the same folder.
    rig.core.DiskFullError
        No space left on the device; a rerun with space resumes.
    ValueError
        No usable Mitsuba variant (or the requested one does not start).

    Examples
    --------
    Renders with Mitsuba (seconds per view);
    ``rig render --component dp15 --trials 30 --angles paper --out outputs/dp15-set`` runs it::

        from rig.core import load_component, load_rig
        from rig.render import render_dataset

        run = render_dataset(
            load_component("dp15"), load_rig("default"), "outputs/dp15-set",
            trials=30, commanded_deg=[45.0 * k for k in range(8)],
        )
        run.manifest, run.rendered, run.verified  # outputs/dp15-set/manifest.json, 240, 0
    """

    out = Path(out)
    if trials < 1:
        raise DatasetError(f"trials must be at least 1, got {trials}")
    commanded_deg = [float(a) for a in commanded_deg]
    commanded_rad = np.deg2rad(commanded_deg)
    settings = RenderSettings(spp=spp or rig.render.spp, sampler=rig.render.sampler, sampling=sampling)
    settings.check()
    width, height = rig.camera.resolution_px
    window = crop_window(component, rig) if crop else (0, 0, width, height)
    requested, variant = variant, choose_variant(variant, verbose=False)  # its note waits for the folder checks
    record = _settings_record(component, rig, commanded_deg, seed, trials, settings, window, exr, variant)

    manifest_path, truth_path = out / "manifest.json", out / "truth.json"
    truth = round_trip(truth_payload(component, rig, commanded_rad, seed, trials))
    manifest = _resume_or_replace(out, round_trip(record), truth, force)
    announce_variant(requested)
    if manifest is None:
        manifest = {
            "schema_version": SCHEMA_VERSION,
            "settings": record,
            **pipeline_entries(component, rig, commanded_deg, window),
            "views": [
                {"trial": t, "files": [image_path(t, k) for k in range(len(commanded_deg))]} for t in range(trials)
            ],
            "software": software or {},
            "checksums": {},
            "complete": False,
        }
        write_json_atomic(manifest_path, manifest)
    if not truth_path.exists():
        write_json_atomic(truth_path, truth)

    factory = renderer_factory or (lambda s, st, v: MitsubaRenderer(s, st, v, verbose=False))
    with folder_lock(out, "rig render"):
        # a killed run may have left temporaries beside the images: never listed, removed here
        remove_temporaries(out, recursive=True)
        rendered, verified = _render_missing(
            out, manifest, truth, component, rig, settings, variant, factory, window, seed, exr, progress
        )
    return RenderRun(manifest_path, rendered, verified)


def _render_missing(
    out: Path,
    manifest: dict,
    truth: dict,
    component,
    rig,
    settings,
    variant,
    factory,
    window,
    seed: int,
    exr: bool,
    progress: bool,
) -> tuple[int, int]:
    """Render every view the manifest has no checksum for, in order, recording each one's checksum
    (and so its completion) in the manifest right after its files are in place; views already
    listed are verified, never rendered again.  A kill between a view's files and its manifest
    entry leaves a view that is not listed: the rerun renders it again, to identical bytes.
    Returns (views rendered, views verified)."""

    manifest_path = out / "manifest.json"
    camera = Camera.from_spec(rig)
    renderer, renderer_trial = None, None
    deviates = any(p.deviates for p in component.pins)
    checksums = manifest["checksums"]
    n_views = len(manifest["commanded_deg"])
    jobs = [(t, k) for t in range(len(truth["trials"])) for k in range(n_views)]
    rendered = verified = 0
    order = [n for t, k in jobs for n in [image_path(t, k)] + ([image_path(t, k, ".exr")] if exr else [])]
    with progress_bar(len(jobs), f"render {component.name}", unit="view", enabled=progress) as bar:
        for t, k in jobs:
            names = [image_path(t, k)] + ([image_path(t, k, ".exr")] if exr else [])
            if all(n in checksums for n in names):
                for n in names:
                    if not (out / n).is_file() or sha256_file(out / n) != checksums[n]:
                        raise DatasetError(
                            f"{out / n} is missing or does not match its checksum in the manifest "
                            f"(modified?); refusing to overwrite it"
                        )
                verified += 1
                bar.update()
                continue
            if renderer is None or (deviates and t != renderer_trial):  # drawn pins: each trial its own scene
                pins = draw_pins(component, pin_rng(trial_rng(seed, t))) if deviates else None
                renderer, renderer_trial = factory(describe_scene(component, rig, pins=pins), settings, variant), t
            dn, linear = render_view(renderer, rig, camera, truth["trials"][t], window, seed, t, k)
            _store(out, names[0], png_bytes(dn))
            if exr:
                write_exr(out / names[1], linear)
            for n in names:
                checksums[n] = sha256_file(out / n)
            # listed in view order whatever order the views were finished in: a resumed run's manifest
            # is byte for byte an uninterrupted one's
            manifest["checksums"] = checksums = {n: checksums[n] for n in order if n in checksums}
            write_json_atomic(manifest_path, manifest)
            rendered += 1
            bar.update()
    manifest["complete"] = True
    write_json_atomic(manifest_path, manifest)
    return rendered, verified


def _resume_or_replace(out: Path, record: dict, truth: dict, force: bool) -> dict | None:
    """The manifest of this same dataset already in ``out`` (to resume), or None to start afresh.

    A folder holding anything else is refused, unless ``force``: then only the rig's own files
    are removed (:func:`rig.data.clear_dataset`) and what was removed and what stays is logged."""

    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out}: is a file, not a folder")
    manifest_path, truth_path = out / "manifest.json", out / "truth.json"
    if manifest_path.exists():
        try:
            manifest = read_json(manifest_path)
            check_schema(manifest_path, manifest)
        except DatasetError:
            if force:
                clear_dataset(out)  # raises: it will not guess which files are the rig's
            raise
        old = manifest.get("settings")
        if old != record:
            diff = sorted(k for k in record if (old or {}).get(k) != record.get(k))
            problem = f"{out} holds a different dataset ({', '.join(diff) or 'schema'} differ)"
        elif not isinstance(manifest.get("checksums"), dict):
            problem = f"{manifest_path}: checksums: missing (not a manifest this rig can resume)"
        elif truth_path.exists() and read_json(truth_path) != truth:
            problem = f"{truth_path} differs from this run's truth"
        else:  # the same dataset: every finished view must still be what was written
            for name, digest in manifest["checksums"].items():
                if not (out / name).is_file() or sha256_file(out / name) != digest:
                    raise DatasetError(
                        f"{out / name} is missing or does not match its checksum in the manifest "
                        f"(modified?); refusing to overwrite it"
                    )
            return manifest
    elif out.exists() and any(not is_temporary(p.name) for p in out.iterdir()):
        # (a run killed while writing its first manifest leaves only that temporary: resumed)
        problem = f"{out} is not empty and holds no manifest.json"
    else:
        return None
    if not force:
        raise FolderOccupiedError(f"{problem}; refusing to overwrite it: write to another folder, or replace it")
    removed, kept = clear_dataset(out)
    shown = ", ".join(kept[:5]) + (f" and {len(kept) - 5} more" if len(kept) > 5 else "")
    _log.info(
        "replacing the dataset: removed %d files of the old one in %s%s",
        len(removed),
        out,
        f"; kept {len(kept)} that the rig did not write: {shown}" if kept else "",
    )
    return None


def render_view(
    renderer, rig: RigSpec, camera: Camera, truth_trial: dict, window, seed: int, trial: int, view: int
) -> tuple[np.ndarray, np.ndarray]:
    """One view of one trial as the camera delivers it: (digital numbers uint16, linear float image).

    ``truth_trial`` is the trial's entry of :func:`truth_payload` (as read back from JSON); the
    render and the sensor noise draw from the streams of (seed, trial, view) only, so a view comes
    out the same whichever process renders it and in whatever order.  A render that raises or
    gives non-finite pixels is retried :data:`RENDER_RETRIES` times.

    Parameters
    ----------
    renderer : MitsubaRenderer or similar
        Has ``set_pose(part_to_axis_4x4)`` and ``render(window, seed)`` -> linear (h, w) image.
    rig : rig.core.RigSpec
        The rig: its sensor (distortion, noise, bit depth).
    camera : rig.sim.Camera
        The rig's camera (:meth:`rig.sim.Camera.from_spec`; for the lens distortion).
    truth_trial : dict
        The trial's truth: ``grip``, ``shaft_angles_rad`` (K,), rad, and ``runout_mm`` (K, 2), mm.
    window : tuple of int
        (x0, y0, w, h) of the image, px.
    seed : int
        The run's seed.
    trial, view : int
        The trial and the view, for the random streams and messages.

    Returns
    -------
    dn : ndarray of uint16, shape (h, w)
        Digital numbers as the camera delivers them (not shifted: a 12-bit camera gives 0..4095).
    linear : ndarray of float32, shape (h, w)
        The linear image (after distortion, before noise): background 1, pin 0, unless the rig's
        ``[backlight]`` or vignetting (:func:`rig.sim.illuminate`) shapes the background and its
        glare lifts the pins.

    Raises
    ------
    rig.core.DatasetError
        The view failed to render, or rendered non-finite pixels, on every attempt.

    Examples
    --------
    ``rig render`` calls it per view with a :class:`MitsubaRenderer`; a stand-in renderer that
    sees only the backlight shows the sensor model:

    >>> import numpy as np
    >>> from rig.core import load_component, load_rig, round_trip
    >>> from rig.data import truth_payload
    >>> from rig.render import render_view
    >>> from rig.sim import Camera, background_dn, crop_window
    >>> class Backlight:  # a render of the backlight alone
    ...     def set_pose(self, part_to_axis_m):
    ...         pass
    ...     def render(self, window, seed):
    ...         return np.ones((window[3], window[2]), np.float32)
    >>> component, rig = load_component("table1-2pin"), load_rig("default")
    >>> truth = round_trip(truth_payload(component, rig, np.deg2rad([0.0, 45.0]), 0, 1))
    >>> window = crop_window(component, rig)
    >>> dn, linear = render_view(Backlight(), rig, Camera.from_spec(rig), truth["trials"][0], window, 0, 0, 1)
    >>> dn.dtype, dn.shape == (window[3], window[2]), linear.dtype
    (dtype('uint16'), True, dtype('float32'))
    >>> bool(abs(dn.mean() - background_dn(rig.sensor)) < 1)  # the background level, with noise
    True
    """
    grip = GripPose(**truth_trial["grip"])
    pose = part_to_axis(grip, truth_trial["shaft_angles_rad"][view], truth_trial["runout_mm"][view])
    noise_rng, render_seed = _view_rngs(seed, trial, view)
    linear = _render_view(renderer, pose, window, render_seed, f"trial {trial} view {view}")
    if has_distortion(rig.sensor):
        linear = distort_image(linear, camera, rig.sensor.distortion, window)
    # the backlight's fall-off and texture, vignetting and glare ([backlight], [optics]); none by default
    linear = illuminate(linear, rig, window)
    return to_digital(linear, rig.sensor, noise_rng, window), linear


def _render_view(renderer, pose, window, render_seed: int, label: str) -> np.ndarray:
    """Render one view, retrying a failed render; a view that keeps failing stops the run."""
    for attempt in range(RENDER_RETRIES + 1):
        renderer.set_pose(pose)
        try:
            image = renderer.render(window, render_seed)
        except Exception as exc:  # noqa: BLE001 - a renderer failure is retried, then reported
            raise_if_stopped()  # (a stop that a renderer turned into its own error is no failure to retry)
            if attempt == RENDER_RETRIES:
                raise DatasetError(f"{label} failed to render after {attempt + 1} attempts: {exc}") from exc
            continue
        if np.all(np.isfinite(image)):
            return image
        if attempt == RENDER_RETRIES:
            raise DatasetError(f"{label} rendered non-finite pixels after {attempt + 1} attempts")
    raise AssertionError("unreachable")


def _store(out: Path, name: str, data: bytes) -> None:
    """Write an image that the manifest does not list yet; one already there must be identical."""
    path = out / name
    if path.exists() and path.read_bytes() != data:
        raise DatasetError(
            f"{path} exists, is not in the manifest and differs from this render; refusing to overwrite it"
        )
    write_bytes_atomic(path, data)
