"""Arguments, their bounds and exit codes shared by the subcommands.

A flag that overrides a spec field is checked against that field's bounds and reason
(:func:`rig.core.check_value`); counts, seeds and the other numbers by the helpers here, each
refusal a :class:`rig.core.UsageError` naming the flag, before anything runs.
"""

from __future__ import annotations

import argparse
import math

from rig.core import UsageError

__all__ = [
    "EXIT_USAGE",
    "MAX_TRIALS",
    "MAX_SEED",
    "add_spec_arguments",
    "require_at_least",
    "require_count",
    "require_seed",
    "require_within",
]

EXIT_USAGE = 2

MAX_TRIALS = 1_000_000  # the statistic's spread over a million trials is 0.1 % of itself: more only takes longer

MAX_SEED = 2**63 - 1  # numpy's SeedSequence takes any whole number >= 0; 64 bits survive every JSON reader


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


def require_within(flag: str, value: float, least: float, most: float, why: str, *, open_low: bool = False) -> None:
    """Refuse a number flag that is not finite or lies outside [least, most] (``open_low``: (least, most]).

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
        tail = f": {why}" if math.isfinite(value) and value > most else ""
        raise UsageError(f"{flag} must be {bounds}, got {value:g}{tail}")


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
