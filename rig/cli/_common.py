"""Arguments, their bounds and exit codes shared by the subcommands.

A flag that overrides a spec field is checked against that field's bounds and reason
(:func:`rig.core.check_value`); counts, seeds and the other numbers by the helpers here, each
refusal a :class:`rig.core.UsageError` naming the flag, before anything runs.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from rig.core import DatasetError, UsageError
from rig.data import refuse_dataset_file

__all__ = [
    "EXIT_USAGE",
    "MAX_TRIALS",
    "MAX_SEED",
    "MAX_WORKERS",
    "add_spec_arguments",
    "path_arg",
    "refuse_dataset_outputs",
    "require_at_least",
    "require_count",
    "require_seed",
    "require_workers",
    "require_within",
]

EXIT_USAGE = 2

MAX_TRIALS = 1_000_000  # the statistic's spread over a million trials is 0.1 % of itself: more only takes longer

MAX_SEED = 2**63 - 1  # a sweep file's bound too; numpy's SeedSequence refuses negative seeds

MAX_WORKERS = 1024  # one process a core


def require_at_least(flag: str, value: int, least: int) -> None:
    """Refuse a count flag below ``least`` before anything runs (the library checks its own values
    too, in its own words; this names the flag)."""
    if value < least:
        raise UsageError(f"{flag} must be at least {least}, got {value}")


def require_count(flag: str, value: int, least: int, most: int = MAX_TRIALS, why: str = "") -> None:
    """Refuse a count flag outside [least, most]; ``why`` says what is wrong with more than ``most``.

    Examples
    --------
    >>> from rig.cli._common import require_count
    >>> require_count("--trials", 30, 2)
    >>> try:
    ...     require_count("--trials", 10**9, 2)
    ... except Exception as exc:
    ...     print(exc)
    --trials must be at most 1000000, got 1000000000: the statistic over a million trials is good to 0.1 %
    """
    require_at_least(flag, value, least)
    if value > most:
        reason = why or "the statistic over a million trials is good to 0.1 %"
        raise UsageError(f"{flag} must be at most {most}, got {value}: {reason}")


def require_seed(value: int, flag: str = "--seed") -> None:
    """Refuse a seed that is not a whole number in [0, 2**63 - 1] (numpy refuses negative seeds)."""
    if not 0 <= value <= MAX_SEED:
        raise UsageError(f"{flag} must be a whole number from 0 to {MAX_SEED}, got {value}")


def require_workers(value: int | None, flag: str = "--workers") -> None:
    """Refuse a worker-process count outside [1, 1024]; None (the machine's cores) passes."""
    if value is not None:
        require_count(flag, value, 1, MAX_WORKERS, "one process a core; no machine here has more")


def require_within(
    flag: str, value: float, least: float, most: float, why: str, *, open_low: bool = False, why_low: str = ""
) -> None:
    """Refuse a number flag that is not finite or lies outside [least, most] (``open_low``: (least, most]);
    ``why`` says what is wrong above ``most``, ``why_low`` (if any) below ``least``.

    Examples
    --------
    >>> from rig.cli._common import require_within
    >>> require_within("--step-deg", 1.0, 0, 360, "a step is under a turn", open_low=True)
    >>> try:
    ...     require_within("--step-deg", 0.0, 0, 360, "a step is under a turn", open_low=True)
    ... except Exception as exc:
    ...     print(exc)
    --step-deg must be > 0 and <= 360, got 0
    """
    low_ok = value > least if open_low else value >= least
    if not math.isfinite(value) or not low_ok or value > most:
        bounds = f"{'>' if open_low else '>='} {least:g} and <= {most:g}"
        tail = f": {why}" if math.isfinite(value) and value > most else (f": {why_low}" if why_low else "")
        raise UsageError(f"{flag} must be {bounds}, got {value:g}{tail}")


def path_arg(text: str) -> Path:
    """argparse's ``type`` for a path: a :class:`pathlib.Path`, refused at once when the OS could not
    take the name (a part over 255 bytes, the whole over 4096, a NUL byte), which every later
    look at the file would fail on.

    Examples
    --------
    >>> from rig.cli._common import path_arg
    >>> path_arg("outputs/demo.json")
    PosixPath('outputs/demo.json')
    >>> try:
    ...     path_arg("x" * 300 + ".json")
    ... except Exception as exc:
    ...     print(str(exc).split(": ", 1)[1])
    a part of it is 305 bytes, more than the OS takes (255)
    """
    name_max, path_max = 255, 4096  # Linux's NAME_MAX and PATH_MAX
    raw = os.fsencode(text)
    longest = max((len(part) for part in raw.split(b"/")), default=0)
    if b"\0" in raw:
        raise argparse.ArgumentTypeError(f"{text!r} holds a NUL byte, which no file name can")
    if len(raw) >= path_max:
        raise argparse.ArgumentTypeError(f"a path of {len(raw)} bytes, more than the OS takes ({path_max - 1})")
    if longest > name_max:
        raise argparse.ArgumentTypeError(
            f"{text[:40]}...: a part of it is {longest} bytes, more than the OS takes ({name_max})"
        )
    return Path(text)


def refuse_dataset_outputs(*paths) -> None:
    """Refuse an output path (a file or a folder to write into) that is a dataset's manifest, truth
    or images, wherever the dataset is: a command that writes no dataset of its own must not write
    over one (``rig simulate --json set/truth.json``).  None is skipped.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.cli._common import refuse_dataset_outputs
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     _ = (Path(folder) / "manifest.json").write_text("{}")
    ...     refuse_dataset_outputs(None, Path(folder) / "simulate.json")  # beside the dataset: fine
    ...     try:
    ...         refuse_dataset_outputs(Path(folder) / "images")
    ...     except Exception as exc:
    ...         print(str(exc).split(" is ", 1)[1])
    the dataset's images folder; choose another output path
    """
    for path in paths:
        if path is None:
            continue
        target = Path(path).absolute()
        for folder in list(target.parents)[:3]:  # images/trial_TTTT/view_KK.png is three below its dataset
            try:
                is_dataset = (folder / "manifest.json").is_file()
            except OSError:  # a name the OS refuses: the write says so
                continue
            if is_dataset:
                refuse_dataset_file(target, folder)
                if target == folder / "images":
                    raise DatasetError(f"{target} is the dataset's images folder; choose another output path")


def add_spec_arguments(p: argparse.ArgumentParser, component: str | None = None, *, rig_only: bool = False) -> None:
    """``--component`` (required when there is no default) and ``--rig``: names in scenes/ or paths."""
    if not rig_only:
        if component is None:
            p.add_argument("--component", required=True, help="component name in scenes/components or a path")
        else:
            p.add_argument(
                "--component",
                default=component,
                help=f"component name in scenes/components or a path (default {component})",
            )
    p.add_argument("--rig", default="default", help="rig name in scenes/rigs or a path (default default)")
