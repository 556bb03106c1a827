"""``rig experiment paper-000``: run the study of a plan and write every output file."""

from __future__ import annotations

from pathlib import Path

from rig.core import machine_info, software_versions, write_json_atomic

from ._claims import write_summary
from ._figures import FigureData, table2_rows, write_figure, write_table2
from ._paper000 import FIGURES, run_plan

__all__ = ["run_paper000"]


def run_paper000(out_dir: Path, plan, workers: int | None, command: str, progress=True) -> dict:
    """Compute the study of ``plan`` and write every output file into ``out_dir``.

    Returns the payload of ``out_dir/experiment.json``.  ``progress``: a bar of the trials on stderr.
    """

    machine = machine_info()
    run = run_plan(plan, workers, progress)
    figures = {f.name: FigureData(plan, f, run["cells"]) for f in FIGURES}
    written = []
    for data in figures.values():
        written += write_figure(out_dir, data, plan)
    written += write_table2(out_dir, run["table2"], plan, machine)
    claims, targets, mechanism = write_summary(
        out_dir / "summary.md", figures, table2_rows(run["table2"], plan), run, plan, command
    )
    payload = {
        "experiment": "paper-000",
        "command": command,
        "trials": plan.trials,
        "seed": plan.seed,
        "workers": run["workers"],
        "cells": len(run["cells"]),
        "wall_s": run["wall_s"],
        "targets": [{"target": t, "measured": m, "verdict": v} for t, m, v in targets],
        "claims": [c.__dict__ for c in claims],
        "pin_count_mechanism": mechanism,
        "machine": {"before": machine, "after": machine_info()},
        "software": software_versions(),
    }
    written.append(write_json_atomic(out_dir / "experiment.json", payload))
    written.append(out_dir / "summary.md")
    payload["files"] = [str(p) for p in written]
    return payload
