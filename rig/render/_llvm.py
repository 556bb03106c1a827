"""Finding a libLLVM that drjit's LLVM backend can use, before mitsuba is imported.

Debian 12 ships LLVM 14 and 15, whose JIT crashes with drjit on this hardware; LLVM >= 16
(Debian's libllvm19) works.  drjit reads DRJIT_LIBLLVM_PATH when it starts.
"""

from __future__ import annotations

import glob
import logging
import os
import re

__all__ = ["MIN_LLVM_MAJOR", "find_libllvm", "ensure_libllvm"]

_log = logging.getLogger(__name__)

MIN_LLVM_MAJOR = 16


_SEARCH = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib/llvm-*/lib",
    "/usr/lib64",
    "/usr/local/lib",
)


def _major(path: str) -> int | None:
    m = re.match(r"libLLVM[-.](?:so\.)?(\d+)", os.path.basename(path))
    return int(m.group(1)) if m else None


def find_libllvm() -> str | None:
    """Newest libLLVM >= 16 on the standard library paths, or None."""
    found = []
    for pattern in _SEARCH:
        for d in glob.glob(pattern):
            for f in glob.glob(os.path.join(d, "libLLVM*.so*")):
                major = _major(f)
                if major is not None and major >= MIN_LLVM_MAJOR:
                    found.append((major, f))
    return max(found)[1] if found else None


def ensure_libllvm(verbose: bool = True) -> str | None:
    """Set DRJIT_LIBLLVM_PATH when the user has not, and (``verbose``) log which library was chosen.

    Must run before mitsuba is imported (the renderer calls it first); a path the user set is kept.

    Parameters
    ----------
    verbose : bool, optional
        Log the library chosen (info), or a warning when there is none (logger ``rig``).

    Returns
    -------
    str or None
        The libLLVM path drjit will use (DRJIT_LIBLLVM_PATH), or None when no libLLVM >= 16 is on the
        standard library paths (the LLVM variants are then unavailable).

    Examples
    --------
    The answer depends on the machine's libraries; ``rig info`` prints it::

        from rig.render import ensure_libllvm

        ensure_libllvm()  # e.g. '/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1', or None
    """
    chosen = os.environ.get("DRJIT_LIBLLVM_PATH")
    if chosen:
        if verbose:
            _log.info("libLLVM from DRJIT_LIBLLVM_PATH: %s", chosen)
        return chosen
    chosen = find_libllvm()
    if chosen:
        os.environ["DRJIT_LIBLLVM_PATH"] = chosen
        if verbose:
            _log.info("libLLVM for drjit: %s (set DRJIT_LIBLLVM_PATH to override)", chosen)
    elif verbose:
        _log.warning(
            "no libLLVM >= %d found; Mitsuba's LLVM variants are unavailable "
            "(install Debian's libllvm19 or run `make demo`)",
            MIN_LLVM_MAJOR,
        )
    return chosen
