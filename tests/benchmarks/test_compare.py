"""benchmarks/compare.py: the per-pair statistics, the children's arguments, and a compare run."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("bench_compare", ROOT / "benchmarks" / "compare.py")
cmp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cmp)


def test_pair_stats_medians_and_pair_ratios():
    new, old = [3.0, 1.0, 2.0, 4.0], [2.0, 4.0, 4.0, 8.0]
    s = cmp.pair_stats(new, old)
    assert s["new_median"] == 2.5 and s["old_median"] == 4.0
    assert s["ratio"] == pytest.approx(2.5 / 4.0)
    pairs = sorted([3.0 / 2.0, 1.0 / 4.0, 2.0 / 4.0, 4.0 / 8.0])  # repeat i over repeat i
    assert (s["ratio_min"], s["ratio_max"]) == (pairs[0], pairs[-1])
    assert s["ratio_q1"] == pytest.approx(np.interp(0.75, [0, 1], [pairs[0], pairs[1]]))
    assert s["n"] == 4


def test_summarise_keeps_timings_both_sides_have():
    summary = cmp.summarise([{"a": 1.0, "b": 2.0}], [{"a": 2.0}])
    assert list(summary) == ["a"] and summary["a"]["ratio"] == 0.5


def test_child_argv_drops_compare_and_repeats():
    argv = ["--trials", "2", "--compare", "main", "--repeats=3", "--spp", "4", "--repeats", "2", "--compare=x"]
    assert cmp.child_argv(argv) == ["--trials", "2", "--spp", "4"]


def test_compare_runs_both_checkouts_alternately(tmp_path):
    # a benchmark whose timing is the length of the path it imported rig from: the two sides differ
    script = tmp_path / "bench.py"
    script.write_text(
        "import argparse, sys\n"
        f"sys.path.insert(0, {str(ROOT / 'benchmarks')!r})\n"
        "from compare import add_compare_args, child_argv, compare, write_timings\n"
        "import rig\n"
        "p = argparse.ArgumentParser(); add_compare_args(p); a = p.parse_args()\n"
        "if a.compare:\n"
        "    sys.exit(compare(__file__, child_argv(sys.argv[1:]), a.compare, a.repeats))\n"
        "write_timings(a.timings_out, {'path length': float(len(rig.__file__))})\n"
    )
    other = tmp_path / "other"
    (other / "rig").mkdir(parents=True)
    (other / "rig" / "__init__.py").write_text("")
    out = subprocess.run(
        [sys.executable, str(script), "--compare", str(other), "--repeats", "2"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    here, there = len(str(ROOT / "rig" / "__init__.py")), len(str(other / "rig" / "__init__.py"))
    row = next(line for line in out.splitlines() if line.startswith("path length"))
    assert f"{here / there:.3f}" in row.split()
    assert "2 alternating repeats" in out
