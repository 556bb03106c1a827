"""Provenance of a run: the software versions and the machine it ran on."""

from __future__ import annotations

import importlib.metadata as md
import os
import platform

from rig import __version__

__all__ = ["machine_info", "software_versions"]


def machine_info() -> dict:
    """Where a timing was taken: CPU, core count, OS and the load when asked.

    Returns
    -------
    dict
        ``cpu`` (the model name from /proc/cpuinfo, else the platform's), ``cores`` (logical CPU
        count), ``platform`` (OS and version) and ``load_average_1_5_15`` (the 1, 5 and 15 minute
        load averages, or None where the OS has none).

    Examples
    --------
    >>> from rig.core import machine_info
    >>> info = machine_info()
    >>> sorted(info)
    ['cores', 'cpu', 'load_average_1_5_15', 'platform']
    >>> info["cores"] >= 1
    True
    """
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
    """The versions of the rig, Python and the libraries a result depends on, for its provenance.

    Returns
    -------
    dict
        ``rig``, ``python``, ``numpy``, ``scipy``, ``mitsuba`` and ``drjit`` -> version string,
        None for a library that is not installed (read from the package metadata: nothing is
        imported).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import software_versions
    >>> versions = software_versions()
    >>> sorted(versions)
    ['drjit', 'mitsuba', 'numpy', 'python', 'rig', 'scipy']
    >>> versions["numpy"] == np.__version__
    True
    """
    out = {"rig": __version__, "python": platform.python_version()}
    for dist in ("numpy", "scipy", "mitsuba", "drjit"):
        try:
            out[dist] = md.version(dist)
        except md.PackageNotFoundError:
            out[dist] = None
    return out
