"""Provenance of a run: the software versions and the machine it ran on."""

from __future__ import annotations

import importlib.metadata as md
import os
import platform

from rig import __version__

__all__ = ["machine_info", "software_versions"]


def machine_info() -> dict:
    """Where a timing was taken: CPU, core count, OS and the load when asked."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "load_average_1_5_15": list(load) if load else None,
    }


def software_versions() -> dict:
    out = {"rig": __version__, "python": platform.python_version()}
    for dist in ("numpy", "scipy", "mitsuba", "drjit"):
        try:
            out[dist] = md.version(dist)
        except md.PackageNotFoundError:
            out[dist] = None
    return out
