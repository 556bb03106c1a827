"""Finding a libLLVM that drjit's LLVM backend can use, before mitsuba is imported.

Debian 12 ships LLVM 14 and 15, whose JIT crashes with drjit on this hardware; LLVM >= 16
(Debian's libllvm19) works.  drjit reads DRJIT_LIBLLVM_PATH when it starts.
"""

from __future__ import annotations

import glob
import os
import re
import sys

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
    """Set DRJIT_LIBLLVM_PATH when the user has not, and say which library was chosen."""
    chosen = os.environ.get("DRJIT_LIBLLVM_PATH")
    if chosen:
        if verbose:
            print(f"rig: libLLVM from DRJIT_LIBLLVM_PATH: {chosen}", file=sys.stderr)
        return chosen
    chosen = find_libllvm()
    if chosen:
        os.environ["DRJIT_LIBLLVM_PATH"] = chosen
        if verbose:
            print(f"rig: libLLVM for drjit: {chosen} (set DRJIT_LIBLLVM_PATH to override)", file=sys.stderr)
    elif verbose:
        print(
            "rig: no libLLVM >= 16 found; Mitsuba's LLVM variants are unavailable "
            "(install Debian's libllvm19 or run `make demo`)",
            file=sys.stderr,
        )
    return chosen
