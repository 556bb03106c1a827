"""Progress of long work on stderr: the one mechanism of the rig, a tqdm bar.

The bar shows the count, the rate and the time left (tqdm's own), with an optional note beside it
(``bar.set_postfix_str("cells 3/4")``).  It writes to ``sys.stderr`` as that is at each write, not
as it was at import or when the bar was made (a caller, or a test, may have replaced it since).

On a terminal it is a live bar, cleared when the work ends.  When stderr is not a terminal (a log
file, a pipe, CI) the same bar is written as one plain line every :data:`LOG_INTERVAL_S` seconds,
the first only once the work has taken that long and the last when it ends, so a log of long work
shows its progress and a short command's log stays clean.  Disabled, it writes nothing.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

from ._interrupt import track_progress

__all__ = ["LOG_INTERVAL_S", "StderrOfTheMoment", "progress_bar"]

LOG_INTERVAL_S = 30.0


class StderrOfTheMoment:
    """A file that is ``sys.stderr`` as it is when written to (the progress bar's and the CLI log's stream)."""

    def write(self, text: str) -> int:
        return sys.stderr.write(text)

    def flush(self) -> None:
        sys.stderr.flush()

    def isatty(self) -> bool:
        return sys.stderr.isatty()

    def fileno(self) -> int:  # for the terminal's width
        return sys.stderr.fileno()


class _Bar(tqdm):
    """tqdm that counts its units also when disabled (a stop reports them: :func:`rig.core.work_done`)."""

    def update(self, n=1):
        if self.disable:
            self.n += n
            return None
        return super().update(n)


class _LogLinesOfTheMoment(StderrOfTheMoment):
    """``sys.stderr`` for a log: each redraw of the bar becomes one line (tqdm redraws with a CR)."""

    def write(self, text: str) -> int:
        line = text.replace("\r", "").strip()
        return sys.stderr.write(line + "\n") if line else 0


def progress_bar(total: int, description: str, *, unit: str = "trial", initial: int = 0, enabled: bool = True) -> tqdm:
    """A progress bar of ``total`` units on stderr, ``initial`` of them done before it starts.

    Use it as a context manager (or close it): ``bar.update(n)`` counts n more units done.
    On a terminal it is a live bar; otherwise one plain line every :data:`LOG_INTERVAL_S` s
    (see the module notes).

    Parameters
    ----------
    total : int
        Units of work in all.
    description : str
        The label in front of the count (``"render dp15"``).
    unit : str, optional
        What is counted (default ``"trial"``).
    initial : int, optional
        Units already done (a resumed run).
    enabled : bool, optional
        ``False`` writes nothing at all.

    Returns
    -------
    tqdm.tqdm
        The bar (a context manager).

    Examples
    --------
    >>> from rig.core import progress_bar
    >>> with progress_bar(3, "render dp15", unit="view", enabled=False) as bar:
    ...     bar.update(3)
    >>> bar.total, bar.disable  # disabled: nothing was written
    (3, True)
    """
    if sys.stderr.isatty():
        style = {"leave": False, "dynamic_ncols": True, "file": StderrOfTheMoment()}
    else:
        style = {
            "leave": True,
            "ncols": 100,
            "ascii": True,
            "mininterval": LOG_INTERVAL_S,
            "delay": LOG_INTERVAL_S,
            "file": _LogLinesOfTheMoment(),
        }
    bar = _Bar(total=total, desc=description, unit=unit, initial=initial, disable=not enabled, **style)
    track_progress(description, unit, bar)
    return bar
