"""The envelope method (paper 001) on a dataset's images, and its score against truth.

:func:`estimate_envelope_dataset` reads ``manifest.json`` and the images only: per trial the
line-L edges of every view, then :func:`pipeline.envelope.estimate_envelope` with the view angles
from the first view, either the commanded ones or the joint pose fit's fitted ones on the same
images.  The prior is the nominal part at the first view's commanded angle, so the pin centres
come out in frame R at the first view's pose, the frame of truth.json's ``tips_mm``; the
corrections are turned back to shaft angle 0, the frame of truth.json's ``grip``.

:func:`score_envelope` scores them as paper 001's Table 2: pitch error e = k - pitch over pins
adjacent in a row, the correction parameters against the true grip, and per-pin centre errors
with the papers' max |mean| + 3 std.  The centres are compared with the tips' (x, z), what the
machine needs: for a bent pin the envelope sees where the pin crosses plane A, |y_tip| tan(tilt)
from its tip, and that offset is part of its error.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from pipeline.camera import rotate_xz
from pipeline.edges import normalise
from pipeline.envelope import Correction, Layout, LineEdges, estimate_envelope
from pipeline.features import FeatureOptions, edges_on_line_L
from rig.core import EstimateError, write_json_atomic
from rig.data import Checkpoint
from rig.sim import Scenario

from ._estimate import assess_fit, failure_records, fit_trial, open_dataset, record_arrays, view_features
from ._failures import count_reasons
from ._model import layout_of
from ._score import abs_stats, nan_bounds, pitch_errors

__all__ = [
    "ENVELOPES",
    "ANGLE_SOURCES",
    "HEADLINE_ENVELOPE",
    "correction_at_shaft_zero",
    "estimate_envelope_dataset",
    "envelope_trial",
    "row_pitch_mm",
    "score_envelope",
]

ENVELOPES = ("exact", "raster")


ANGLE_SOURCES = ("commanded", "fitted")
# the envelope whose figures the rig reports first (validate, sweeps, regress): exact polygons
# with the joint fit's view angles
HEADLINE_ENVELOPE = {"envelope": "exact", "angles": "fitted"}


# per-trial fields that envelope_trial returns as arrays (restored as arrays when read back)
_ARRAY_FIELDS = ("centres_xz_mm", "radii_mm", "fit_centres_xz_mm", "views_used", "view_angles_deg")


def correction_at_shaft_zero(corr: Correction | None, first_commanded_rad: float) -> dict | None:
    """A correction found in the first view's frame as the grip at shaft angle 0: x_mm, z_mm, theta_deg.

    The first view shows the grip turned by its commanded angle c0: Rot(c0) (Rot(g) p + o) =
    Rot(c0 + g) p + Rot(c0) o, so g = rotation - c0 and o = Rot(-c0) offset.

    Parameters
    ----------
    corr : pipeline.envelope.Correction or None
        The correction found in frame R at the first view's pose: offset (x, z), mm, and rotation, rad.
    first_commanded_rad : float
        The first view's commanded shaft angle c0, rad.

    Returns
    -------
    dict or None
        ``x_mm``, ``z_mm`` (the grip's offset at shaft angle 0, mm), ``theta_deg`` (its rotation,
        deg, in [-180, 180)) and ``pins`` (the indices it was computed from); None for None.

    Examples
    --------
    A correction seen at a first view of 45 deg: the grip turned by 1 deg, offset along the
    first view's x:

    >>> import numpy as np
    >>> from pipeline.envelope import Correction
    >>> from rig.evaluate import correction_at_shaft_zero
    >>> correction_at_shaft_zero(Correction(0.1, 0.0, np.deg2rad(46.0), (0, 1)), np.deg2rad(45.0))
    {'x_mm': 0.0707, 'z_mm': 0.0707, 'theta_deg': 1.0, 'pins': [0, 1]}
    >>> print(correction_at_shaft_zero(None, 0.0))
    None
    """
    if corr is None:
        return None
    x, z = rotate_xz(np.array([corr.offset_x_mm, corr.offset_z_mm]), -first_commanded_rad)
    theta = np.rad2deg(corr.rotation_rad - first_commanded_rad)
    return {
        "x_mm": float(x),
        "z_mm": float(z),
        "theta_deg": float((theta + 180.0) % 360.0 - 180.0),
        "pins": list(corr.pins),
    }


def estimate_envelope_dataset(
    folder: str | Path,
    envelope: str = "exact",
    angles: str = "commanded",
    *,
    resolution_mm: float = 0.002,
    options: FeatureOptions = FeatureOptions(),
    pin_sections: str = "round",
    out: str | Path | None = None,
) -> dict:
    """The envelope on every trial of a dataset; resumable as :func:`rig.evaluate.estimate_dataset`
    (checkpoint ``DIR/.estimates-envelope-KEY.partial/``, removed once the payload is written to
    ``out`` or returned).

    Parameters
    ----------
    folder : str or os.PathLike
        Dataset folder (manifest.json and images; truth.json is not read).
    envelope : str, optional
        ``exact`` (polygons, default) or ``raster`` (the paper's virtual imaging plane).
    angles : str, optional
        ``commanded`` (default) or ``fitted`` (the joint fit's view angles; a trial whose fit fails
        is a failure).
    resolution_mm : float, optional
        Raster cell, mm (``raster`` only).
    options : pipeline.features.FeatureOptions, optional
        The feature extraction's options (edge operator, ...).
    pin_sections : {"round", "spec"}, optional
        What the pipeline is told of the pins (:func:`rig.evaluate.layout_of`,
        :func:`rig.evaluate.part_model`): the round model (default) or the spec's sections, for
        the known-radius fit (and the tip end faces, for the joint fit's tips with fitted angles).
    out : str or os.PathLike, optional
        Write the payload here (atomically) before removing the checkpoint.

    Returns
    -------
    dict
        The JSON of ``rig estimate --method envelope``: the settings, and per trial
        ``centres_xz_mm`` (N, 2) in frame R at the first view's pose, mm (NaN for a pin not ``ok``)
        or null with ``error`` (the inscribed circles' centres; ``fit_centres_xz_mm`` those of the
        robust circle fit to the same rays), ``radii_mm``, ``status`` (N,), ``views_used`` (K,),
        ``view_angles_deg`` (from the first view), ``correction`` (``eq18``, ``rigid``: x_mm, z_mm,
        theta_deg of the grip at shaft angle 0, or null), and times in ms excluding image reading:
        ``edges_ms_per_image`` (normalising and line-L edges; with fitted angles the whole feature
        extraction, tips included), ``fit_ms`` (the joint fit, fitted angles only), ``envelope_ms``
        and ``total_ms``; a trial without centres has ``reason`` (:data:`rig.evaluate.REASONS`), and
        with fitted angles ``notes`` (what the joint fit left out).

    Raises
    ------
    rig.core.EstimateError
        An unknown envelope or angle source, or a manifest without specs.
    rig.core.UsageError
        An unknown ``pin_sections``.
    rig.core.DatasetError
        The manifest or an image cannot be used (:func:`rig.evaluate.load_manifest`).
    rig.core.FolderBusyError
        Another process is estimating the same dataset with the same settings.

    Examples
    --------
    Needs a rendered dataset (``rig render``); ``rig estimate DIR --method envelope --angles fitted``
    runs it and writes ``DIR/estimates-envelope.json``::

        from rig.evaluate import estimate_envelope_dataset, estimates_path

        folder = "outputs/demo-dp15"
        payload = estimate_envelope_dataset(folder, "exact", "fitted", out=estimates_path(folder, "envelope"))
        payload["median_envelope_ms"], payload["trials"][0]["centres_xz_mm"]  # (N, 2) mm
    """
    if envelope not in ENVELOPES:
        raise EstimateError(f"unknown envelope '{envelope}' (choose from {', '.join(ENVELOPES)})")
    if angles not in ANGLE_SOURCES:
        raise EstimateError(f"unknown angle source '{angles}' (choose from {', '.join(ANGLE_SOURCES)})")
    folder = Path(folder)
    manifest, calibration, component, rig, model = open_dataset(folder, pin_sections)
    layout = layout_of(component, pin_sections)
    commanded_deg = np.asarray(manifest["commanded_deg"], float)
    scenario = Scenario.from_specs(component, rig)
    grip_bound_mm = 1.5 * rig.grip.offset_mm
    checkpoint = Checkpoint(
        folder,
        "estimates-envelope",
        {
            "envelope": envelope,
            "angles": angles,
            "resolution_mm": resolution_mm,
            "options": asdict(options),
            "pin_sections": pin_sections,
        },
    )
    with checkpoint.lock():
        finished = checkpoint.records(
            manifest["views"],
            lambda images: envelope_trial(
                images, manifest, calibration, model, scenario, layout, envelope, angles, resolution_mm, options
            ),
        )
        trials = [record_arrays(finished[entry["trial"]], _ARRAY_FIELDS) for entry in manifest["views"]]
        done = [t for t in trials if t["centres_xz_mm"] is not None]
        payload = {
            "dataset": str(folder),
            "method": "envelope",
            "pins": list(model.names),
            "commanded_deg": commanded_deg.tolist(),
            "settings": {
                "envelope": envelope,
                "angles": angles,
                "resolution_mm": resolution_mm if envelope == "raster" else None,
                "grip_bound_mm": grip_bound_mm,
                "edge_operator": options.edge.operator,
                "pin_sections": pin_sections,
            },
            "frame": "centres: R at the first view's pose; corrections: the grip at shaft angle 0",
            "failures": len(trials) - len(done),
            "median_ms_per_part": float(np.median([t["total_ms"] for t in trials])),
            "median_envelope_ms": float(np.median([t["envelope_ms"] for t in done])) if done else None,
            "trials": trials,
        }
        if out is not None:
            write_json_atomic(out, payload)
        checkpoint.clear()
    return payload


def envelope_trial(
    images: list[np.ndarray],
    manifest: dict,
    calibration,
    model,
    scenario: Scenario,
    layout: Layout,
    envelope: str = "exact",
    angles: str = "commanded",
    resolution_mm: float = 0.002,
    options: FeatureOptions = FeatureOptions(),
) -> dict:
    """The envelope on one trial's images: the record of a trial in :func:`estimate_envelope_dataset`
    (without its ``trial`` number).

    Parameters
    ----------
    images : list of ndarray, each shape (h, w)
        The trial's K images as stored (digital numbers), in view order.
    manifest : dict
        The dataset's manifest (or one built in memory with the same ``image`` and
        ``commanded_deg`` entries).
    calibration : pipeline.camera.Calibration
        :func:`rig.evaluate.manifest_calibration`.
    model : pipeline.features.PartModel
        The nominal part (:func:`rig.evaluate.part_model`; for the joint fit of ``fitted`` angles).
    scenario : rig.sim.Scenario
        :meth:`rig.sim.Scenario.from_specs` of the manifest's specs.
    layout : pipeline.envelope.Layout
        :func:`rig.evaluate.layout_of` of the manifest's component.
    envelope : str, optional
        ``exact`` (default) or ``raster``.
    angles : str, optional
        ``commanded`` (default) or ``fitted``.
    resolution_mm : float, optional
        Raster cell, mm (``raster`` only).
    options : pipeline.features.FeatureOptions, optional
        The feature extraction's options.

    Returns
    -------
    dict
        ``centres_xz_mm`` (N, 2), mm, or None with ``error`` and ``reason``; ``radii_mm``, ``status``,
        ``fit_centres_xz_mm``, ``correction``, ``views_used``, ``view_angles_deg`` and the times,
        ms (``edges_ms_per_image``, ``fit_ms``, ``envelope_ms``, ``total_ms``), as in
        :func:`estimate_envelope_dataset`.

    Examples
    --------
    Needs a rendered dataset's images (``rig render``); ``rig estimate DIR --method envelope`` runs
    it on every trial::

        from rig.data import read_png
        from rig.evaluate import envelope_trial, layout_of, open_dataset
        from rig.sim import Scenario

        manifest, calibration, component, rig, model = open_dataset("outputs/demo-dp15")
        images = [read_png(f"outputs/demo-dp15/{name}") for name in manifest["views"][0]["files"]]
        scenario = Scenario.from_specs(component, rig)
        record = envelope_trial(images, manifest, calibration, model, scenario, layout_of(component))
        record["centres_xz_mm"], record["envelope_ms"]
    """
    commanded_deg = np.asarray(manifest["commanded_deg"], float)
    commanded = np.deg2rad(commanded_deg)
    image = manifest["image"]
    origin = tuple(image["window_px"][:2])
    black, background = float(image["black_level_dn"]), float(image["background_dn"])
    # the machine's coarse pose: the nominal part, turned to the first view's commanded angle
    prior = Correction(0.0, 0.0, float(commanded[0]))
    grip_bound_mm = 1.5 * scenario.rig.grip.offset_mm
    record = {"error": None, "reason": None, "centres_xz_mm": None}
    start = time.perf_counter()
    if angles == "fitted":
        feats = view_features(images, manifest, calibration, model, options)
        edges = [LineEdges(f.edges_L_uv, f.edges_L_polarity) for f in feats]
        features_ms = (time.perf_counter() - start) * 1e3
        obs, valid = np.stack([f.tips_uv for f in feats]), np.stack([f.valid for f in feats])
        fit = fit_trial("joint", scenario, obs, valid, commanded_deg, calibration, model)
        fit.update(valid=valid, hidden=np.stack([f.hidden for f in feats]), merged=np.stack([f.merged for f in feats]))
        fit.update(assess_fit(fit, "joint", scenario, obs, commanded_deg, calibration, model))
        record["fit_ms"] = fit["fit_ms"]
        record["reason"], record["notes"] = fit["reason"], fit["notes"]
        if fit["tips_mm"] is None:
            record["error"] = f"joint fit: {fit['error']}"
            view_angles = None
        else:
            view_angles = np.asarray(fit["view_angles_rad"], float)
    else:
        edges = [
            LineEdges(*edges_on_line_L(normalise(img, black, background), calibration, origin, options.edge))
            for img in images
        ]
        features_ms = (time.perf_counter() - start) * 1e3
        record["fit_ms"] = None
        view_angles = commanded - commanded[0]
    record["edges_ms_per_image"] = features_ms / len(images)
    envelope_ms = 0.0
    if view_angles is not None:
        # views left out of the joint fit have no fitted angle: the envelope does without them
        used = np.isfinite(view_angles)
        record["views_used"] = used
        record["view_angles_deg"] = np.rad2deg(view_angles)
        start = time.perf_counter()
        try:
            res = estimate_envelope(
                calibration,
                [e for e, u in zip(edges, used) if u],
                view_angles[used],
                layout,
                method=envelope,
                resolution_mm=resolution_mm,
                prior=prior,
                grip_bound_mm=grip_bound_mm,
            )
        except ValueError as exc:
            record.update(error=f"envelope failed: {exc}", reason="envelope_failed")
        else:
            record.update(
                centres_xz_mm=res.centres_xz,
                radii_mm=res.radii,
                status=res.status.tolist(),
                fit_centres_xz_mm=res.fit_centres_xz,
                correction={
                    "eq18": correction_at_shaft_zero(res.correction_eq18, commanded[0]),
                    "rigid": correction_at_shaft_zero(res.correction_rigid, commanded[0]),
                },
            )
        envelope_ms = (time.perf_counter() - start) * 1e3
    record["envelope_ms"] = envelope_ms
    record["total_ms"] = features_ms + (record["fit_ms"] or 0.0) + envelope_ms
    return record


def row_pitch_mm(layout_xz_mm: np.ndarray) -> float | None:
    """The layout's pitch: the smallest distance between two pins of a row (same nominal z), mm;
    None when no two pins share a row.

    Parameters
    ----------
    layout_xz_mm : array_like, shape (N, 2)
        Nominal pin centres (x, z), mm.

    Returns
    -------
    float or None
        The pitch, mm.

    Examples
    --------
    >>> from rig.core import load_component
    >>> from rig.evaluate import layout_of, row_pitch_mm
    >>> row_pitch_mm(layout_of(load_component("dp15")).centres_xz)  # paper 001's DP15
    2.77
    >>> print(row_pitch_mm([[0.0, 0.0], [1.0, 1.0]]))  # no two pins in a row
    None
    """
    p = np.asarray(layout_xz_mm, float)
    same = np.isclose(p[:, None, 1], p[None, :, 1]) & ~np.eye(len(p), dtype=bool)
    if not same.any():
        return None
    return float(np.linalg.norm(p[:, None] - p[None], axis=-1)[same].min())


def _signed_stats(values) -> dict:
    """mean, std, max, min of the finite values, and max_abs (the largest |value|)."""
    v = np.asarray(values, float)
    out = abs_stats(v)
    if out["n"]:
        out["max_abs"] = float(np.abs(v[np.isfinite(v)]).max())
    return out


def score_envelope(estimates: dict, truth: dict, layout: Layout) -> dict:
    """Envelope estimates against truth (paper 001, Table 2).

    Parameters
    ----------
    estimates : dict
        An envelope estimates payload (:func:`estimate_envelope_dataset`): ``pins`` and ``trials``
        (``trial``, ``centres_xz_mm`` (N, 2), mm, or None, ``correction``, optional
        ``fit_centres_xz_mm``).
    truth : dict
        The dataset's truth.json: per trial ``tips_mm`` (N, 3), mm, and ``grip`` (``offset_x_mm``,
        ``offset_z_mm``, mm; ``rotation_rad``, rad).
    layout : pipeline.envelope.Layout
        The nominal layout (:func:`rig.evaluate.layout_of` of the manifest's component).

    Returns
    -------
    dict
        ``pitch_mm`` (the layout's, :func:`row_pitch_mm`), ``pitch_error_mm`` (signed e = k -
        pitch: mean, std, max, min, n over all trials' adjacent pairs; ``circle_fit`` the same for
        the circle-fit centres), ``correction_error`` (eq. 18) and ``correction_error_rigid``
        (estimated minus true grip: x_mm, z_mm, theta_deg, each with mean, std, max, min and
        max_abs over trials), ``centre_error_mm`` per trial (N, 2) (x, z), and with at least 2
        trials ``per_pin`` (mean_mm, std_mm, bound_mm = |mean| + 3 std over trials, per x and z) and
        ``max_error_mm`` (the largest bound); pins without a centre are left out of their pin's
        statistic; failures as for the pose methods.

    Examples
    --------
    Two trials of the 2-pin part (one row, 10.5 mm apart), pin P1's centre 10 um off either way:

    >>> from rig.core import load_component
    >>> from rig.evaluate import layout_of, score_envelope
    >>> grip = {"offset_x_mm": 0.0, "offset_z_mm": 0.0, "rotation_rad": 0.0}
    >>> truth = {"trials": [{"trial": t, "tips_mm": [[6.0, -5.0, 8.0], [-4.5, -5.0, 8.0]], "grip": grip}
    ...                     for t in range(2)]}
    >>> correction = {"eq18": None, "rigid": {"x_mm": 0.002, "z_mm": 0.0, "theta_deg": 0.01}}
    >>> estimates = {"pins": ["P1", "P2"], "trials": [
    ...     {"trial": 0, "centres_xz_mm": [[6.01, 8.0], [-4.5, 8.0]], "correction": correction},
    ...     {"trial": 1, "centres_xz_mm": [[5.99, 8.0], [-4.5, 8.0]], "correction": correction}]}
    >>> score = score_envelope(estimates, truth, layout_of(load_component("table1-2pin")))
    >>> score["pitch_mm"], score["pitch_error_mm"]["n"], score["pitch_error_mm"]["max"]
    (10.5, 2, 0.01)
    >>> score["correction_error_rigid"]["x_mm"]["max_abs"], score["max_error_mm"]
    (0.002, 0.0424)
    """
    pitch = row_pitch_mm(layout.centres_xz)
    by_trial = {t["trial"]: t for t in truth["trials"]}
    errors, pitch_e = [], []
    failed, degraded = failure_records(estimates, "centres_xz_mm")
    corr = {"eq18": [], "rigid": []}
    for t in estimates["trials"]:
        if t["centres_xz_mm"] is None:
            errors.append(None)
            continue
        c = np.asarray(t["centres_xz_mm"], float)
        tt = by_trial[t["trial"]]
        errors.append(c - np.asarray(tt["tips_mm"], float)[:, [0, 2]])
        if pitch is not None:
            pitch_e.append(pitch_errors(layout, c, pitch))
        grip = tt["grip"]
        for name in corr:
            k = t["correction"][name]
            corr[name].append(
                (np.nan,) * 3
                if k is None
                else (
                    k["x_mm"] - grip["offset_x_mm"],
                    k["z_mm"] - grip["offset_z_mm"],
                    k["theta_deg"] - np.rad2deg(grip["rotation_rad"]),
                )
            )
    keys = ("x_mm", "z_mm", "theta_deg")
    fits = [
        np.asarray(t["fit_centres_xz_mm"], float)
        for t in estimates["trials"]
        if t["centres_xz_mm"] is not None and t.get("fit_centres_xz_mm") is not None
    ]
    fit_pitch = [pitch_errors(layout, c, pitch) for c in fits] if pitch is not None else []
    out = {
        "method": "envelope",
        "settings": estimates.get("settings"),
        "trials": len(estimates["trials"]),
        "failures": len(failed),
        "failed": failed,
        "failure_reasons": count_reasons(failed),
        "degraded": degraded,
        "degraded_reasons": count_reasons(degraded),
        "pitch_mm": pitch,
        "pitch_error_mm": abs_stats(np.concatenate(pitch_e)) if pitch_e else {"n": 0},
        # the same rays, centres from the robust known-radius circle fit instead of the inscribed circle
        "circle_fit": {"pitch_error_mm": abs_stats(np.concatenate(fit_pitch)) if fit_pitch else {"n": 0}},
        "correction_error": {k: _signed_stats([r[i] for r in corr["eq18"]]) for i, k in enumerate(keys)},
        "correction_error_rigid": {k: _signed_stats([r[i] for r in corr["rigid"]]) for i, k in enumerate(keys)},
        "centre_error_mm": errors,
        "max_error_y_mm": None,
    }
    done = np.array([e for e in errors if e is not None])
    if len(done) >= 2:
        mean, std, bound = nan_bounds(done)  # over the trials that have each pin's centre
        out["per_pin"] = [
            {"pin": name, "mean_mm": m.tolist(), "std_mm": s.tolist(), "bound_mm": b.tolist()}
            for name, m, s, b in zip(estimates["pins"], mean, std, bound)
        ]
        out["max_error_mm"] = float(np.nanmax(bound)) if np.isfinite(bound).any() else None
    else:
        out.update(per_pin=None, max_error_mm=None)
    return out
