"""``rig report`` of a ``rig sweep`` output folder.

Reads sweep.json (the resolved definition: cells with their specs), cells.json (per cell and
method), trials.parquet (or trials.csv; one row per cell, trial and method) and run.json (where,
how fast).  Keys on the page: ``cells.CELL.METHOD.FIELD`` is FIELD of that record of cells.json
(``cells.0.iterative.max_error_mm``; ``...abs_pitch_error_mm.max`` for the envelope);
``summary.METHOD.trials`` / ``failures`` are sums over its cells (``failures.METHOD.REASON`` those of
one reason), ``summary.METHOD.best_max_error_mm``
/ ``worst_max_error_mm`` the least and largest ``max_error_mm`` over them; ``timings.METHOD.COLUMN``
is the median of that column of the trial table over the method's rows (NaN left out); ``run.PATH``
is PATH into run.json.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rig.core import PAPER_TABLE2_MM, ComponentSpec, ReportError, RigSpec, json_line
from rig.evaluate import row_pitch_mm

from ._common import Report, failure_section, provenance_section
from ._html import fmt, image, num, paragraph, section, table, text_cell
from ._occlusion import load_occlusion, occlusion_section
from ._plots import error_vs_axis_png, pitch_histogram_png

__all__ = [
    "NUMERIC_AXES",
    "TIMING_COLUMNS",
    "OCCLUSION_COMPONENTS",
    "load_sweep_outputs",
    "varied_axes",
    "sweep_report",
]

NUMERIC_AXES = ("angle_error_deg", "runout_um", "noise_um", "bit_depth", "spp", "pins", "views")


TIMING_COLUMNS = ("render_s", "features_ms", "fit_ms", "envelope_ms", "task_s")


OCCLUSION_COMPONENTS = 4  # polar plots for at most this many distinct components


def load_sweep_outputs(folder: Path) -> tuple[dict, list[dict], object, dict]:
    """(sweep.json, cells.json records, the trial table as a pandas DataFrame, run.json or {})."""
    import pandas as pd  # deferred: 0.4 s to import, only a sweep's page needs it

    sweep = json.loads((folder / "sweep.json").read_text())
    if not (folder / "cells.json").is_file():
        raise ReportError(
            f"{folder / 'cells.json'} not found: the sweep has not finished; run the same sweep "
            f"into {folder} again to complete it"
        )
    cells = json.loads((folder / "cells.json").read_text())
    cells = cells["cells"] if isinstance(cells, dict) else cells
    if (folder / "trials.parquet").is_file():
        trials = pd.read_parquet(folder / "trials.parquet")
    elif (folder / "trials.csv").is_file():
        trials = pd.read_csv(folder / "trials.csv", keep_default_na=False, na_values=[""])
    else:
        raise ReportError(f"{folder}: no trials.parquet or trials.csv (an unfinished rig sweep?)")
    run = json.loads((folder / "run.json").read_text()) if (folder / "run.json").is_file() else {}
    return sweep, cells, trials, run


def varied_axes(cells: list[dict]) -> list[str]:
    """Override axes that take more than one value over the cells (numeric ones to plot against)."""
    return [a for a in NUMERIC_AXES if a in cells[0] and len({c.get(a) for c in cells}) > 1]


def _methods(cells: list[dict]) -> list[str]:
    return list(dict.fromkeys(c["method"] for c in cells))


def _summary_table(cells: list[dict], trials) -> str:
    rows = []
    for m in _methods(cells):
        mine = [c for c in cells if c["method"] == m]
        errs = [c["max_error_mm"] for c in mine if c["max_error_mm"] is not None]
        failures = sum(c["failures"] for c in mine)
        task = trials.loc[trials["method"] == m, "task_s"].median()
        rows.append(
            [
                text_cell(m),
                num(len(mine), digits=0),
                num(sum(c["trials"] for c in mine), f"summary.{m}.trials", 0),
                num(failures, f"summary.{m}.failures", 0, bad=failures > 0),
                num(min(errs) if errs else None, f"summary.{m}.best_max_error_mm"),
                num(max(errs) if errs else None, f"summary.{m}.worst_max_error_mm"),
                num(float(task), digits=3),
            ]
        )
    return table(
        [
            "method",
            "cells",
            "trials",
            "failures",
            "best cell max error (mm)",
            "worst cell max error (mm)",
            "median task (s)",
        ],
        rows,
        "max error: per cell, max over pins of |mean| + 3 std of the tip error over its ok trials, x and z "
        "(the papers' statistic); best and worst over the cells. Task: render + estimate + score of one "
        "trial inside its worker.",
    )


def _cells_table(cells: list[dict]) -> str:
    envelope = any(c["method"] == "envelope" for c in cells)
    header = [
        "cell",
        "settings",
        "method",
        "trials",
        "ok",
        "failures",
        "max error x, z (mm)",
        "max error y (mm)",
        "median task (s)",
        "median fit (ms)",
    ] + (["|e| mean (mm)", "|e| max (mm)"] if envelope else [])
    rows = []
    for c in cells:
        key = f"cells.{c['cell']}.{c['method']}"
        row = [
            num(c["cell"], digits=0),
            text_cell(c["cell_key"]),
            text_cell(c["method"]),
            num(c["trials"], f"{key}.trials", 0),
            num(c["ok"], f"{key}.ok", 0),
            num(c["failures"], f"{key}.failures", 0, bad=c["failures"] > 0),
            num(c["max_error_mm"], f"{key}.max_error_mm"),
            num(c["max_error_y_mm"], f"{key}.max_error_y_mm"),
            num(c.get("median_task_s"), f"{key}.median_task_s", 3),
            num(c.get("median_fit_ms"), f"{key}.median_fit_ms", 3),
        ]
        if envelope:
            p = c.get("abs_pitch_error_mm") or {}
            row += [
                num(p.get("mean"), f"{key}.abs_pitch_error_mm.mean" if "mean" in p else None),
                num(p.get("max"), f"{key}.abs_pitch_error_mm.max" if "max" in p else None),
            ]
        rows.append(row)
    return table(
        header,
        rows,
        "settings: the cell's overrides of the base specs"
        + ("; |e| = |k - pitch| over pins adjacent in a row (envelope)" if envelope else ""),
    )


def _error_plots(cells: list[dict], axes: list[str]) -> str:
    if not axes:
        return paragraph("No numeric override axis takes more than one value: nothing to plot against.", note=True)
    parts = []
    for axis in axes:
        others = [a for a in axes if a != axis]
        series = {}
        for m in _methods(cells):
            lines = {}
            for c in (c for c in cells if c["method"] == m):
                label = ", ".join(f"{o}={c[o]:g}" for o in others)
                xs, ys = lines.setdefault(label, ([], []))
                xs.append(c[axis])
                ys.append(None if c["max_error_mm"] is None else c["max_error_mm"] * 1e3)
            series[m] = lines
        parts.append(f"<h3>max error against {axis}</h3>")
        parts.append(image(error_vs_axis_png(axis, series, "max error x, z (um)"), f"max error vs {axis}"))
    return "\n".join(parts)


def _pitch_section(sweep: dict, trials) -> str:
    rows = trials[(trials["method"] == "envelope") & (trials["status"] == "ok")]
    specs = {c["cell"]: c for c in sweep["cells"]}
    by_pitch: dict[float, list] = {}
    for cell, group in rows.groupby("cell"):
        pitch = row_pitch_mm(ComponentSpec.model_validate(specs[int(cell)]["component"]).layout_xz_mm)
        if pitch is None:
            continue
        e = [x for s in group["pitch_errors_mm"] if isinstance(s, str) and s for x in json.loads(s) if x is not None]
        by_pitch.setdefault(pitch, []).extend(e)
    if not by_pitch:
        return paragraph("No envelope trial with pins adjacent in a row: no pitch error.", note=True)
    return "\n".join(
        image(
            pitch_histogram_png(e, pitch, PAPER_TABLE2_MM["max"], f"pitch {pitch:g} mm, all cells"),
            f"pitch error histogram {pitch:g} mm",
        )
        for pitch, e in by_pitch.items()
        if e
    )


def _timing_table(trials) -> str:
    rows = []
    for m, group in trials.groupby("method", sort=False):
        medians = {col: float(group[col].median()) for col in TIMING_COLUMNS}  # NaN: the stage never ran
        rows.append(
            [text_cell(m)] + [num(v, None if np.isnan(v) else f"timings.{m}.{col}", 3) for col, v in medians.items()]
        )
    return table(
        ["method", "render (s)", "features (ms)", "fit (ms)", "envelope (ms)", "task (s)"],
        rows,
        "medians over the method's trials (all cells); render 0 in analytic mode; a task renders once "
        "for all its methods, so its render and task times repeat on each method's row",
    )


def _failures(trials) -> str:
    """Failed rows of the trial table by reason (the estimator's code, else the error), per method."""
    failed = trials[trials["status"] != "ok"]
    records = {}
    for r in failed.itertuples():
        reason = getattr(r, "reason", "") or ""
        records.setdefault(r.method, []).append(
            {
                "reason": reason if isinstance(reason, str) else "",
                "error": r.error,
                "cell": int(r.cell),
                "trial": int(r.trial),
            }
        )
    return failure_section(records)


def _flatten(prefix: str, value, out: list):
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}", v, out)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        out.append((prefix, value))
    elif value is not None and not isinstance(value, list):
        out.append((prefix, str(value)))


def _run_table(run: dict) -> str:
    if not run:
        return paragraph("No run.json.", note=True)
    entries = []
    _flatten("run", run, entries)
    rows = [
        [
            text_cell(k[4:]),
            num(v, k, 0 if isinstance(v, int) else 3) if not isinstance(v, str) else text_cell(v, wrap=True),
        ]
        for k, v in entries
    ]
    return table(
        ["run", "value"], rows, "run.json as written by rig sweep: where it ran, what it computed or resumed, how fast"
    )


def sweep_report(folder: Path, occlusion: Path | None = None) -> Report:
    """The report of a sweep output folder (see the module docstring)."""
    sweep, cells, trials, run = load_sweep_outputs(folder)
    if not cells:
        raise ReportError(f"{folder / 'cells.json'} has no cells")
    axes = varied_axes(cells)
    methods = _methods(cells)
    n_cells = len({c["cell"] for c in cells})
    subtitle = [
        f"sweep {sweep.get('name', folder.name)} ({sweep.get('mode', '?')} mode): base {sweep.get('component')} "
        f"on {sweep.get('rig')}, seed {sweep.get('seed')}, {sweep.get('trials')} trials per cell, {n_cells} "
        f"cells, methods " + ", ".join(methods),
        "varied: "
        + (", ".join(axes) or "nothing numeric")
        + (f"; ran on {run['scheduler']}" if "scheduler" in run else "")
        + (f", started {run['started']}" if "started" in run else ""),
    ]
    if sweep.get("description"):
        subtitle.insert(1, sweep["description"])
    sections = [
        section("Summary", _summary_table(cells, trials), "summary"),
        section("Cells", _cells_table(cells), "cells"),
        section("Error against the swept settings", _error_plots(cells, axes), "errors"),
    ]
    if "envelope" in methods:
        sections.append(section("Envelope (paper 001): pitch error", _pitch_section(sweep, trials), "envelope"))
    sections.append(section("Timings per stage", _timing_table(trials), "timings"))
    sections.append(section("Failures by reason", _failures(trials), "failures"))
    found = load_occlusion(folder, occlusion)
    seen, occ_parts = set(), []
    for c in sweep["cells"]:
        name = c["component"]["name"]
        if name in seen or len(seen) >= OCCLUSION_COMPONENTS:
            continue
        seen.add(name)
        component, rig = ComponentSpec.model_validate(c["component"]), RigSpec.model_validate(c["rig"])
        occ_parts.append(f"<h3>{name} (cell {c['cell']}: {c['cell_key']})</h3>")
        occ_parts.append(
            occlusion_section(component, rig, found if len(seen) == 1 else None, rig.shooting.angles_deg, None)
        )
    if sweep.get("mode") == "analytic":
        occ_parts.insert(
            0,
            paragraph(
                "Analytic mode projects the tips in closed form and does not model occlusion: "
                "the plots show where a rendered run of these cells would see touching "
                "silhouettes.",
                note=True,
            ),
        )
    sections.append(section("Occlusion", "\n".join(occ_parts), "occlusion"))
    sections.append(section("Run", _run_table(run), "run"))
    facts = [
        (k, json_line(sweep[k]) if isinstance(sweep[k], (dict, list)) else str(sweep[k]))
        for k in (
            "name",
            "component",
            "rig",
            "seed",
            "trials",
            "mode",
            "methods",
            "grid",
            "cell_list",
            "envelope",
            "images",
        )
        if sweep.get(k) is not None
    ]
    facts.append(("cell seeds", ", ".join(f"{c['cell']}: {c['seed']}" for c in sweep["cells"] if "seed" in c)[:2000]))
    if sweep.get("software"):
        facts.append(("sweep run with", ", ".join(f"{k} {v}" for k, v in sweep["software"].items())))
    base = sweep["cells"][0]
    specs = {f"cell {base['cell']} component": base["component"], f"cell {base['cell']} rig": base["rig"]}
    sections.append(provenance_section(facts, specs))
    errs = [c["max_error_mm"] for c in cells if c["max_error_mm"] is not None]
    failures = sum(c["failures"] for c in cells)
    summary = (
        f"sweep {sweep.get('name', folder.name)}, {n_cells} cells x {len(methods)} methods, "
        f"{len(trials)} trial rows, max error {fmt(min(errs)) if errs else '-'}-{fmt(max(errs)) if errs else '-'}"
        f" mm over cells, {failures} failures"
    )
    return Report(f"rig report: sweep {sweep.get('name', folder.name)}", subtitle, sections, summary)
