"""One task of a sweep, as a Dask worker runs it: trials of one cell, every method of the cell.

:func:`run_trials` takes the cell's payload (its specs as JSON-able dicts, seed, methods, mode) and
the trial numbers, and returns each trial's rows (one per method) as plain Python values, so nothing
but the installed package is needed on the worker and the results travel back through Dask.

* analytic: :func:`rig.sim.simulate_trial` with ``trial_rng(cell seed, trial)`` for each trial
  (the draws of :func:`rig.harness.run_cell`), then each estimator on all the task's trials at once
  (:func:`rig.harness.solve_trials`, the batched solve of ``rig validate``'s and ``rig simulate``'s
  analytic cells).  The task's time and each method's solve time are shared evenly among its trials.
* rendered: one trial after another, each timed alone: the trial's draws
  (:func:`rig.sim.draw_trial`), its views rendered by :func:`rig.render.render_view` with one
  renderer per worker process and scene, then :func:`rig.evaluate.estimate_trial` per pose method
  and :func:`rig.evaluate.envelope_trial` (exact polygons, the joint fit's angles) for the envelope.
  The images are written by the worker when the payload names a folder.

An exception inside a trial is caught and returned as failed rows carrying the message; a method
that fails alone fails its row only (in analytic mode a fit that fails on one trial fails that
trial's row only, with the message the trial's fit raises alone).
"""

from __future__ import annotations

import os
import socket
import threading
import time
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path

import numpy as np

from rig.core import ComponentSpec, RigSpec, write_bytes_atomic
from rig.data import pipeline_entries, png_bytes
from rig.evaluate import (
    HEADLINE_ENVELOPE,
    envelope_trial,
    estimate_trial,
    layout_of,
    manifest_calibration,
    part_model,
    pitch_errors,
    row_pitch_mm,
)
from rig.harness import solve_trials
from rig.render import MitsubaRenderer, RenderSettings, render_view
from rig.sim import (
    Camera,
    Scenario,
    crop_window,
    describe_scene,
    draw_trial,
    rig_calibration,
    simulate_trial,
    trial_rng,
)

__all__ = ["worker_name", "error_message", "run_trials", "image_path"]

_RENDER_LOCK = threading.Lock()  # one Mitsuba render at a time in a process (a worker may run threads)


_RENDERERS: dict = {}  # scene and settings -> renderer, the most recent few per worker process


_MAX_RENDERERS = 2


def worker_name() -> str:
    """The Dask worker's address, or host:pid outside a worker."""
    try:
        from distributed import get_worker  # deferred: 0.4 s to import; in a worker it is loaded already

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


@lru_cache(maxsize=8)
def _specs(component_json: str, rig_json: str):
    return ComponentSpec.model_validate_json(component_json), RigSpec.model_validate_json(rig_json)


def _finite_or_none(a) -> list:
    """An array as nested lists of floats, None (JSON null) where it has no finite value."""
    a = np.asarray(a, float)
    return [_finite_or_none(row) for row in a] if a.ndim > 1 else [float(x) if np.isfinite(x) else None for x in a]


def _row(method: str, errors_mm: np.ndarray | None = None, error: str = "", reason: str = "", **times) -> dict:
    """One method's row: per-pin errors (N, 3) in frame R, mm (NaN where not estimated), or an error
    (with the estimator's failure code as ``reason`` where it gives one, :data:`rig.evaluate.REASONS`)."""
    row = {
        "method": method,
        "status": "failed" if errors_mm is None else "ok",
        "error": error,
        "reason": reason,
        "max_abs_error_xz_mm": float("nan"),
        "max_abs_error_y_mm": float("nan"),
        "errors_mm": None,
        "pitch_errors_mm": None,
        "features_ms": float("nan"),
        "fit_ms": float("nan"),
        "envelope_ms": float("nan"),
    }
    row.update(times)
    if errors_mm is not None:
        e = np.asarray(errors_mm, float)
        xz, y = np.abs(e[:, [0, 2]]), np.abs(e[:, 1])
        row["max_abs_error_xz_mm"] = float(np.nanmax(xz)) if np.isfinite(xz).any() else float("nan")
        row["max_abs_error_y_mm"] = float(np.nanmax(y)) if np.isfinite(y).any() else float("nan")
        row["errors_mm"] = _finite_or_none(e)
    return row


def error_message(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_trials(payload: dict, trials: list[int]) -> list[dict]:
    """Run trials ``trials`` of the cell described by ``payload`` (built by :func:`rig.sweep._run.cell_payload`).

    Returns
    -------
    list of dict, one per trial in the order given: ``cell``, ``trial``, ``rows`` (one per method:
    ``method``, ``status`` "ok"/"failed", ``error``, ``max_abs_error_xz_mm``, ``max_abs_error_y_mm``,
    ``errors_mm`` (N, 3) or None, ``pitch_errors_mm`` (envelope) or None, ``render_s`` and the stage
    times in ms), ``task_s`` (the trial's time in the worker, s: in analytic mode its share of the
    task's) and ``worker``.
    """
    if payload["mode"] == "rendered":  # seconds per trial: each timed alone
        return [r for t in trials for r in _timed(payload, [t], lambda ts: {ts[0]: _rendered_rows(payload, ts[0])})]
    return _timed(payload, list(trials), lambda ts: _analytic_rows(payload, ts))


def _timed(payload: dict, trials: list[int], run) -> list[dict]:
    """``run(trials)`` (trial -> rows), timed, its failure recorded on every row, as the trials' results."""
    start = time.perf_counter()
    try:
        rows = run(trials)
    except Exception as exc:  # noqa: BLE001 - a failed trial is recorded and the sweep goes on
        rows = {t: [_row(m, error=error_message(exc)) for m in payload["methods"]] for t in trials}
    task_s = (time.perf_counter() - start) / len(trials)
    worker = worker_name()
    results = []
    for t in trials:
        for row in rows[t]:
            row.setdefault("render_s", 0.0)
        results.append({"cell": payload["cell"], "trial": t, "rows": rows[t], "task_s": task_s, "worker": worker})
    return results


def _analytic_rows(payload: dict, trials: list[int]) -> dict[int, list[dict]]:
    component, rig = _specs(payload["component_json"], payload["rig_json"])
    scenario = Scenario.from_specs(component, rig)
    calibration = rig_calibration(rig)
    rows: dict[int, list[dict]] = {}
    sims = {}
    for t in trials:
        try:
            sims[t] = simulate_trial(scenario, trial_rng(payload["seed"], t))
            rows[t] = []
        except Exception as exc:  # noqa: BLE001 - this trial fails, the others go on
            rows[t] = [_row(m, error=error_message(exc)) for m in payload["methods"]]
    simulated = list(sims)
    for method in payload["methods"] if simulated else []:
        try:
            fits, solve_s = solve_trials(scenario, method, [sims[t] for t in simulated], calibration)
        except Exception as exc:  # noqa: BLE001 - this method fails on these trials, the others go on
            for t in simulated:
                rows[t].append(_row(method, error=error_message(exc)))
            continue
        fit_ms = solve_s * 1e3 / len(simulated)
        for j, t in enumerate(simulated):
            if fits.failures[j]:  # the message this trial's fit raises alone
                rows[t].append(_row(method, error=error_message(ValueError(fits.failures[j])), fit_ms=fit_ms))
            elif not np.all(np.isfinite(fits.tips_mm[j])):
                rows[t].append(_row(method, error="non-finite estimate", fit_ms=fit_ms))
            else:
                rows[t].append(_row(method, fits.tips_mm[j] - sims[t].tips_mm, fit_ms=fit_ms))
    return rows


def _renderer(component, rig, settings, pins=None):
    """This process's renderer of the part's scene with these settings (a scene loads once per worker;
    a part with drawn pins once per trial)."""

    # the scene depends on the part (and its drawn pins), the camera, the axis and the tips' height only
    key = (
        component.model_dump_json(),
        rig.camera.model_dump_json(),
        rig.axis.model_dump_json(),
        rig.grip.tip_y_mm,
        settings,
        None if pins is None else np.concatenate([np.asarray(v, float) for v in vars(pins).values()]).tobytes(),
    )
    if key not in _RENDERERS:
        while len(_RENDERERS) >= _MAX_RENDERERS:
            _RENDERERS.pop(next(iter(_RENDERERS)))
        _RENDERERS[key] = MitsubaRenderer(describe_scene(component, rig, pins=pins), settings, None, verbose=False)
    return _RENDERERS[key]


def image_path(images_dir: str, cell: int, trial: int, view: int) -> Path:
    """Where a rendered sweep writes a view: IMAGES/cell_CCCC/trial_TTTT/view_KK.png."""
    return Path(images_dir) / f"cell_{cell:04d}" / f"trial_{trial:04d}" / f"view_{view:02d}.png"


def _store_png(path: Path, dn: np.ndarray) -> None:
    """Write a view's PNG; one already there (from an interrupted run) must be identical."""

    data = png_bytes(dn)
    if path.exists():
        if path.read_bytes() != data:
            raise RuntimeError(f"{path} exists and differs from this render; refusing to overwrite it")
        return
    write_bytes_atomic(path, data)


def _rendered_rows(payload: dict, trial: int) -> list[dict]:
    component, rig = _specs(payload["component_json"], payload["rig_json"])
    seed, cell = payload["seed"], payload["cell"]
    commanded_deg = [float(a) for a in rig.shooting.angles_deg]
    width, height = rig.camera.resolution_px
    window = crop_window(component, rig) if payload["crop"] else (0, 0, width, height)
    d = draw_trial(component, rig, np.deg2rad(commanded_deg), trial_rng(seed, trial))
    truth = {"grip": asdict(d.grip), "shaft_angles_rad": d.shaft_angles_rad, "runout_mm": d.runout_mm}
    settings = RenderSettings(spp=rig.render.spp, sampler=rig.render.sampler)
    camera = Camera.from_spec(rig)
    t0 = time.perf_counter()
    images = []
    with _RENDER_LOCK:
        renderer = _renderer(component, rig, settings, d.pins)
        for k in range(len(commanded_deg)):
            dn, _ = render_view(renderer, rig, camera, truth, window, seed, trial, k)
            images.append(dn)
    render_s = time.perf_counter() - t0
    if payload.get("images_dir"):
        for k, dn in enumerate(images):
            _store_png(image_path(payload["images_dir"], cell, trial, k), dn)

    manifest = pipeline_entries(component, rig, commanded_deg, window)
    calibration = manifest_calibration(manifest)
    model = part_model(component, rig)
    scenario = Scenario.from_specs(component, rig)
    tips = d.tips_mm
    rows = []
    for method in payload["methods"]:
        try:
            if method == "envelope":
                rows.append(_envelope_row(images, manifest, calibration, model, scenario, tips, layout_of(component)))
                continue
            rec = estimate_trial(images, method, manifest, calibration, model, scenario)
        except Exception as exc:  # noqa: BLE001 - this method fails on this trial, the others go on
            rows.append(_row(method, error=error_message(exc)))
            continue
        times = {"features_ms": rec["features_ms"], "fit_ms": rec["fit_ms"]}
        if rec["tips_mm"] is None:
            rows.append(_row(method, error=rec["error"] or "no estimate", reason=rec.get("reason") or "", **times))
        else:
            rows.append(_row(method, np.asarray(rec["tips_mm"], float) - tips, **times))
    for row in rows:
        row["render_s"] = render_s
    return rows


def _envelope_row(images, manifest, calibration, model, scenario, tips, layout) -> dict:
    """The envelope's row: centre errors in x and z (y NaN) and the pitch errors e = k - pitch, mm."""

    rec = envelope_trial(images, manifest, calibration, model, scenario, layout, **HEADLINE_ENVELOPE)
    times = {
        "features_ms": rec["edges_ms_per_image"] * len(images),
        "fit_ms": rec["fit_ms"] or float("nan"),
        "envelope_ms": rec["envelope_ms"],
    }
    if rec["centres_xz_mm"] is None:
        return _row("envelope", error=rec["error"] or "no estimate", reason=rec.get("reason") or "", **times)
    centres = np.asarray(rec["centres_xz_mm"], float)
    errors = np.full(tips.shape, np.nan)  # the envelope has no tip height
    errors[:, [0, 2]] = centres - tips[:, [0, 2]]
    row = _row("envelope", errors, **times)
    pitch = row_pitch_mm(layout.centres_xz)
    if pitch is not None:
        row["pitch_errors_mm"] = _finite_or_none(pitch_errors(layout, centres, pitch))
    return row
