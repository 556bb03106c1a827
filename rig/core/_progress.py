"""Progress of long work on stderr: the one mechanism, a tqdm bar (silent without a terminal)."""

from __future__ import annotations

import sys

from tqdm import tqdm


def progress_bar(total: int, desc: str):
    return tqdm(total=total, desc=desc, unit="trial", disable=None, leave=False, file=sys.stderr)
