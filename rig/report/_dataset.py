"""``rig report`` of a dataset folder after ``rig estimate`` (or ``rig validate``) and ``rig score``.

Reads manifest.json (what was rendered, specs, seed, versions), score.json (the statistics) and
estimates-METHOD.json (stage times, envelope centres, per-view flags).  Keys on the page:
``methods.PATH`` is PATH into score.json (``methods.iterative.max_error_mm``); ``timings.METHOD.STAGE``
is the median over trials of that stage's time in estimates-METHOD.json, ms; ``failures.METHOD.REASON``
and ``degraded.METHOD.REASON`` count score.json's ``failed`` and ``degraded`` records of that reason.
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path

import numpy as np

from rig.core import PAPER_TABLE2_MM, PAPER_TABLE3_MS, EstimateError, ReportError
from rig.evaluate import ESTIMATORS, estimates_path, layout_of, load_manifest, manifest_specs, pitch_errors

from ._common import Report, failure_section, provenance_section
from ._html import esc, fmt, image, num, paragraph, section, table, text_cell
from ._occlusion import load_occlusion, occlusion_section
from ._plots import pitch_histogram_png, tip_errors_png
from ._unscored import unscored_report

__all__ = ["POSE_STAGES", "ENVELOPE_STAGES", "OPEN_PINS", "stage_medians", "dataset_report"]

POSE_STAGES = ("features_ms", "fit_ms")


ENVELOPE_STAGES = ("edges_ms_per_image", "fit_ms", "envelope_ms", "total_ms")


OPEN_PINS = 8  # per-pin tables of parts with more pins start folded


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def stage_medians(estimates: dict) -> dict:
    """Median over trials of each stage's time, ms (None where a stage did not run)."""
    stages = ENVELOPE_STAGES if estimates["method"] == "envelope" else POSE_STAGES
    return {s: _median(t.get(s) for t in estimates["trials"]) for s in stages}


def _summary_table(methods: dict, estimates: dict) -> str:
    rows = []
    for m, s in methods.items():
        per_part = estimates[m]["median_ms_per_part"] if m in estimates else None
        rows.append(
            [
                text_cell(m),
                num(s["trials"], f"methods.{m}.trials", 0),
                num(s["trials"] - s["failures"], digits=0),
                num(s["failures"], f"methods.{m}.failures", 0, bad=s["failures"] > 0),
                num(s["max_error_mm"], f"methods.{m}.max_error_mm"),
                num(s["max_error_y_mm"], f"methods.{m}.max_error_y_mm"),
                num(per_part, digits=1),
            ]
        )
    return table(
        ["method", "trials", "ok", "failures", "max error x, z (mm)", "max error y (mm)", "median ms per part"],
        rows,
        "max error: max over pins of |mean| + 3 std of the tip error over the ok trials (the papers' "
        "statistic; '-' with fewer than 2). ms per part: pose methods features + fit, envelope edges + "
        "fit + envelope; image reading excluded.",
    )


def _per_pin_table(m: str, s: dict) -> str:
    if not s.get("per_pin"):
        return paragraph(f"{m}: fewer than 2 ok trials, no per-pin statistic.", note=True)
    axes = ("x", "y", "z") if len(s["per_pin"][0]["bound_mm"]) == 3 else ("x", "z")
    idx = {a: i for i, a in enumerate(axes)}
    header = (
        ["pin"] + [f"{q} {a} (mm)" for a in ("x", "z") for q in ("mean", "std")] + [f"|m|+3s {a} (mm)" for a in axes]
    )
    rows = []
    for i, p in enumerate(s["per_pin"]):
        key = f"methods.{m}.per_pin.{i}"
        cells = [text_cell(p["pin"])]
        for a in ("x", "z"):
            cells += [
                num(p["mean_mm"][idx[a]], f"{key}.mean_mm.{idx[a]}", signed=True),
                num(p["std_mm"][idx[a]], f"{key}.std_mm.{idx[a]}"),
            ]
        cells += [num(p["bound_mm"][idx[a]], f"{key}.bound_mm.{idx[a]}") for a in axes]
        rows.append(cells)
    worst = max(range(len(s["per_pin"])), key=lambda i: max(s["per_pin"][i]["bound_mm"][idx[a]] for a in ("x", "z")))
    bound = max(s["per_pin"][worst]["bound_mm"][idx[a]] for a in ("x", "z"))
    # long parts fold their tables; the summary line still gives the worst pin
    return (
        f"<details{' open' if len(rows) <= OPEN_PINS else ''}><summary><b>{esc(m)}</b>: {len(rows)} pins, "
        f"worst |m|+3s in x, z {fmt(bound)} mm at {esc(s['per_pin'][worst]['pin'])}</summary>"
        + table(header, rows)
        + "</details>"
    )


def _envelope_section(s: dict, estimates: dict | None, layout) -> str:
    parts = []
    pitch = s["pitch_mm"]
    settings = s.get("settings") or {}
    parts.append(
        paragraph(
            f"envelope {settings.get('envelope', '?')} with {settings.get('angles', '?')} angles; "
            "centres in frame R at the first view's pose",
            note=True,
        )
    )
    if pitch is None:
        parts.append(paragraph("Pitch error (paper 001, Table 2) not defined: no two pins of this part share a row."))
    else:
        rows = [
            [text_cell("paper 001: DP15, hardware")]
            + [num(PAPER_TABLE2_MM[k]) for k in ("mean", "std", "max", "min")]
            + [num(None)]
        ]
        for label, stats, key in (
            ("inscribed circles: e", s["pitch_error_mm"], "methods.envelope.pitch_error_mm"),
            ("circle fit: e", s["circle_fit"]["pitch_error_mm"], "methods.envelope.circle_fit.pitch_error_mm"),
        ):
            rows.append(
                [text_cell(label)]
                + [num(stats.get(k), f"{key}.{k}", signed=k != "std") for k in ("mean", "std", "max", "min")]
                + [num(stats.get("n"), f"{key}.n", 0)]
            )
        parts.append(
            table(
                ["pitch error e = k - pitch", "mean (mm)", "std (mm)", "max (mm)", "min (mm)", "pairs"],
                rows,
                f"e over pins adjacent in a row, pitch {pitch:g} mm; paper 001 does not state its sign convention.",
            )
        )
        if estimates is not None:
            e = [
                pitch_errors(layout, np.asarray(t["centres_xz_mm"], float), pitch)
                for t in estimates["trials"]
                if t["centres_xz_mm"] is not None
            ]
            if e:
                parts.append(
                    image(
                        pitch_histogram_png(
                            np.concatenate(e), pitch, PAPER_TABLE2_MM["max"], "pitch error, inscribed circles"
                        ),
                        "pitch error histogram",
                    )
                )
    rows = []
    for label, c, key in (
        ("eq. 18", s["correction_error"], "correction_error"),
        ("rigid fit", s["correction_error_rigid"], "correction_error_rigid"),
    ):
        rows.append(
            [text_cell(label)]
            + [
                num(c[k].get("max_abs"), f"methods.envelope.{key}.{k}.max_abs", digits=4)
                for k in ("x_mm", "z_mm", "theta_deg")
            ]
        )
    parts.append(table(["correction, max |estimated - true grip|", "x (mm)", "z (mm)", "theta (deg)"], rows))
    return "\n".join(parts)


def _timing_section(estimates: dict) -> str:
    rows = []
    for m, est in estimates.items():
        t = stage_medians(est)
        rows.append(
            [text_cell(m)]
            + [
                num(t.get(s), f"timings.{m}.{s}" if s in t else None, 3)
                for s in ("features_ms", "edges_ms_per_image", "fit_ms", "envelope_ms", "total_ms")
            ]
        )
    p = PAPER_TABLE3_MS
    rows.append(
        [
            text_cell("paper 001: DP15, C++, i5-5200U"),
            num(None),
            num(p["edges_ms_per_image"], digits=3),
            num(None),
            num(p["envelope_ms"] + p["centres_ms"], digits=3),
            num(p["total_ms"], digits=3),
        ]
    )
    return table(
        ["method", "features (ms)", "edges per image (ms)", "fit (ms)", "envelope (ms)", "total (ms)"],
        rows,
        "medians over trials, image reading excluded; features: all views' tip features; the "
        "envelope's edges per image with fitted angles are the whole feature extraction; our "
        "envelope includes the pin centres (the paper's envelope + centres columns). Measured on "
        "the machine that ran rig estimate.",
    )


def dataset_report(folder: Path, occlusion: Path | None = None) -> Report:
    """The report of a scored dataset folder (see the module docstring); of one without truth.json
    (``rig import``), the estimates only (rig/report/_unscored.py)."""
    try:
        manifest = load_manifest(folder, verify_images=False)  # the page reads the scores, not the images
        component, rig = manifest_specs(manifest)
    except EstimateError as exc:
        raise ReportError(str(exc)) from None
    score_path = folder / "score.json"
    if not score_path.is_file() and not (folder / "truth.json").exists():  # camera images (rig import): not scored
        estimates = {
            m: json.loads(estimates_path(folder, m).read_text())
            for m in (*ESTIMATORS, "envelope")
            if estimates_path(folder, m).is_file()
        }
        return unscored_report(folder, manifest, component, rig, estimates)
    if not score_path.is_file():
        raise ReportError(
            f"{score_path} not found: run rig estimate {folder} --method METHOD, then rig score "
            f"{folder} (rig validate writes the estimates, not score.json)"
        )
    methods = json.loads(score_path.read_text())["methods"]
    order = [m for m in (*ESTIMATORS, "envelope") if m in methods] + [
        m for m in methods if m not in (*ESTIMATORS, "envelope")
    ]
    methods = {m: methods[m] for m in order}
    estimates = {
        m: json.loads(estimates_path(folder, m).read_text()) for m in methods if estimates_path(folder, m).is_file()
    }
    settings = manifest["settings"]
    trials, views = settings["trials"], len(manifest["commanded_deg"])
    render = settings.get("render", {})
    subtitle = [
        f"dataset {folder}: {trials} trials x {views} views, seed {settings['seed']}, "
        f"{render.get('spp', '?')} spp ({render.get('variant', '?')}), commanded "
        + ", ".join(f"{a:g}" for a in manifest["commanded_deg"])
        + " deg",
        f"shaft angle error {rig.shaft.amplitude_deg:g} deg ({rig.shaft.model}); methods "
        + ", ".join(methods)
        + f"; scored {_mtime(score_path)}",
    ]
    sections = [section("Summary", _summary_table(methods, estimates), "summary")]
    errors = {m: (s.get("errors_mm") if m != "envelope" else s.get("centre_error_mm")) for m, s in methods.items()}
    body = [_per_pin_table(m, s) for m, s in methods.items()]
    plotted = {m: e for m, e in errors.items() if e and any(x is not None for x in e)}
    if plotted:
        body.append(image(tip_errors_png(plotted, [p.name for p in component.pins]), "tip errors per trial"))
    sections.append(section("Tip errors per method", "\n".join(body), "errors"))
    if "envelope" in methods:
        sections.append(
            section(
                "Envelope (paper 001): pitch error and correction",
                _envelope_section(methods["envelope"], estimates.get("envelope"), layout_of(component)),
                "envelope",
            )
        )
    if estimates:
        sections.append(section("Timings per stage", _timing_section(estimates), "timings"))
    sections.append(
        section(
            "Failures by reason",
            failure_section(
                {m: s.get("failed", []) for m, s in methods.items()},
                {m: s.get("degraded", []) for m, s in methods.items()},
            ),
            "failures",
        )
    )
    pose = next((estimates[m] for m in ESTIMATORS if m in estimates), None)
    sections.append(
        section(
            "Occlusion",
            occlusion_section(component, rig, load_occlusion(folder, occlusion), manifest["commanded_deg"], pose),
            "occlusion",
        )
    )
    facts = [
        ("dataset", str(folder)),
        ("seed", str(settings["seed"])),
        ("trials", str(trials)),
        ("commanded angles (deg)", ", ".join(f"{a:g}" for a in manifest["commanded_deg"])),
        ("render", ", ".join(f"{k} {v}" for k, v in render.items())),
        ("window (px)", str(settings.get("window_px"))),
        ("images", f"{len(manifest.get('checksums', {}))} with SHA-256 checksums in manifest.json"),
        ("rendered with", ", ".join(f"{k} {v}" for k, v in manifest.get("software", {}).items())),
    ]
    for m, est in estimates.items():
        opts = est.get("feature_options") or est.get("settings")
        if opts:
            facts.append((f"{m} options", ", ".join(f"{k} {v}" for k, v in opts.items())))
    specs = {
        f"component {component.name}": component.model_dump(mode="json"),
        f"rig {rig.name}": rig.model_dump(mode="json"),
    }
    sections.append(provenance_section(facts, specs))
    best = min(((s["max_error_mm"], m) for m, s in methods.items() if s["max_error_mm"] is not None), default=None)
    failures = sum(s["failures"] for s in methods.values())
    summary = (
        f"{component.name} on {rig.name}, {trials} trials, {len(methods)} methods"
        + (f", best max error {fmt(best[0])} mm ({best[1]})" if best else "")
        + f", {failures} failures"
    )
    return Report(f"rig report: {component.name} on {rig.name}", subtitle, sections, summary)


def _mtime(path: Path) -> str:
    stamp = datetime.datetime.fromtimestamp(path.stat().st_mtime, datetime.UTC)
    return stamp.strftime("%Y-%m-%d %H:%M UTC")
