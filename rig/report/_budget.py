"""The page of a ``rig budget`` folder: the ranked error budget and its bar chart, then the page of
the sweep that ran it (:mod:`rig.report._sweep`).

The folder holds ``budget.json`` (:func:`rig.sweep.run_budget`), ``budget.png`` and ``sweep/``.
"""

from __future__ import annotations

import json
from pathlib import Path

from rig.core import ReportError

from ._common import Report
from ._html import image, num, paragraph, section, table, text_cell
from ._sweep import sweep_report

__all__ = ["budget_table", "budget_report"]


def budget_table(budget: dict) -> str:
    """The ranked table: each run source, the root-sum-square of the single sources, all together,
    all ideal; figures in mm, each a ``data-key`` cell ``budget.LABEL.METRIC``.

    Examples
    --------
    >>> from rig.report._budget import budget_table
    >>> b = {"metrics": ["map.max_error_mm"], "ranked": ["shaft"],
    ...      "sources": [{"source": "shaft", "status": "run", "figures": {"map.max_error_mm": 0.01, "failures": 0}}],
    ...      "rss": {"map.max_error_mm": 0.01}, "all": {"figures": {"map.max_error_mm": 0.012, "failures": 0}},
    ...      "ideal": {"figures": {"map.max_error_mm": 0.0, "failures": 0}}}
    >>> 'data-key="budget.shaft.map.max_error_mm"' in budget_table(b)
    True
    """
    metrics = budget["metrics"]
    by_name = {r["source"]: r["figures"] for r in budget["sources"] if r["status"] == "run"}
    rows = [(str(i + 1), n, by_name[n]) for i, n in enumerate(budget["ranked"])]
    rows += [("", "RSS of singles", budget["rss"]), ("", "all together", budget["all"]["figures"])]
    rows += [("", "all ideal", budget["ideal"]["figures"])]
    keys = {"RSS of singles": "rss", "all together": "all", "all ideal": "ideal"}
    body = []
    for rank, name, f in rows:
        label = keys.get(name, name)
        failures = f.get("failures")
        body.append(
            [text_cell(rank), text_cell(name)]
            + [num(f.get(m), f"budget.{label}.{m}", 5) for m in metrics]
            + [text_cell("" if failures is None else str(failures))]
        )
    return table(["rank", "source", *metrics, "failures"], body)


def _sources_table(budget: dict) -> str:
    words = {"run": "run", "at_ideal": "at ideal in this rig (its cell would be the ideal one; not run)"}
    other = f"no effect on {budget['mode']} trials"
    rows = [
        [text_cell(r["source"]), text_cell(words.get(r["status"], other)), text_cell(r["description"], wrap=True)]
        for r in budget["sources"]
    ]
    return table(["source", "in this budget", "what it is (and its ideal)"], rows)


def budget_report(folder: Path, occlusion: Path | None = None) -> Report:
    """The report of a ``rig budget`` folder (see the module docstring).

    Raises
    ------
    rig.core.ReportError
        ``budget.json`` unreadable, or its chart or its sweep folder missing.
    """
    try:
        budget = json.loads((folder / "budget.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ReportError(f"{folder / 'budget.json'}: cannot be read ({exc}); run rig budget again") from None
    sweep_dir = folder / budget["sweep"]
    if not (sweep_dir / "sweep.json").is_file():
        raise ReportError(f"{sweep_dir}: the budget's sweep is missing; run rig budget again")
    inner = sweep_report(sweep_dir, occlusion)
    head = (
        f"{budget['component']} on {budget['rig']}, {budget['mode']} mode, {budget['trials']} trials per cell "
        f"(the same trials in every cell, seed {budget['seed']}), ranked by {budget['rank_by']}"
    )
    if not (folder / "budget.png").is_file():
        raise ReportError(f"{folder / 'budget.png'}: missing; run rig budget again")
    png = (folder / "budget.png").read_bytes()
    body = "\n".join(
        [
            budget_table(budget),
            paragraph(
                "Each source alone at the rig's level with every other source ideal; RSS: the root-sum-square of "
                "the single sources' figures, beside the figure of all sources together (a difference is an "
                "interaction). Pose: max over pins of |mean| + 3 std, mm; envelope: |pitch error| statistics, mm.",
                note=True,
            ),
            image(png, "error budget bar chart"),
        ]
    )
    sections = [
        section("Error budget", body, "budget"),
        section("Error sources", _sources_table(budget), "sources"),
        *inner.sections,
    ]
    top = budget["ranked"][0] if budget["ranked"] else "-"
    summary = f"budget {budget['component']} on {budget['rig']} ({budget['mode']}): largest source {top}"
    return Report(
        f"rig report: error budget {budget['component']} on {budget['rig']}", [head, *inner.subtitle], sections, summary
    )
