"""Images in, pin positions out: run the pipeline on a dataset folder, and score it against truth.

:func:`estimate_dataset` reads ``manifest.json`` and the images only (never ``truth.json``): it
builds the calibration and the nominal part model from the manifest, normalises each image by the
manifest's black and background levels, extracts the tip features of every view
(:func:`pipeline.features.extract_view`) and runs one pose estimator per trial.  Observations of
hidden or merged pins are withheld through the fit's ``valid`` mask.  :func:`score_dataset` compares
the estimates with ``truth.json``.  Results are written beside the dataset
(``estimates-METHOD.json``, ``score.json``), atomically, never over its images or truth.
"""
from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from pipeline.camera import Calibration
from pipeline.edges import normalise
from pipeline.features import FeatureOptions, PartModel, extract_view, rows_of_interest

from .dataset import read_png
from .score import max_error_statistic
from .simulate import ESTIMATORS, Scenario, run_estimator
from .specs import ComponentSpec, RigSpec


class EstimateError(Exception):
    """A dataset that cannot be estimated or scored as asked (one-line message)."""


def load_manifest(folder: str | Path) -> dict:
    path = Path(folder) / "manifest.json"
    if not path.is_file():
        raise EstimateError(f"{path} not found: not a dataset folder")
    manifest = json.loads(path.read_text())
    if not manifest.get("complete", False):
        raise EstimateError(f"{path} is incomplete (an interrupted render?); rerun rig render to finish it")
    return manifest


def manifest_calibration(manifest: dict) -> Calibration:
    """The calibration the pipeline may use; refuses lens distortion, which the features do not model."""
    cal = dict(manifest["calibration"])
    distortion = cal.pop("distortion", [0.0] * 5)
    if any(abs(float(k)) > 0 for k in distortion):
        raise EstimateError("the manifest's calibration has lens distortion, which rig estimate does not "
                            "undistort yet")
    return Calibration(float(cal["focal_length_mm"]), float(cal["pixel_pitch_mm"]),
                       tuple(float(c) for c in cal["principal_point_px"]), float(cal["axis_distance_mm"]),
                       tuple(float(a) for a in cal["axis_tilt_rad"]))


def manifest_specs(manifest: dict) -> tuple[ComponentSpec, RigSpec]:
    settings = manifest.get("settings", {})
    if "component" not in settings or "rig" not in settings:
        raise EstimateError("manifest.json has no settings.component / settings.rig (the part model)")
    return ComponentSpec.model_validate(settings["component"]), RigSpec.model_validate(settings["rig"])


def part_model(component: ComponentSpec, rig: RigSpec) -> PartModel:
    """The nominal part the pipeline knows: layout, diameters and the grip's tip height."""
    return PartModel(np.asarray(component.layout_xz_mm, float), np.asarray(component.diameters_mm, float),
                     float(rig.grip.tip_y_mm), tuple(p.name for p in component.pins))


def open_dataset(folder: str | Path):
    """What a pipeline run may know of a dataset: (manifest, calibration, component, rig, part model)."""
    manifest = load_manifest(folder)
    component, rig = manifest_specs(manifest)
    return manifest, manifest_calibration(manifest), component, rig, part_model(component, rig)


def view_features(images: list[np.ndarray], manifest: dict, calibration: Calibration, model: PartModel,
                  options: FeatureOptions = FeatureOptions()) -> list:
    """Features of every view of one trial: list of :class:`pipeline.features.ViewFeatures`.

    The nominal part is predicted at each view's commanded shaft angle itself (the layout is the
    gripped part at shaft angle 0), not at its angle from the first view.
    """
    image = manifest["image"]
    x0, y0, w, h = image["window_px"]
    black, background = float(image["black_level_dn"]), float(image["background_dn"])
    commanded = np.deg2rad(np.asarray(manifest["commanded_deg"], float))
    out = []
    for k, img in enumerate(images):
        v0, v1 = rows_of_interest(calibration, model, commanded[k], (x0, y0, w, h), options)
        band = normalise(img[v0 - y0:v1 - y0], black, background)  # only the rows the features read
        out.append(extract_view(band, calibration, model, commanded[k], (x0, v0), options))
    return out


def estimate_dataset(folder: str | Path, method: str, *, options: FeatureOptions = FeatureOptions(),
                     outer_iterations: int = 10) -> dict:
    """Estimate every trial of a dataset with one estimator.

    Parameters
    ----------
    folder : dataset folder (manifest.json and images; truth.json is not read)
    method : one of :data:`rig.simulate.ESTIMATORS`

    Returns
    -------
    dict (the JSON of ``rig estimate``): per trial ``tips_mm`` (N, 3) or null with ``error`` when the
    fit failed, ``valid``/``hidden``/``merged`` (K, N), ``converged``, ``rms_px``, ``features_ms`` and
    ``fit_ms`` (excluding image reading); the observations ``tips_uv`` (K, N, 2) and line-L edges.
    """
    if method not in ESTIMATORS:
        raise EstimateError(f"unknown method '{method}' (choose from {', '.join(ESTIMATORS)})")
    folder = Path(folder)
    manifest, calibration, component, rig, model = open_dataset(folder)
    commanded_deg = np.asarray(manifest["commanded_deg"], float)
    scenario = Scenario.from_specs(component, rig)
    trials = []
    for entry in manifest["views"]:
        images = [read_png(folder / name) for name in entry["files"]]
        record = estimate_trial(images, method, manifest, calibration, model, scenario, options, outer_iterations)
        trials.append({"trial": entry["trial"], **record})
    return {"dataset": str(folder), "method": method, "pins": list(model.names),
            "commanded_deg": commanded_deg.tolist(), "feature_options": {
                "operator": options.edge.operator, "half_window_px": options.edge.half_window_px,
                "band_rows": options.band_rows, "band_gap_rows": options.band_gap_rows},
            "failures": sum(t["tips_mm"] is None for t in trials),
            "median_ms_per_part": float(np.median([t["features_ms"] + t["fit_ms"] for t in trials])),
            "trials": trials}


def estimate_trial(images: list[np.ndarray], method: str, manifest: dict, calibration: Calibration,
                   model: PartModel, scenario: Scenario, options: FeatureOptions = FeatureOptions(),
                   outer_iterations: int = 10) -> dict:
    """Features of one trial's views, then one pose estimator: the record of a trial in
    :func:`estimate_dataset` (without its ``trial`` number).

    Parameters
    ----------
    images : the trial's K images as stored (digital numbers), in view order
    manifest : the dataset's manifest (or one built in memory with the same ``image`` and
        ``commanded_deg`` entries)
    scenario : :meth:`rig.simulate.Scenario.from_specs` of the manifest's specs (the MAP prior)
    """
    commanded_deg = np.asarray(manifest["commanded_deg"], float)
    start = time.perf_counter()
    feats = view_features(images, manifest, calibration, model, options)
    features_ms = (time.perf_counter() - start) * 1e3
    obs = np.stack([f.tips_uv for f in feats])
    valid = np.stack([f.valid for f in feats])
    record = {"valid": valid, "hidden": np.stack([f.hidden for f in feats]),
              "merged": np.stack([f.merged for f in feats]), "tips_uv": obs,
              "edges_L_uv": [f.edges_L_uv for f in feats], "features_ms": features_ms}
    record.update(fit_trial(method, scenario, obs, valid, commanded_deg, calibration, model, outer_iterations))
    return record


def fit_trial(method: str, scenario: Scenario, obs: np.ndarray, valid: np.ndarray, commanded_deg: np.ndarray,
              calibration: Calibration, model: PartModel, outer_iterations: int = 10) -> dict:
    """One pose estimator on one trial's tip observations.

    Parameters
    ----------
    obs : (K, N, 2) tip features, px; valid : (K, N) observations that may enter the fit
    commanded_deg : (K,) commanded shaft angles, deg

    Returns
    -------
    dict with ``views_used`` (K,), ``tips_mm`` (N, 3) or None with ``error``, and on success
    ``converged``, ``rms_px`` and ``view_angles_rad`` (K,) from the first view (NaN for left-out
    views); ``fit_ms`` the fit's time, ms
    """
    commanded = np.deg2rad(commanded_deg)
    unseen = [model.names[p] for p in range(model.n_pins) if not valid[:, p].any()]
    start = time.perf_counter()
    # a later view in which no pin is measurable (all merged or hidden) carries no information
    # on its angle: it is left out of the fit rather than failing the trial
    used = valid.any(axis=1)
    used[0] = True
    record = {"views_used": used}
    try:
        # the MAP prior is built from the scenario's commanded angles: give it the fitted views'
        fitted = replace(scenario, commanded_deg=tuple(commanded_deg[used]))
        fit = run_estimator(method, fitted, obs[used], commanded[used], calibration, outer_iterations,
                            valid[used])
    except ValueError as exc:
        record.update(tips_mm=None, error=f"{exc}" + (f" (never seen: {', '.join(unseen)})" if unseen else ""))
    else:
        bad = not np.all(np.isfinite(fit.tips_mm))
        record.update(tips_mm=None if bad else fit.tips_mm, error="non-finite estimate" if bad else None,
                      converged=bool(fit.converged), rms_px=fit.rms_px,
                      view_angles_rad=_scatter(used, fit.view_angles_rad))
    record["fit_ms"] = (time.perf_counter() - start) * 1e3
    return record


def _scatter(used: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Per-view values of the fitted views back at their view index (NaN for left-out views)."""
    out = np.full(used.shape, np.nan)
    out[used] = values
    return out


def score_estimates(estimates: dict, truth: dict) -> dict:
    """Estimates of one method against truth: per-pin tip errors and the papers' statistic.

    A trial without an estimate is a failure, listed and left out of the statistic.

    Returns
    -------
    dict with method, trials, failures, failed (trial, error), max_error_mm, max_error_y_mm,
    per_pin, errors_mm (per trial (N, 3) or null)
    """
    by_trial = {t["trial"]: t for t in truth["trials"]}
    errors, failed, per_trial = [], [], []
    for t in estimates["trials"]:
        if t["tips_mm"] is None:
            failed.append({"trial": t["trial"], "error": t.get("error")})
            per_trial.append(None)
            continue
        e = np.asarray(t["tips_mm"], float) - np.asarray(by_trial[t["trial"]]["tips_mm"], float)
        errors.append(e)
        per_trial.append(e)
    out = {"method": estimates["method"], "trials": len(estimates["trials"]), "failures": len(failed),
           "failed": failed, "errors_mm": per_trial}
    if len(errors) >= 2:
        out.update(max_error_statistic(np.stack(errors), estimates["pins"]))
    else:
        out.update(max_error_mm=None, max_error_y_mm=None, per_pin=None)
    return out


def estimates_path(folder: str | Path, method: str) -> Path:
    return Path(folder) / f"estimates-{method}.json"


def score_dataset(folder: str | Path, methods=None) -> dict:
    """Score every ``estimates-METHOD.json`` beside a dataset (or the given methods) against its truth;
    the envelope's by :func:`rig.estimate_envelope.score_envelope`."""
    folder = Path(folder)
    truth_path = folder / "truth.json"
    if not truth_path.is_file():
        raise EstimateError(f"{truth_path} not found: nothing to score against")
    truth = json.loads(truth_path.read_text())
    known = (*ESTIMATORS, "envelope")
    methods = list(methods) if methods else [m for m in known if estimates_path(folder, m).is_file()]
    if not methods:
        raise EstimateError(f"no estimates-METHOD.json in {folder}; run rig estimate first")
    scores = {}
    for m in methods:
        path = estimates_path(folder, m)
        if not path.is_file():
            raise EstimateError(f"{path} not found; run rig estimate {folder} --method {m}")
        if m == "envelope":
            from .envelope_study import layout_of
            from .estimate_envelope import score_envelope

            component, _ = manifest_specs(load_manifest(folder))
            scores[m] = score_envelope(json.loads(path.read_text()), truth, layout_of(component))
        else:
            scores[m] = score_estimates(json.loads(path.read_text()), truth)
    return {"dataset": str(folder), "methods": scores}
