"""Arguments and exit codes shared by the subcommands."""

from __future__ import annotations

import argparse

from rig.core import UsageError

__all__ = ["EXIT_USAGE", "add_spec_arguments", "require_at_least"]

EXIT_USAGE = 2


def require_at_least(flag: str, value: int, least: int) -> None:
    """Refuse a count flag below ``least`` before anything runs (the library checks its own values
    too, in its own words; this names the flag)."""
    if value < least:
        raise UsageError(f"{flag} must be at least {least}, got {value}")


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
