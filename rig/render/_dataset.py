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

import numpy as np

from rig.core import (
    ComponentSpec,
    DatasetError,
    FolderOccupiedError,
    RigSpec,
    folder_lock,
    is_temporary,
    progress_bar,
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
    png_bytes,
    read_json,
    sha256_file,
    truth_payload,
    write_exr,
)
from rig.sim import (
    Camera,
    GripPose,
    background_dn,
    crop_window,
    describe_scene,
    distort_image,
    has_distortion,
    part_to_axis,
    rig_calibration,
    to_digital,
)

from ._mitsuba import MitsubaRenderer, RenderSettings, announce_variant, choose_variant

__all__ = ["RENDER_RETRIES", "render_dataset", "render_view"]

_log = logging.getLogger(__name__)

RENDER_RETRIES = 1  # extra attempts for a view whose render raises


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
    component, rig : specs
    out : folder (created; an existing dataset there is resumed when its settings match)
    trials : number of trials
    commanded_deg : commanded shaft angles, deg
    seed : run seed
    spp : samples per pixel (default: the rig's ``[render]`` table)
    crop : render and store only :func:`rig.sim.crop_window` (its origin is in the manifest)
    exr : also store the linear image as EXR
    variant : Mitsuba variant (default automatic)
    renderer_factory : callable(scene, settings, variant) -> renderer (tests inject failures)
    force : replace a different dataset in ``out``, removing only the rig's own files there

    Returns
    -------
    Path of the manifest.

    Raises
    ------
    DatasetError : the folder holds something else (unless ``force``), or a stored image fails its checksum.
    """

    out = Path(out)
    if trials < 1:
        raise DatasetError(f"trials must be at least 1, got {trials}")
    commanded_deg = [float(a) for a in commanded_deg]
    commanded_rad = np.deg2rad(commanded_deg)
    settings = RenderSettings(spp=spp or rig.render.spp, sampler=rig.render.sampler)
    try:
        settings.check()
    except ValueError as exc:
        raise DatasetError(str(exc)) from None
    width, height = rig.camera.resolution_px
    window = crop_window(component, rig) if crop else (0, 0, width, height)
    requested, variant = variant, choose_variant(variant, verbose=False)  # its note waits for the folder checks
    record = _settings_record(component, rig, commanded_deg, seed, trials, settings, window, exr, variant)

    manifest_path, truth_path = out / "manifest.json", out / "truth.json"
    truth = round_trip(truth_payload(component, rig, commanded_rad, seed, trials))
    manifest = _resume_or_replace(out, round_trip(record), truth, force)
    announce_variant(requested)
    if manifest is None:
        camera = Camera.from_spec(rig)
        cal = rig_calibration(rig)
        include = rig.sensor.calibration_includes_distortion
        manifest = {
            "schema_version": SCHEMA_VERSION,
            "settings": record,
            "calibration": {**asdict(cal), "distortion": list(rig.sensor.distortion) if include else [0.0] * 5},
            "commanded_deg": commanded_deg,
            "image": {
                "window_px": list(window),
                "resolution_px": list(camera.resolution_px),
                "pixel_convention": "pixel i covers [i, i+1); image pixel (i, j) is sensor pixel (x0 + i, y0 + j)",
                "bit_depth": rig.sensor.bit_depth,
                "black_level_dn": rig.sensor.black_level_dn,
                "background_dn": background_dn(rig.sensor),
            },
            "pins": [p.name for p in component.pins],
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
        _render_missing(out, manifest, truth, component, rig, settings, variant, factory, window, seed, exr, progress)
    return manifest_path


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
) -> None:
    """Render every view the manifest has no checksum for, in order, recording each one's checksum
    (and so its completion) in the manifest right after its files are in place; views already
    listed are verified, never rendered again.  A kill between a view's files and its manifest
    entry leaves a view that is not listed: the rerun renders it again, to identical bytes."""

    manifest_path = out / "manifest.json"
    camera = Camera.from_spec(rig)
    renderer = None
    checksums = manifest["checksums"]
    n_views = len(manifest["commanded_deg"])
    jobs = [(t, k) for t in range(len(truth["trials"])) for k in range(n_views)]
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
                bar.update()
                continue
            if renderer is None:
                renderer = factory(describe_scene(component, rig), settings, variant)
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
            bar.update()
    manifest["complete"] = True
    write_json_atomic(manifest_path, manifest)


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
    out the same whichever process renders it and in whatever order."""
    grip = GripPose(**truth_trial["grip"])
    pose = part_to_axis(grip, truth_trial["shaft_angles_rad"][view], truth_trial["runout_mm"][view])
    noise_rng, render_seed = _view_rngs(seed, trial, view)
    linear = _render_view(renderer, pose, window, render_seed, f"trial {trial} view {view}")
    if has_distortion(rig.sensor):
        linear = distort_image(linear, camera, rig.sensor.distortion, window)
    return to_digital(linear, rig.sensor, noise_rng), linear


def _render_view(renderer, pose, window, render_seed: int, label: str) -> np.ndarray:
    """Render one view, retrying a failed render; a view that keeps failing stops the run."""
    for attempt in range(RENDER_RETRIES + 1):
        renderer.set_pose(pose)
        try:
            image = renderer.render(window, render_seed)
        except Exception as exc:  # noqa: BLE001 - a renderer failure is retried, then reported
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
