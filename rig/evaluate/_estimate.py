"""Images in, pin positions out: run the pipeline on a dataset folder, and score it against truth.

:func:`estimate_dataset` reads ``manifest.json`` and the images only (never ``truth.json``): it
builds the calibration and the nominal part model from the manifest, normalises each image by the
manifest's black and background levels, extracts the tip features of every view
(:func:`pipeline.features.extract_view`) and runs one pose estimator per trial.  Observations of
hidden or merged pins are withheld through the fit's ``valid`` mask.  :func:`score_estimates` compares
the estimates with ``truth.json`` (every method of a dataset: :func:`rig.evaluate.score_dataset`).
Results are written beside the dataset (``estimates-METHOD.json``, ``score.json``, docs/dataset-format.md),
atomically, never over its images or truth.
"""

from __future__ import annotations

import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from pipeline.camera import Calibration
from pipeline.edges import normalise
from pipeline.features import FeatureOptions, NominalView, PartModel, extract_view, rows_of_interest
from rig.core import ComponentSpec, EstimateError, RigSpec, write_json_atomic
from rig.data import Checkpoint, check_dataset, check_manifest
from rig.sim import Scenario

from . import _failures as failures
from ._estimators import ESTIMATORS, run_estimator
from ._model import part_model
from ._score import max_error_statistic

__all__ = [
    "TIMING_FIELDS",
    "load_manifest",
    "manifest_calibration",
    "manifest_specs",
    "open_dataset",
    "view_features",
    "without_timings",
    "record_arrays",
    "estimate_dataset",
    "estimate_trial",
    "assess_fit",
    "fit_trial",
    "score_estimates",
    "failure_records",
    "estimates_path",
]


def load_manifest(folder: str | Path, verify_images: bool = True) -> dict:
    """The manifest, checked by :func:`rig.data.check_dataset` (every image verified against it) or,
    with ``verify_images`` false, :func:`rig.data.check_manifest`; a :class:`rig.core.DatasetError`
    (one line: the file and the problem) when it cannot be used.

    Parameters
    ----------
    folder : str or os.PathLike
        Dataset folder (``manifest.json`` and ``images/``; docs/dataset-format.md).
    verify_images : bool, optional
        Open every image listed and check it against its SHA-256, window and bit depth (default);
        false: the manifest alone, images not opened.

    Returns
    -------
    dict
        The manifest as read: ``settings`` (``component``, ``rig``, ``seed``, ...), ``calibration``,
        ``commanded_deg`` (K,), deg, ``image`` (``window_px``, ``bit_depth``, ``black_level_dn``,
        ``background_dn``), ``pins``, ``views`` (per trial its image ``files``) and ``checksums``.

    Raises
    ------
    rig.core.DatasetError
        Not a dataset folder, a malformed or incomplete manifest, a newer schema, ground truth in the
        manifest, or (``verify_images``) an image that is missing or fails its checksum.

    Examples
    --------
    Needs a rendered dataset (``rig render`` or ``rig validate``); ``rig estimate DIR`` and
    ``rig score DIR`` read it this way::

        from rig.evaluate import load_manifest

        manifest = load_manifest("outputs/demo-dp15")  # every image verified
        manifest["commanded_deg"], len(manifest["views"])  # the angles, deg; the trials
    """

    return check_dataset(folder) if verify_images else check_manifest(folder)


def manifest_calibration(manifest: dict) -> Calibration:
    """The calibration the pipeline may use, lens distortion included.

    Parameters
    ----------
    manifest : dict
        A dataset's manifest (:func:`load_manifest`): its ``calibration`` entry (focal length and pixel
        pitch, mm; principal point, px; axis distance, mm; axis tilt, rad; optional ``distortion``,
        OpenCV's five coefficients, zeros when absent).

    Returns
    -------
    pipeline.camera.Calibration
        What the pipeline may know of the camera, its lens and the axis; the features are undistorted
        with it (:func:`pipeline.camera.undistort_points`).

    Examples
    --------
    A manifest's calibration is :func:`rig.sim.rig_calibration` of its rig, written as JSON, with the
    lens as calibrated:

    >>> from dataclasses import asdict
    >>> from rig.core import load_rig
    >>> from rig.evaluate import manifest_calibration
    >>> from rig.sim import rig_calibration
    >>> written = {**asdict(rig_calibration(load_rig("default"))), "distortion": [0.0] * 5}
    >>> manifest_calibration({"calibration": written})
    Calibration(focal_length_mm=16.0, pixel_pitch_mm=0.0048, principal_point_px=(640.0, 480.0),
                axis_distance_mm=121.0, axis_tilt_rad=(0.0, 0.0), distortion=(0.0, 0.0, 0.0, 0.0, 0.0))
    >>> manifest_calibration({"calibration": {**written, "distortion": [-0.1, 0.05, 0.0, 0.0, 0.0]}}).distortion
    (-0.1, 0.05, 0.0, 0.0, 0.0)
    """
    cal = manifest["calibration"]
    return Calibration(
        float(cal["focal_length_mm"]),
        float(cal["pixel_pitch_mm"]),
        tuple(float(c) for c in cal["principal_point_px"]),
        float(cal["axis_distance_mm"]),
        tuple(float(a) for a in cal["axis_tilt_rad"]),
        tuple(float(k) for k in cal.get("distortion", [0.0] * 5)),
    )


def manifest_specs(manifest: dict) -> tuple[ComponentSpec, RigSpec]:
    """The component and rig a dataset was rendered with (its manifest's ``settings``).

    Parameters
    ----------
    manifest : dict
        A dataset's manifest (:func:`load_manifest`): ``settings.component`` and ``settings.rig``, the
        specs as JSON.

    Returns
    -------
    component : rig.core.ComponentSpec
    rig : rig.core.RigSpec

    Raises
    ------
    rig.core.EstimateError
        The manifest has no ``settings.component`` or ``settings.rig`` (no part model to fit).

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.evaluate import manifest_specs
    >>> component, rig = load_component("table1-2pin"), load_rig("default")
    >>> settings = {"component": component.model_dump(mode="json"), "rig": rig.model_dump(mode="json")}
    >>> manifest_specs({"settings": settings}) == (component, rig)
    True
    >>> manifest_specs({"settings": {}})  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    rig.core.EstimateError: manifest.json has no settings.component / settings.rig (the part model)
    """
    settings = manifest.get("settings", {})
    if "component" not in settings or "rig" not in settings:
        raise EstimateError("manifest.json has no settings.component / settings.rig (the part model)")
    return ComponentSpec.model_validate(settings["component"]), RigSpec.model_validate(settings["rig"])


def open_dataset(folder: str | Path, pin_sections: str = "round"):
    """What a pipeline run may know of a dataset: (manifest, calibration, component, rig, part model).

    Parameters
    ----------
    folder : str or os.PathLike
        Dataset folder; ``truth.json`` is not read.
    pin_sections : {"round", "spec"}, optional
        What the part model is told of the pins' sections (:func:`rig.evaluate.part_model`;
        default ``round``).

    Returns
    -------
    manifest : dict
        :func:`load_manifest`, every image verified.
    calibration : pipeline.camera.Calibration
        :func:`manifest_calibration`.
    component : rig.core.ComponentSpec
    rig : rig.core.RigSpec
        :func:`manifest_specs`.
    model : pipeline.features.PartModel
        :func:`rig.evaluate.part_model` of the component on the rig.

    Raises
    ------
    rig.core.DatasetError
        The manifest or an image cannot be used (:func:`load_manifest`).
    rig.core.EstimateError
        No specs in the manifest.
    rig.core.UsageError
        An unknown ``pin_sections``.

    Examples
    --------
    Needs a rendered dataset (``rig render``); ``rig estimate DIR`` starts with it::

        from rig.evaluate import open_dataset

        manifest, calibration, component, rig, model = open_dataset("outputs/demo-dp15")
    """
    manifest = load_manifest(folder)
    component, rig = manifest_specs(manifest)
    return manifest, manifest_calibration(manifest), component, rig, part_model(component, rig, pin_sections)


def view_features(
    images: list[np.ndarray],
    manifest: dict,
    calibration: Calibration,
    model: PartModel,
    options: FeatureOptions = FeatureOptions(),
) -> list:
    """Features of every view of one trial: list of :class:`pipeline.features.ViewFeatures`.

    The nominal part is predicted at each view's commanded shaft angle itself (the layout is the
    gripped part at shaft angle 0), not at its angle from the first view.  Each image is normalised
    by the manifest's black and background levels, over the rows the features read only.

    Parameters
    ----------
    images : list of ndarray, each shape (h, w)
        The trial's K images as stored (digital numbers, the manifest's ``window_px``), in view order.
    manifest : dict
        The dataset's manifest: ``image`` (``window_px``, ``black_level_dn``, ``background_dn``) and
        ``commanded_deg`` (K,), deg.
    calibration : pipeline.camera.Calibration
        :func:`manifest_calibration`.
    model : pipeline.features.PartModel
        The nominal part (:func:`rig.evaluate.part_model`).
    options : pipeline.features.FeatureOptions, optional
        The feature extraction's options (edge operator, band rows, ...).

    Returns
    -------
    list of pipeline.features.ViewFeatures
        Per view ``tips_uv`` (N, 2), px (NaN where not measured), ``valid``, ``hidden``, ``merged``
        (N,), and the line-L edges ``edges_L_uv`` (2, n), px, with their ``edges_L_polarity`` (n,).

    Examples
    --------
    Needs a rendered dataset's images (``rig render``); ``rig estimate DIR`` extracts them for
    every trial::

        from rig.data import read_png
        from rig.evaluate import open_dataset, view_features

        manifest, calibration, component, rig, model = open_dataset("outputs/demo-dp15")
        images = [read_png(f"outputs/demo-dp15/{name}") for name in manifest["views"][0]["files"]]
        features = view_features(images, manifest, calibration, model)  # K ViewFeatures
    """
    image = manifest["image"]
    x0, y0, w, h = image["window_px"]
    black, background = float(image["black_level_dn"]), float(image["background_dn"])
    commanded = np.deg2rad(np.asarray(manifest["commanded_deg"], float))
    out = []
    for k, img in enumerate(images):
        nominal = NominalView.at(calibration, model, commanded[k])
        v0, v1 = rows_of_interest(calibration, model, commanded[k], (x0, y0, w, h), options, nominal)
        band = normalise(img[v0 - y0 : v1 - y0], black, background)  # only the rows the features read
        out.append(extract_view(band, calibration, model, commanded[k], (x0, v0), options, nominal))
    return out


# fields of an estimates payload that are measured times: they differ between two runs of the same
# input (and a resumed run keeps the times the first run measured for the trials it finished)
TIMING_FIELDS = (
    "features_ms",
    "fit_ms",
    "check_ms",
    "edges_ms_per_image",
    "envelope_ms",
    "total_ms",
    "median_ms_per_part",
    "median_envelope_ms",
)


# per-trial fields that estimate_trial returns as arrays (restored as arrays when read back)
_ARRAY_FIELDS = ("valid", "hidden", "merged", "tips_uv", "tips_mm", "views_used", "view_angles_rad", "rejected_tips_mm")


def without_timings(payload: dict) -> dict:
    """An estimates payload without its :data:`TIMING_FIELDS` (top level and per trial): what two
    runs of the same method and options on the same dataset agree on exactly.

    Parameters
    ----------
    payload : dict
        An estimates payload (:func:`estimate_dataset` or
        :func:`rig.evaluate.estimate_envelope_dataset`), with ``trials``.

    Returns
    -------
    dict
        A copy without the timing fields; ``payload`` is not changed.

    Examples
    --------
    >>> from rig.evaluate import without_timings
    >>> payload = {"method": "map", "median_ms_per_part": 3.1,
    ...            "trials": [{"trial": 0, "tips_mm": None, "features_ms": 2.0, "fit_ms": 1.1}]}
    >>> without_timings(payload)
    {'method': 'map', 'trials': [{'trial': 0, 'tips_mm': None}]}
    """
    out = {k: v for k, v in payload.items() if k not in TIMING_FIELDS}
    out["trials"] = [{k: v for k, v in t.items() if k not in TIMING_FIELDS} for t in payload["trials"]]
    return out


def record_arrays(record: dict, fields=_ARRAY_FIELDS) -> dict:
    """A trial record read back from JSON with its array fields as numpy arrays again."""
    out = dict(record)
    for k in fields:
        if out.get(k) is not None:
            out[k] = np.asarray(out[k])
    if "edges_L_uv" in out:
        out["edges_L_uv"] = [np.asarray(e, float) for e in out["edges_L_uv"]]
    return out


def estimate_dataset(
    folder: str | Path,
    method: str,
    *,
    options: FeatureOptions = FeatureOptions(),
    outer_iterations: int = 10,
    pin_sections: str = "round",
    out: str | Path | None = None,
) -> dict:
    """Estimate every trial of a dataset with one estimator; resumable.

    Each finished trial is checkpointed (:class:`rig.data.Checkpoint`, under
    ``DIR/.estimates-METHOD-KEY.partial/``), so a run killed part-way and started again computes only
    the trials it had not finished, and ends with the same payload as an uninterrupted run except
    the :data:`TIMING_FIELDS`.  The checkpoint is removed once the payload is written to ``out``
    (or, without ``out``, returned).

    Parameters
    ----------
    folder : str or os.PathLike
        Dataset folder (manifest.json and images; truth.json is not read).
    method : str
        One of :data:`rig.evaluate.ESTIMATORS`.
    options : pipeline.features.FeatureOptions, optional
        The feature extraction's options (part of the checkpoint's key).
    outer_iterations : int, optional
        Outer iterations M of the ``iterative`` fit (default 10).
    pin_sections : {"round", "spec"}, optional
        What the tip features are told of the pins (:func:`rig.evaluate.part_model`): the round
        model (default) or the spec's tip end faces for the tip-height correction (part of the
        checkpoint's key).
    out : str or os.PathLike, optional
        Write the payload here (atomically) before removing the checkpoint.

    Returns
    -------
    dict
        The JSON of ``rig estimate``: ``dataset``, ``method``, ``pins``, ``commanded_deg`` (K,), deg,
        ``feature_options``, ``pin_sections``, ``failures`` (count), ``median_ms_per_part`` and ``trials``: per trial
        ``tips_mm`` (N, 3) in frame R at the first view's pose, mm, or null with ``error`` and
        ``reason`` (a code of :data:`rig.evaluate.REASONS`) when there is no estimate,
        ``valid``/``hidden``/``merged`` (K, N), ``notes`` (what was left out: per view or pin, its
        reason and message), ``converged``, ``rms_px``, ``view_angles_rad`` (K,), ``features_ms`` and
        ``fit_ms`` (excluding image reading); the observations ``tips_uv`` (K, N, 2), px, and line-L
        edges ``edges_L_uv``.

    Raises
    ------
    rig.core.EstimateError
        An unknown method, or a manifest without specs.
    rig.core.UsageError
        An unknown ``pin_sections``.
    rig.core.DatasetError
        The manifest or an image cannot be used (:func:`load_manifest`).
    rig.core.FolderBusyError
        Another process is estimating the same dataset with the same settings.

    Examples
    --------
    Needs a rendered dataset (``rig render``) and takes a while; ``rig estimate DIR --method map``
    runs it and writes ``DIR/estimates-map.json``::

        from rig.evaluate import estimate_dataset, estimates_path

        folder = "outputs/demo-dp15"
        payload = estimate_dataset(folder, "map", out=estimates_path(folder, "map"))
        payload["failures"], payload["trials"][0]["tips_mm"]  # (N, 3) mm, or None with its reason
    """

    if method not in ESTIMATORS:
        raise EstimateError(f"unknown method '{method}' (choose from {', '.join(ESTIMATORS)})")
    folder = Path(folder)
    manifest, calibration, component, rig, model = open_dataset(folder, pin_sections)
    commanded_deg = np.asarray(manifest["commanded_deg"], float)
    scenario = Scenario.from_specs(component, rig)
    checkpoint = Checkpoint(
        folder,
        f"estimates-{method}",
        {
            "method": method,
            "options": asdict(options),
            "outer_iterations": outer_iterations,
            "pin_sections": pin_sections,
        },
    )
    with checkpoint.lock():
        done = checkpoint.records(
            manifest["views"],
            lambda images: estimate_trial(
                images, method, manifest, calibration, model, scenario, options, outer_iterations
            ),
        )
        trials = [record_arrays(done[entry["trial"]]) for entry in manifest["views"]]
        payload = {
            "dataset": str(folder),
            "method": method,
            "pins": list(model.names),
            "commanded_deg": commanded_deg.tolist(),
            "feature_options": {
                "operator": options.edge.operator,
                "half_window_px": options.edge.half_window_px,
                "band_rows": options.band_rows,
                "band_gap_rows": options.band_gap_rows,
            },
            "pin_sections": pin_sections,
            "failures": sum(t["tips_mm"] is None for t in trials),
            "median_ms_per_part": float(np.median([t["features_ms"] + t["fit_ms"] for t in trials])),
            "trials": trials,
        }
        if out is not None:
            write_json_atomic(out, payload)
        checkpoint.clear()
    return payload


def estimate_trial(
    images: list[np.ndarray],
    method: str,
    manifest: dict,
    calibration: Calibration,
    model: PartModel,
    scenario: Scenario,
    options: FeatureOptions = FeatureOptions(),
    outer_iterations: int = 10,
) -> dict:
    """Features of one trial's views, then one pose estimator: the record of a trial in
    :func:`estimate_dataset` (without its ``trial`` number).

    Parameters
    ----------
    images : list of ndarray, each shape (h, w)
        The trial's K images as stored (digital numbers), in view order.
    method : str
        One of :data:`rig.evaluate.ESTIMATORS`.
    manifest : dict
        The dataset's manifest (or one built in memory with the same ``image`` and
        ``commanded_deg`` entries).
    calibration : pipeline.camera.Calibration
        :func:`manifest_calibration`.
    model : pipeline.features.PartModel
        The nominal part (:func:`rig.evaluate.part_model`).
    scenario : rig.sim.Scenario
        :meth:`rig.sim.Scenario.from_specs` of the manifest's specs (the MAP prior).
    options : pipeline.features.FeatureOptions, optional
        The feature extraction's options.
    outer_iterations : int, optional
        Outer iterations M of the ``iterative`` fit (default 10).

    Returns
    -------
    dict
        ``valid``, ``hidden``, ``merged`` (K, N) bool; ``tips_uv`` (K, N, 2), px; ``edges_L_uv``
        (per view (2, n), px); ``features_ms``; then :func:`fit_trial`'s fields and
        :func:`assess_fit`'s (``reason``, ``notes``, ``check_ms``; ``tips_mm`` None on rejection).

    Raises
    ------
    rig.core.UsageError
        An unknown method (:func:`rig.evaluate.run_estimator`); a fit that fails is a trial without
        an estimate, not an error.

    Examples
    --------
    Needs a rendered dataset's images (``rig render``); ``rig estimate DIR --method map`` runs it
    on every trial (and rendered sweeps on images held in memory)::

        from rig.data import read_png
        from rig.evaluate import estimate_trial, open_dataset
        from rig.sim import Scenario

        manifest, calibration, component, rig, model = open_dataset("outputs/demo-dp15")
        images = [read_png(f"outputs/demo-dp15/{name}") for name in manifest["views"][0]["files"]]
        scenario = Scenario.from_specs(component, rig)
        record = estimate_trial(images, "map", manifest, calibration, model, scenario)
        record["tips_mm"], record["reason"]
    """
    commanded_deg = np.asarray(manifest["commanded_deg"], float)
    start = time.perf_counter()
    feats = view_features(images, manifest, calibration, model, options)
    features_ms = (time.perf_counter() - start) * 1e3
    obs = np.stack([f.tips_uv for f in feats])
    valid = np.stack([f.valid for f in feats])
    record = {
        "valid": valid,
        "hidden": np.stack([f.hidden for f in feats]),
        "merged": np.stack([f.merged for f in feats]),
        "tips_uv": obs,
        "edges_L_uv": [f.edges_L_uv for f in feats],
        "features_ms": features_ms,
    }
    record.update(fit_trial(method, scenario, obs, valid, commanded_deg, calibration, model, outer_iterations))
    record.update(assess_fit(record, method, scenario, obs, commanded_deg, calibration, model))
    return record


def assess_fit(
    record: dict,
    method: str,
    scenario: Scenario,
    obs: np.ndarray,
    commanded_deg: np.ndarray,
    calibration: Calibration,
    model: PartModel,
) -> dict:
    """What a trial's features and fit say about its own trustworthiness (the failure reasons,
    :data:`rig.evaluate.REASONS`).

    A trial without an estimate gets the ``reason`` of its failure; one with an estimate is
    rejected (``tips_mm`` None, the fit's tips kept as ``rejected_tips_mm``) when a fitted view angle
    is beyond the rig's angle-error model or a tip outside the grip's volume.  The non-iterative
    fit takes the commanded angles as true, and a failed fit has none, so those trials' angles are
    checked with a joint fit to the same observations.

    Parameters
    ----------
    record : dict
        The trial so far: ``valid``, ``hidden``, ``merged`` (K, N) bool and :func:`fit_trial`'s
        ``tips_mm`` (or None with ``error``), ``views_used`` and ``view_angles_rad``.
    method : str
        The estimator that made ``record`` (:data:`rig.evaluate.ESTIMATORS`).
    scenario : rig.sim.Scenario
        The component on the rig: its shaft's angle-error model and grip bounds.
    obs : ndarray, shape (K, N, 2)
        The tip observations, px (for the joint fit that checks the angles).
    commanded_deg : ndarray, shape (K,)
        Commanded shaft angles, deg.
    calibration : pipeline.camera.Calibration
    model : pipeline.features.PartModel
        The nominal part.

    Returns
    -------
    dict
        ``reason`` (None or a code of :data:`rig.evaluate.REASONS`), ``notes`` (list of per-view or
        per-pin records with ``reason`` and ``message``), ``check_ms``; on rejection also
        ``tips_mm`` (None), ``error`` (the message) and ``rejected_tips_mm`` (N, 3), mm.

    Examples
    --------
    A simulated trial fitted by :func:`fit_trial` passes; the same tips moved 5 mm are rejected:

    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.evaluate import assess_fit, fit_trial, part_model
    >>> from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng
    >>> component, rig = load_component("table1-2pin"), load_rig("default")
    >>> scenario, model = Scenario.from_specs(component, rig), part_model(component, rig)
    >>> calibration = rig_calibration(rig)
    >>> trial = simulate_trial(scenario, trial_rng(0, 0))
    >>> commanded, valid = np.asarray(scenario.commanded_deg), np.ones((8, 2), bool)
    >>> record = fit_trial("joint", scenario, trial.observations_uv, valid, commanded, calibration, model)
    >>> record.update(valid=valid, hidden=~valid, merged=~valid)
    >>> checked = assess_fit(record, "joint", scenario, trial.observations_uv, commanded, calibration, model)
    >>> checked["reason"], checked["notes"]
    (None, [])
    >>> record["tips_mm"] = record["tips_mm"] + [5.0, 0.0, 0.0]
    >>> checked = assess_fit(record, "joint", scenario, trial.observations_uv, commanded, calibration, model)
    >>> checked["reason"], checked["tips_mm"], checked["rejected_tips_mm"].shape
    ('outside_calibrated_volume', None, (2, 3))
    """
    start = time.perf_counter()
    valid, hidden, merged = record["valid"], record["hidden"], record["merged"]
    used = record.get("views_used", np.asarray(valid).any(axis=1))
    out = {"reason": None, "notes": failures.notes(valid, hidden, merged, used, model.names)}
    # the angles to check: the fit's own, else (the non-iterative fit takes the commanded angles as
    # true; a failed fit has none) those of a joint fit to the same observations
    angles = record.get("view_angles_rad") if method != "noniterative" else None
    if angles is None and method != "joint":
        angles = fit_trial("joint", scenario, obs, valid, commanded_deg, calibration, model).get("view_angles_rad")
    beyond = None if angles is None else failures.angle_check(angles, commanded_deg, scenario.component, scenario.rig)
    if record["tips_mm"] is None:
        out["reason"], out["error"] = failures.unfittable(valid, hidden, merged, model.names, record["error"])
        if out["reason"] == "fit_failed" and beyond:  # the views are there, the shaft was not where commanded
            out["reason"], out["error"] = beyond[0], f"{beyond[1]} ({record['error']})"
    else:
        found = beyond or failures.volume_check(record["tips_mm"], commanded_deg, scenario.component, scenario.rig)
        if found:
            out.update(reason=found[0], error=found[1], tips_mm=None, rejected_tips_mm=record["tips_mm"])
    out["check_ms"] = (time.perf_counter() - start) * 1e3
    return out


def fit_trial(
    method: str,
    scenario: Scenario,
    obs: np.ndarray,
    valid: np.ndarray,
    commanded_deg: np.ndarray,
    calibration: Calibration,
    model: PartModel,
    outer_iterations: int = 10,
) -> dict:
    """One pose estimator on one trial's tip observations.

    A later view in which no pin is measurable is left out of the fit; a fit that raises
    ``ValueError`` (too few observations) is recorded as a trial without an estimate, not raised.

    Parameters
    ----------
    method : str
        One of :data:`rig.evaluate.ESTIMATORS`.
    scenario : rig.sim.Scenario
        The component on the rig (the MAP prior).
    obs : ndarray, shape (K, N, 2)
        Tip features, px.
    valid : ndarray of bool, shape (K, N)
        Observations that may enter the fit.
    commanded_deg : ndarray, shape (K,)
        Commanded shaft angles, deg.
    calibration : pipeline.camera.Calibration
    model : pipeline.features.PartModel
        The nominal part (its pin names, for messages).
    outer_iterations : int, optional
        Outer iterations M of the ``iterative`` fit (default 10).

    Returns
    -------
    dict
        ``views_used`` (K,) bool, ``tips_mm`` (N, 3) in frame R at the first view's pose, mm, or
        None with ``error`` (the message), and on success ``converged``, ``rms_px`` and
        ``view_angles_rad`` (K,) from the first view, rad (NaN for left-out views); ``fit_ms`` the
        fit's time, ms.

    Raises
    ------
    rig.core.UsageError
        An unknown method (:func:`rig.evaluate.run_estimator`).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.evaluate import fit_trial, part_model
    >>> from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng
    >>> component, rig = load_component("table1-2pin"), load_rig("default")
    >>> scenario, model = Scenario.from_specs(component, rig), part_model(component, rig)
    >>> calibration = rig_calibration(rig)
    >>> trial = simulate_trial(scenario, trial_rng(0, 0))
    >>> commanded, valid = np.asarray(scenario.commanded_deg), np.ones((8, 2), bool)
    >>> record = fit_trial("map", scenario, trial.observations_uv, valid, commanded, calibration, model)
    >>> record["tips_mm"].shape, record["view_angles_rad"].shape, record["error"]
    ((2, 3), (8,), None)

    A pin measured in one view only cannot be located:

    >>> valid[1:, 1] = False
    >>> record = fit_trial("map", scenario, trial.observations_uv, valid, commanded, calibration, model)
    >>> record["tips_mm"], record["error"]
    (None, 'pin 1 is observed in 1 view(s); need at least 2')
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
        fit = run_estimator(method, fitted, obs[used], commanded[used], calibration, outer_iterations, valid[used])
    except ValueError as exc:
        record.update(tips_mm=None, error=f"{exc}" + (f" (never seen: {', '.join(unseen)})" if unseen else ""))
    else:
        bad = not np.all(np.isfinite(fit.tips_mm))
        record.update(
            tips_mm=None if bad else fit.tips_mm,
            error="non-finite estimate" if bad else None,
            converged=bool(fit.converged),
            rms_px=fit.rms_px,
            view_angles_rad=_scatter(used, fit.view_angles_rad),
        )
    record["fit_ms"] = (time.perf_counter() - start) * 1e3
    return record


def _scatter(used: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Per-view values of the fitted views back at their view index (NaN for left-out views)."""
    out = np.full(used.shape, np.nan)
    out[used] = values
    return out


def score_estimates(estimates: dict, truth: dict) -> dict:
    """Estimates of one method against truth: per-pin tip errors and the papers' statistic.

    A trial without an estimate is a failure, listed with its reason and left out of the
    statistic, which is then exactly the statistic of the other trials alone.

    Parameters
    ----------
    estimates : dict
        An estimates payload of a pose method (:func:`estimate_dataset`): ``method``, ``pins`` and
        ``trials`` (``trial``, ``tips_mm`` (N, 3), mm, or None with ``reason`` and ``error``).
    truth : dict
        The dataset's truth.json: ``trials`` with ``trial`` and ``tips_mm`` (N, 3), mm.

    Returns
    -------
    dict
        method, trials, failures, failed (trial, reason, message, error), failure_reasons
        ({reason: count}), degraded (trial, view or pin, reason, message: what was left out of
        trials that kept their estimate), degraded_reasons, max_error_mm, max_error_y_mm, per_pin
        (:func:`rig.evaluate.max_error_statistic`; None with fewer than 2 estimated trials), errors_mm
        (per trial (N, 3), mm, or None).

    Examples
    --------
    Three trials of two pins, one of which failed:

    >>> from rig.evaluate import score_estimates
    >>> truth = {"trials": [{"trial": t, "tips_mm": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]} for t in range(3)]}
    >>> estimates = {"method": "map", "pins": ["P1", "P2"], "trials": [
    ...     {"trial": 0, "tips_mm": [[0.01, 0.0, 0.0], [1.0, 0.0, 0.0]]},
    ...     {"trial": 1, "tips_mm": [[-0.01, 0.0, 0.0], [1.0, 0.0, 0.0]]},
    ...     {"trial": 2, "tips_mm": None, "reason": "pin_not_seen", "error": "pin P2 measured in 1 of 8 views"}]}
    >>> score = score_estimates(estimates, truth)
    >>> score["failures"], score["failure_reasons"]
    (1, {'pin_not_seen': 1})
    >>> score["max_error_mm"]  # P1's x: |0| + 3 std of (0.01, -0.01)
    0.0424
    """
    by_trial = {t["trial"]: t for t in truth["trials"]}
    errors, per_trial = [], []
    failed, degraded = failure_records(estimates)
    for t in estimates["trials"]:
        if t["tips_mm"] is None:
            per_trial.append(None)
            continue
        e = np.asarray(t["tips_mm"], float) - np.asarray(by_trial[t["trial"]]["tips_mm"], float)
        errors.append(e)
        per_trial.append(e)
    out = {
        "method": estimates["method"],
        "trials": len(estimates["trials"]),
        "failures": len(failed),
        "failed": failed,
        "failure_reasons": failures.count_reasons(failed),
        "degraded": degraded,
        "degraded_reasons": failures.count_reasons(degraded),
        "errors_mm": per_trial,
    }
    if len(errors) >= 2:
        out.update(max_error_statistic(np.stack(errors), estimates["pins"]))
    else:
        out.update(max_error_mm=None, max_error_y_mm=None, per_pin=None)
    return out


def failure_records(estimates: dict, has_estimate: str = "tips_mm") -> tuple[list[dict], list[dict]]:
    """The failed trials (trial, reason, message, error) and the notes of the others (trial, view
    or pin, reason, message) of an estimates payload; a record written before trials had reasons
    counts as ``fit_failed``."""
    failed, degraded = [], []
    for t in estimates["trials"]:
        if t[has_estimate] is None:
            failed.append(
                {
                    "trial": t["trial"],
                    "reason": t.get("reason") or "fit_failed",
                    "message": t.get("error"),
                    "error": t.get("error"),
                }
            )
        else:
            degraded += [{"trial": t["trial"], **n} for n in t.get("notes", [])]
    return failed, degraded


def estimates_path(folder: str | Path, method: str) -> Path:
    """Where a method's estimates sit beside a dataset: ``DIR/estimates-METHOD.json``.

    Parameters
    ----------
    folder : str or os.PathLike
        Dataset folder.
    method : str
        A pose method of :data:`rig.evaluate.ESTIMATORS` or ``envelope``.

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> from rig.evaluate import estimates_path
    >>> estimates_path("outputs/demo-dp15", "envelope").as_posix()
    'outputs/demo-dp15/estimates-envelope.json'
    """
    return Path(folder) / f"estimates-{method}.json"
