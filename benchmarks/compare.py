"""Compare mode of the benchmarks: this checkout's code against another git revision, side by side.

A benchmark that supports it takes ``--compare REV`` (a commit, branch or tag of this repository,
or the path of a checkout) and ``--repeats N``.  The same benchmark script then runs as a child
process ``2 N`` times, alternating: once with ``PYTHONPATH`` on this checkout, once on a git
worktree of REV (made in a temporary folder and removed afterwards), and so on.  Each child
measures the benchmark's timings once and writes them as JSON (``--timings-out FILE``); only the
measured sections count, not the child's start-up or imports.  Alternating repeats spread any
drift of the machine's load over both sides.

For every timing the table gives the median over the repeats of each side, the ratio of the
medians (this checkout / REV: below 1 is faster), and the spread of the per-pair ratios (the
repeat i of this checkout over the repeat i of REV): their min-max and interquartile range.

Usage inside a benchmark script (``timings`` a dict name -> seconds measured by one run):

    parser = argparse.ArgumentParser(); add_compare_args(parser); args = parser.parse_args()
    if args.compare:
        return compare(__file__, child_argv(sys.argv[1:]), args.compare, args.repeats)
    ...
    write_timings(args.timings_out, timings)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

__all__ = ["add_compare_args", "child_argv", "compare", "pair_stats", "summarise", "format_table", "write_timings"]


def add_compare_args(parser: argparse.ArgumentParser, repeats: int | None = 5) -> None:
    """Add ``--compare REV``, ``--repeats N`` (default ``repeats``; None: the script has its own
    ``--repeats``) and the children's ``--timings-out FILE``."""
    parser.add_argument(
        "--compare",
        metavar="REV",
        default=None,
        help="time this checkout against git revision REV (or a checkout's path), alternating",
    )
    if repeats is not None:
        parser.add_argument("--repeats", type=int, default=repeats, help="repeats per side in --compare mode")
    parser.add_argument("--timings-out", default=None, help=argparse.SUPPRESS)


def child_argv(argv: list[str]) -> list[str]:
    """The benchmark's command-line arguments without ``--compare``/``--repeats`` (for a child)."""
    out, skip = [], False
    for arg in argv:
        if skip:
            skip = False
            continue
        if arg in ("--compare", "--repeats"):
            skip = True
            continue
        if arg.startswith(("--compare=", "--repeats=")):
            continue
        out.append(arg)
    return out


def write_timings(path: str | None, timings: dict[str, float]) -> None:
    """In a child: write its timings (name -> seconds) and the package it imported, as JSON."""
    if path is None:
        return
    import rig  # what the child ran: this checkout or REV's worktree

    Path(path).write_text(json.dumps({"timings": timings, "code": str(Path(rig.__file__).parent.parent)}))


def pair_stats(new: list[float], old: list[float]) -> dict:
    """Medians of both sides, the ratio of the medians (new / old) and the per-pair ratios' spread.

    Examples
    --------
    >>> s = pair_stats([1.0, 1.2, 0.9], [2.0, 2.0, 2.0])
    >>> s["new_median"], s["old_median"], s["ratio"], s["ratio_min"], s["ratio_max"]
    (1.0, 2.0, 0.5, 0.45, 0.6)
    """
    a, b = np.asarray(new, float), np.asarray(old, float)
    r = a / b
    q1, q3 = np.percentile(r, [25, 75])
    return {
        "new_median": float(np.median(a)),
        "old_median": float(np.median(b)),
        "ratio": float(np.median(a) / np.median(b)),
        "ratio_min": float(r.min()),
        "ratio_max": float(r.max()),
        "ratio_q1": float(q1),
        "ratio_q3": float(q3),
        "n": int(r.size),
    }


def summarise(new_runs: list[dict], old_runs: list[dict]) -> dict:
    """Per timing name present on both sides: :func:`pair_stats` over the repeats."""
    names = [k for k in new_runs[0] if all(k in run for run in new_runs + old_runs)]
    return {k: pair_stats([r[k] for r in new_runs], [r[k] for r in old_runs]) for k in names}


def format_table(summary: dict, rev: str, unit: str = "ms", scale: float = 1e3) -> str:
    """The side-by-side table as text (times in ``unit``: seconds times ``scale``)."""
    width = max([len(k) for k in summary] + [6])
    label = (Path(rev).name if Path(rev).is_dir() else rev)[:12]
    lines = [
        f"{'timing':<{width}}  {'this ' + unit:>10}  {label + ' ' + unit:>16}  {'ratio':>6}  "
        f"{'pair ratios min-max':>19}  {'IQR':>11}"
    ]
    for name, s in summary.items():
        lines.append(
            f"{name:<{width}}  {s['new_median'] * scale:10.3f}  {s['old_median'] * scale:16.3f}  {s['ratio']:6.3f}  "
            f"{s['ratio_min']:8.3f} - {s['ratio_max']:<8.3f}  {s['ratio_q1']:.3f}-{s['ratio_q3']:.3f}"
        )
    return "\n".join(lines)


def _worktree(rev: str, folder: Path) -> Path:
    """A checkout of ``rev``: the path itself if it is a folder, else a new detached worktree."""
    if Path(rev).is_dir():
        return Path(rev).resolve()
    path = folder / "rev"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(path), rev],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return path


def _run_child(script: str, argv: list[str], code: Path, out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(code))
    subprocess.run(
        [sys.executable, script, *argv, "--timings-out", str(out)], check=True, env=env, stdout=subprocess.DEVNULL
    )
    got = json.loads(out.read_text())
    if Path(got["code"]).resolve() != code.resolve():
        raise RuntimeError(f"the child imported rig from {got['code']}, not {code}")
    return got["timings"]


def compare(script: str, argv: list[str], rev: str, repeats: int, unit: str = "ms", scale: float = 1e3) -> int:
    """Run ``script argv`` alternately on this checkout and on ``rev``, ``repeats`` times each; print
    the table (:func:`format_table`) and return 0.

    Parameters
    ----------
    script : str
        The benchmark script (its ``__file__``): run from this checkout on both sides.
    argv : list of str
        Its arguments for each child (:func:`child_argv`).
    rev : str
        A git revision of this repository, or a folder holding a checkout.
    repeats : int
        Runs per side, at least 1.
    unit, scale : str, float
        How the table shows the seconds the children report.
    """
    if repeats < 1:
        raise SystemExit("--repeats must be at least 1")
    tmp = Path(tempfile.mkdtemp(prefix="rig-compare-"))
    made = not Path(rev).is_dir()
    try:
        other = _worktree(rev, tmp)
        new_runs, old_runs = [], []
        for i in range(repeats):
            # alternate which side goes first, so neither always runs on a warmer machine
            order = (("new", ROOT), ("old", other)) if i % 2 == 0 else (("old", other), ("new", ROOT))
            for side, code in order:
                timings = _run_child(script, argv, code, tmp / f"{side}-{i}.json")
                (new_runs if side == "new" else old_runs).append(timings)
            print(f"repeat {i + 1}/{repeats} done", file=sys.stderr, flush=True)
        summary = summarise(new_runs, old_runs)
        print(f"{Path(script).name} {' '.join(argv)}: this checkout ({ROOT}) vs {rev}, {repeats} alternating repeats")
        print(format_table(summary, rev, unit, scale))
        print("ratio: median here / median of REV (below 1: faster here); pair ratios: repeat i here / repeat i of REV")
        return 0
    finally:
        if made and (tmp / "rev").exists():
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tmp / "rev")],
                check=False,
                stdout=subprocess.DEVNULL,
            )
        shutil.rmtree(tmp, ignore_errors=True)
