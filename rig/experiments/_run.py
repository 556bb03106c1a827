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

    Parameters
    ----------
    out_dir : pathlib.Path
        Folder to write into (created if missing): Figs. 4-8 and Table 2 as PNG, CSV and JSON,
        ``summary.md`` (every claim of the paper checked) and ``experiment.json``.
    plan : Plan
        What to compute (:class:`Plan`, or :func:`reduced_plan` for a smoke run).
    workers : int or None
        Parallel processes (None: every core; 1 runs in this process).
    command : str
        The command line, recorded in ``experiment.json`` and ``summary.md``.
    progress : bool, optional
        Show the progress bar.

    Returns
    -------
    dict
        ``experiment``, ``command``, ``trials``, ``seed``, ``workers``, ``cells`` (count), ``wall_s``,
        ``targets`` (target, measured, verdict), ``claims`` (the paper's claims with their
        verdicts), ``pin_count_mechanism``, ``machine``, ``software`` and ``files`` (every file
        written).

    Raises
    ------
    rig.core.DiskFullError
        No space left while writing the outputs.

    Examples
    --------
    Runs the whole study (hours at 2000 trials, a minute with ``--reduced``);
    ``rig experiment paper-000 --out outputs/paper-000 --reduced`` runs it::

        from pathlib import Path

        from rig.experiments import reduced_plan, run_paper000

        payload = run_paper000(Path("outputs/paper-000"), reduced_plan(), None, "rig experiment paper-000 --reduced")
        [(t["target"], t["verdict"]) for t in payload["targets"]]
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
