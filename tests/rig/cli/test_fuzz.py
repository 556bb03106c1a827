"""No traceback from any argument: argument vectors for every subcommand, built from its parser
(right and wrong types, out-of-range numbers, NaN and inf, missing, unwritable and dataset paths,
very long strings), run in-process.  Each must end in exit 0, 1 or 2 with at most one
``rig: error:`` line, never a traceback, with the dataset's manifest, truth and images as they
were and nothing outside the test's folder touched.

The commands' long work (rendering, the paper's study, the pipeline over a dataset, a report) is
replaced by a stand-in that stops the command where the work would start: the arguments are what
is under test here; every command's real run on tiny inputs is in test_json_files.py.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import os
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import rig.cli._budget as cli_budget
import rig.cli._envelope as cli_envelope
import rig.cli._estimate as cli_estimate
import rig.cli._experiment as cli_experiment
import rig.cli._occlusion as cli_occlusion
import rig.cli._regress as cli_regress
import rig.cli._render as cli_render
import rig.cli._report as cli_report
import rig.cli._sweep as cli_sweep
from rig.cli import main
from rig.cli._common import path_arg
from rig.cli._main import build_parser

ROOT = Path(__file__).parents[3]
EXAMPLES = 1000


class Reached(Exception):
    """Raised by the stand-ins: the arguments were accepted and the long work would start here."""


def _reached(*args, **kwargs):
    raise Reached


# the long work of each command, by the name its cli module calls it by
STAND_INS = [
    (cli_render, "render_dataset"),
    (cli_render, "check_render"),
    (cli_render, "check_shiny"),
    (cli_estimate, "validate_payload"),
    (cli_estimate, "check_edges"),
    (cli_experiment, "run_paper000"),
    (cli_experiment, "run_bench"),
    (cli_sweep, "run_sweep"),
    (cli_budget, "run_budget"),
    (cli_occlusion, "render_check"),
    (cli_envelope, "run_study"),
    (cli_regress, "regress"),
    (cli_regress, "make_baseline"),
    (cli_report, "write_report"),
]

LONG = "x" * 300  # longer than any file name the OS takes (255 bytes)

INTS = ["-1", "0", "1", "2", "3", "10000000", "18446744073709551616", "-99999999999999999999", "1.5", "x", ""]
FLOATS = ["-1", "0", "0.25", "1", "45", "400", "1e300", "1e-300", "nan", "inf", "-inf", "abc", ""]
PATHS = [
    "{tmp}/new/out.json",
    "{tmp}/out",
    "rel-out.json",
    "{tmp}",
    "{tmp}/afile.txt",
    "{tmp}/afile.txt/x.json",
    "/proc/nope/x.json",
    "{ds}",
    "{ds}/truth.json",
    "{ds}/manifest.json",
    "{ds}/images",
    "{ds}/images/trial_0000/view_00.png",
    "{ds}/baseline.json",
    "{ds}/sub/x.json",
    "{tmp}/sweep.toml",
    "{tmp}/bad.toml",
    "{tmp}/binary.bin",
    "{tmp}/" + LONG,
    "{tmp}/" + "a/" * 2100,  # longer than any path the OS takes (4096 bytes)
    "",
]
SPECS = [
    "table1-2pin",
    "default",
    "no-such",
    "{tmp}/binary.bin",
    "{tmp}/bad.toml",
    "{tmp}/afile.txt",
    "{ds}/manifest.json",
    "{tmp}",
    LONG,
    "",
]
STRINGS = {
    "component": SPECS,
    "rig": SPECS,
    "angles": ["paper", "auto", "0,90,200", "0,nan", "45", "0,1000", "", LONG],
    "estimator": ["iterative", "map", "bogus", ""],
    "variant": ["bogus_mono", "scalar_rgb", ""],
    "tolerance": ["0.05", "5%", "-1", "nan", "x", ""],
    "tolerance_mm": ["0.0001", "-1", "inf", "x", ""],
    "name": ["paper-000", "bogus", ""],
    "roughness": ["0.05,0.4", "0", "1.5", "0.1,nan", "x", ""],
}
SKIPPED = {"scheduler"}  # an address makes Dask connect (and wait) rather than refuse
ALWAYS = {"trials", "cell_trials", "timing_trials"}  # given (small, or refused), never the long default


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


SUBCOMMANDS = _subparsers()


def _values(action: argparse.Action) -> st.SearchStrategy[str]:
    """Right and wrong text for one argument, from its type, choices and name."""
    if action.choices:
        return st.sampled_from([*map(str, action.choices), "bogus"])
    if action.type is int:
        return st.sampled_from(INTS)
    if action.type is float:
        return st.sampled_from(FLOATS)
    if action.type in (path_arg, Path):  # Path: a command that takes its paths as they are
        return st.sampled_from(PATHS)
    return st.sampled_from(STRINGS.get(action.dest, ["x", "", LONG]))


@st.composite
def argument_vectors(draw) -> list[str]:
    """One ``rig`` command line: a subcommand and some of its arguments (each required one
    usually there), or now and then a top-level oddity."""
    if draw(st.integers(0, 30)) == 0:
        return draw(st.sampled_from([[], ["--version"], ["bogus-command"], ["--help"]]))
    name = draw(st.sampled_from(sorted(SUBCOMMANDS)))
    argv = [name]
    for action in SUBCOMMANDS[name]._actions:
        if isinstance(action, argparse._HelpAction):
            if draw(st.integers(0, 40)) == 0:
                argv.append("--help")
            continue
        if action.dest in SKIPPED:
            continue
        if not action.option_strings:  # positional
            if draw(st.integers(0, 15)) > 0:
                argv.append(draw(_values(action)))
            continue
        if action.dest in ALWAYS:
            wanted = True
        elif action.required:
            wanted = draw(st.integers(0, 15)) > 0
        else:
            wanted = draw(st.booleans())
        if not wanted:
            continue
        flag = draw(st.sampled_from(action.option_strings))
        if action.nargs == 0:  # store_true, --crop / --no-crop
            argv.append(flag)
        elif action.nargs == "+":
            argv += [flag, *draw(st.lists(_values(action), min_size=0, max_size=3))]
        else:
            argv += [flag, draw(_values(action))]
    return argv


def _protected(ds: Path) -> dict:
    """The dataset's manifest, truth and images with their SHA-256: no command may change them."""
    files = [ds / "manifest.json", ds / "truth.json", *sorted((ds / "images").rglob("*"))]
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in files if p.is_file()}


def _repo_state() -> dict:
    """Every file of the checkout outside .git and caches, with its size and modification time."""
    state = {}
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in (".git", "__pycache__", ".hypothesis", ".pytest_cache")]
        for f in files:
            st_ = os.stat(os.path.join(folder, f))
            state[os.path.join(folder, f)] = (st_.st_size, st_.st_mtime_ns)
    return state


@pytest.fixture(scope="module")
def place(tmp_path_factory):
    """A folder to run in: a copy of the committed 4-pin dataset (with its baseline), a file, a
    tiny sweep file and a bad spec."""
    tmp = tmp_path_factory.mktemp("fuzz")
    ds = tmp / "ds"
    shutil.copytree(ROOT / "tests/data/regress-4pin", ds)
    (tmp / "afile.txt").write_text("a file, not a folder\n")
    (tmp / "sweep.toml").write_text("trials = 2\n[grid]\nviews = [4]\n")
    (tmp / "bad.toml").write_text("[camera\n")
    (tmp / "binary.bin").write_bytes(bytes(range(256)))
    return tmp, ds


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``rig argv`` in-process: (exit status, stdout, stderr); a stand-in reached counts as exit 0."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: 0 for --help and --version, 2 for a bad argument
            code = exc.code if isinstance(exc.code, int) else 2
        except Reached:
            code = 0
    return code, out.getvalue(), err.getvalue()


def check_one(argv_template: list[str], tmp: Path, ds: Path) -> None:
    argv = [a.format(tmp=tmp, ds=ds) for a in argv_template]
    before = _protected(ds)
    try:
        code, _, err = run_cli(argv)
    except Exception as exc:  # noqa: BLE001 - any escape is the failure under test
        pytest.fail(f"rig {' '.join(a[:60] for a in argv_template)} raised {type(exc).__name__}: {exc}")
    shown = " ".join(a[:60] for a in argv_template)
    assert code in (0, 1, 2), f"rig {shown}: exit {code}\n{err[-2000:]}"
    assert "Traceback" not in err, f"rig {shown}:\n{err[-2000:]}"
    assert err.count("rig: error:") <= 1, f"rig {shown}:\n{err[-2000:]}"
    assert _protected(ds) == before, f"rig {shown} changed the dataset's manifest, truth or images"


@pytest.fixture(scope="module")
def stand_ins():
    with pytest.MonkeyPatch.context() as mp:
        for module, name in STAND_INS:
            mp.setattr(module, name, _reached)
        yield


@pytest.fixture(scope="module")
def in_place(place, stand_ins):
    """Run from inside the test's folder (relative paths land there); the checkout is compared
    before and after the whole test."""
    tmp, ds = place
    old = os.getcwd()
    run_cli(["info"])  # the first run's imports (Mitsuba) before the checkout's state is taken
    repo = _repo_state()
    os.chdir(tmp)
    try:
        yield tmp, ds
    finally:
        os.chdir(old)
    assert _repo_state() == repo, "a command wrote into the checkout"


# what the first runs of this test found, kept as explicit examples
FOUND = [
    # mkdir's OSError escaped
    (["simulate", "--trials", "2", "--json", "/proc/nope/x.json"], "rig: error: cannot write /proc/nope/x.json"),
    # ran, reporting a 40 mm error
    (["simulate", "--trials", "2", "--angle-error-deg", "400"], "rig: error: --angle-error-deg: must be <= 90"),
    # numpy's ValueError escaped
    (["simulate", "--trials", "2", "--seed", "-1"], "rig: error: --seed must be a whole number"),
    # a (K, K) array of 75 GB
    (["simulate", "--trials", "2", "--views", "100000"], "rig: error: --views must be at most 360"),
    # KeyError 'mean' printing a pitch error over no pairs
    (["envelope-study", "--component", "table1-2pin", "--trials", "0"], "rig: error: --trials must be at least 1"),
    # overwrote the dataset's truth with the simulation
    (["simulate", "--trials", "2", "--json", "{ds}/truth.json"], "would overwrite the dataset's truth.json"),
    (["mesh", "--component", "table1-2pin", "--out", "{ds}/images"], "is the dataset's images folder"),
    # File name too long from Path.is_file, in the spec loader, the sweep loader and every dataset reader
    (["simulate", "--trials", "2", "--component", LONG], "rig: error: "),
    (["sweep", "{tmp}/" + LONG, "--out", "{tmp}/s"], "rig sweep: error: argument sweep: "),
    (["score", "{tmp}/" + "a/" * 2100], "rig score: error: argument dir: a path of "),
    (["mesh", "--component", "table1-2pin", "--out", "{tmp}/" + LONG], "more than the OS takes (255)"),
    # a binary sweep file: UnicodeDecodeError from tomllib
    (["sweep", "{tmp}/binary.bin", "--out", "{tmp}/s"], "binary.bin: not UTF-8 text"),
    # the pose fit's ValueError escaped: two views of two pins are too few equations
    (["simulate", "--trials", "2", "--views", "2"], "fit cannot solve this cell: 8 equations for 9 unknowns"),
]


@pytest.mark.parametrize("argv, needle", FOUND, ids=[" ".join(a[1:])[:60] for a, _ in FOUND])
def test_found_argument_is_refused_in_one_line(in_place, argv, needle):
    tmp, ds = in_place
    before = _protected(ds)
    code, _, err = run_cli([a.format(tmp=tmp, ds=ds) for a in argv])
    assert code == 2 and "Traceback" not in err, err
    assert err.count("error:") == 1 and needle in err, err
    assert _protected(ds) == before


# every bound on a command-line number: (the command line, what its one line must say)
J = ["--json", "{tmp}/b.json"]
FLAG_BOUNDS = [
    (["simulate", "--trials", "2000000"], "--trials must be at most 1000000, got 2000000: the statistic"),
    (["simulate", "--trials", "2", "--seed", "-1"], "--seed must be a whole number from 0 to"),
    (["simulate", "--outer-iterations", "5000"], "--outer-iterations must be at most 1000"),
    (["simulate", "--views", "400"], "--views must be at most 360, got 400: more than one view a degree"),
    (["simulate", "--angle-error-deg", "400"], "--angle-error-deg: must be <= 90 (got 400.0): a shaft angle error"),
    (["simulate", "--noise-um", "1e6"], "--noise-um: must be <= 100 (got 1000000.0): noise over 100 um"),
    (["simulate", "--noise-um", "-1"], "--noise-um: must be >= 0"),
    (["simulate", "--resolution-px", "50"], "--resolution-px: must be <= 10 (got 50.0): an edge quantised"),
    (["simulate", "--resolution-px", "nan"], "--resolution-px: must be a finite number"),
    (["demo", "--trials", "2000000"], "--trials must be at most 1000000"),
    (["demo", "--trials", "2", "--seed", str(2**64)], "--seed must be a whole number from 0 to"),
    (["demo", "--trials", "2", "--angle-error-deg", "inf"], "--angle-error-deg: must be a finite number"),
    (["render", "--component", "table1-2pin", "--out", "{tmp}/r", "--trials", "2000000"], "--trials must be at most"),
    (["render", "--component", "table1-2pin", "--out", "{tmp}/r", "--seed", "-5"], "--seed must be a whole number"),
    (["render", "--component", "table1-2pin", "--out", "{tmp}/r", "--spp", "100000"], "--spp: must be <= 65536"),
    (["check-render", "--rows", "5000"], "--rows must be at most 1000, got 5000: the rows are measured"),
    (["occlusion", "--component", "table1-2pin", *J, "--k", "1000"], "--k must be at most 360"),
    (["occlusion", "--component", "table1-2pin", *J, "--min-separation-deg", "400"], "at most a turn"),
    (["occlusion", "--component", "table1-2pin", *J, "--margin-px", "5000"], "--margin-px must be >= 0 and <= 1000"),
    (["occlusion", "--component", "table1-2pin", *J, "--margin-px", "-1"], "--margin-px must be >= 0"),
    (["occlusion", "--component", "table1-2pin", *J, "--check", "{tmp}/c", "--step-deg", "0.001"], "36000 renders"),
    (["occlusion", "--component", "table1-2pin", *J, "--check", "{tmp}/c", "--spp", "100000"], "--spp: must be <="),
    (["experiment", "paper-000", "--out", "{tmp}/e", "--trials", "2000000"], "--trials must be at most"),
    (["experiment", "paper-000", "--out", "{tmp}/e", "--timing-trials", "2000000"], "--timing-trials must be at"),
    (["experiment", "paper-000", "--out", "{tmp}/e", "--seed", "-1"], "--seed must be a whole number"),
    (["experiment", "paper-000", "--out", "{tmp}/e", "--workers", "100000"], "--workers must be at most 1024"),
    (["bench", "--trials", "2000000"], "--trials must be at most"),
    (["bench", "--trials", "1", "--cell-trials", "2000000"], "--cell-trials must be at most"),
    (["bench", "--trials", "1", "--cell-trials", "2", "--seed", "-1"], "--seed must be a whole number"),
    (["validate", "--out", "{tmp}/v", "--trials", "2000000"], "--trials must be at most"),
    (["validate", "--out", "{tmp}/v", "--seed", "-1"], "--seed must be a whole number"),
    (["validate", "--out", "{tmp}/v", "--spp", "0"], "--spp: must be positive"),
    (["check-edges", "--rows", "2"], "--rows must be at least 4"),
    (["envelope-study", "--trials", "0"], "--trials must be at least 1"),
    (["envelope-study", "--trials", "1", "--seed", "-1"], "--seed must be a whole number"),
    (["envelope-study", "--trials", "1", "--angle-error-deg", "0.5", "400"], "--angle-error-deg: must be <= 90"),
    (["envelope-study", "--trials", "1", "--resolution-mm", "1e-9"], "--resolution-mm must be >= 0.0005"),
    (["envelope-study", "--trials", "1", "--resolution-mm", "5"], "--resolution-mm must be >= 0.0005 and <= 1, got 5"),
    (["sweep", "{tmp}/sweep.toml", "--out", "{tmp}/s", "--workers", "0"], "--workers must be at least 1"),
    (["sweep", "{tmp}/sweep.toml", "--out", "{tmp}/s", "--workers", "5000"], "--workers must be at most 1024"),
]


@pytest.mark.parametrize("argv, needle", FLAG_BOUNDS, ids=[" ".join(a)[:70] for a, _ in FLAG_BOUNDS])
def test_a_number_beyond_its_bound_is_refused_before_anything_runs(in_place, argv, needle):
    tmp, ds = in_place
    before = sorted(p.name for p in tmp.iterdir())
    code, _, err = run_cli([a.format(tmp=tmp, ds=ds) for a in argv])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("rig: error: "), err
    assert needle in lines[0], lines[0]
    assert sorted(p.name for p in tmp.iterdir()) == before  # refused before anything was written


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,  # the same vectors every run: a CI failure reproduces
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(argv=argument_vectors())
@example(argv=["simulate", "--trials", "2", "--json", "/proc/nope/x.json"])
@example(argv=["check-edges", "--rig", LONG])
def test_no_argument_ends_in_a_traceback(in_place, argv):
    tmp, ds = in_place
    check_one(argv, tmp, ds)
