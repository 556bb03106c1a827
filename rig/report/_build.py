"""``rig report DIR``: one static, self-contained HTML page (DIR/report.html) of a run.

DIR is either a budget folder (``rig budget``: budget.json and its sweep; see :mod:`rig.report._budget`), a
sweep output folder (``rig sweep``: sweep.json, cells.json, trials.parquet; see
:mod:`rig.report._sweep`) or a scored dataset folder (``rig estimate`` + ``rig score`` or
``rig validate`` + ``rig score``: manifest.json, score.json; see :mod:`rig.report._dataset`).  Either page
has a header saying what was run, a summary table, then error tables and plots per method, the envelope's
pitch error, timings per stage, failures by reason, occlusion (:mod:`rig.report._occlusion`) and
provenance.  Images are inlined, the CSS is inline and the one script only checks the images
(:mod:`rig.report._html`), so the file opens from disk anywhere.
"""

from __future__ import annotations

from pathlib import Path

from rig.core import ReportError, write_bytes_atomic

from ._budget import budget_report
from ._common import Report
from ._dataset import dataset_report
from ._html import page
from ._sweep import sweep_report

__all__ = ["build_report", "write_report"]


def build_report(folder: str | Path, occlusion: str | Path | None = None) -> Report:
    """The report of a sweep or a scored dataset folder.

    Raises
    ------
    ReportError when DIR is neither, or lacks what the page needs (the message says what to run)
    """
    folder = Path(folder)
    occlusion = Path(occlusion) if occlusion is not None else None
    if not folder.is_dir():
        raise ReportError(f"{folder}: not a folder")
    if (folder / "budget.json").is_file():
        return budget_report(folder, occlusion)
    if (folder / "sweep.json").is_file():
        return sweep_report(folder, occlusion)
    if (folder / "manifest.json").is_file():
        return dataset_report(folder, occlusion)
    raise ReportError(
        f"{folder}: neither a sweep folder (sweep.json; rig sweep) nor a dataset folder "
        f"(manifest.json; rig render or rig validate)"
    )


def write_report(
    folder: str | Path, occlusion: str | Path | None = None, out: str | Path | None = None
) -> tuple[Path, Report]:
    """Build the report and write it atomically to ``out`` (default DIR/report.html).

    Parameters
    ----------
    folder : str or os.PathLike
        A sweep output folder (``rig sweep``: sweep.json, cells.json, trials.parquet) or a scored
        dataset folder (manifest.json, score.json).
    occlusion : str or os.PathLike, optional
        ``rig occlusion --json`` output (or a folder holding it) to show; default DIR/occlusion/.
    out : str or os.PathLike, optional
        Where to write the page (default DIR/report.html).

    Returns
    -------
    path : pathlib.Path
        The page written: one self-contained HTML file (images inlined, inline CSS).
    report : Report
        The page before it was written: ``title``, ``subtitle``, ``sections`` and a one-line
        ``summary``.

    Raises
    ------
    rig.core.ReportError
        DIR is neither a sweep nor a dataset folder, or lacks what the page needs (the message says
        what to run).
    rig.core.DiskFullError
        No space left while writing the page.

    Examples
    --------
    Reads a finished sweep or a scored dataset (and draws its plots with matplotlib);
    ``rig report outputs/demo-dp15 --occlusion outputs/occ/dp15.json`` runs it::

        from rig.report import write_report

        path, report = write_report("outputs/demo-dp15", occlusion="outputs/occ/dp15.json")
        print(f"wrote {path}: {report.summary}")
    """
    report = build_report(folder, occlusion)
    html = page(report.title, report.subtitle, report.sections)
    path = write_bytes_atomic(Path(out) if out is not None else Path(folder) / "report.html", html.encode())
    return path, report
