"""Arguments and exit codes shared by the subcommands."""

from __future__ import annotations

import argparse

EXIT_USAGE = 2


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
