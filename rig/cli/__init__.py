"""Command-line layer: parsing arguments and printing results, nothing else.

Each subcommand is a thin layer over the library; :func:`main` catches :class:`rig.core.RigError`
once and prints it as one line, exit 2.
"""

from ._main import main

__all__ = ["main"]
