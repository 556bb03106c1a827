"""``rig experiment paper-000``: run the study of a plan and write every output file."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from rig.core import machine_info, software_versions, write_json_atomic

from ._claims import write_summary
from ._figures import FigureData, table2_rows, write_figure, write_table2
from ._paper000 import FIGURES, run_plan


class Progress:
    """A line on stderr each 5 % of the trials (works without a terminal, unlike a bar)."""

    def __init__(self, label: str):
        self.label, self.start, self.last = label, time.perf_counter(), -1.0

    def __call__(self, done: int, total: int) -> None:
        fraction = done / total
        if fraction - self.last >= 0.05 or done == total:
            self.last = fraction
            print(
                f"{self.label}: {fraction:4.0%} of {total} trials, {time.perf_counter() - self.start:.0f} s",
                file=sys.stderr,
                flush=True,
            )


def run_paper000(out_dir: Path, plan, workers: int | None, command: str, progress=True) -> dict:
    """Compute the study of ``plan`` and write every output file into ``out_dir``.

    Returns the payload of ``out_dir/experiment.json``.
    """

    machine = machine_info()
    run = run_plan(plan, workers, Progress("paper-000") if progress else None)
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
