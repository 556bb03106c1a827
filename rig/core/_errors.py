"""The rig's errors: one base, :class:`RigError`, and a subclass per kind of fault.

Every fault the user can fix (a bad file, a bad value, a folder that holds something else, a full
disk) is a :class:`RigError` whose message is one line that describes the problem: the file, the
field, the value and what is wrong, in the library's words, never a command-line flag.  The command
line catches the base once, prints ``rig: error: MESSAGE`` and exits 2.  Anything else that escapes
is a bug in the rig and keeps its traceback.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

__all__ = [
    "RigError",
    "SpecError",
    "UsageError",
    "DatasetError",
    "FolderOccupiedError",
    "EstimateError",
    "BaselineError",
    "SweepError",
    "RendererError",
    "ReportError",
    "DiskFullError",
    "WriteError",
    "FolderBusyError",
    "printable",
]


def printable(text: str) -> str:
    r"""A message on one line: control characters (a newline in a key, say) escaped as Python does.

    Parameters
    ----------
    text : str
        Any text, e.g. a file name or a JSON key taken from user input.

    Returns
    -------
    str
        ``text`` with every non-printable character replaced by its Python escape (``\n``,
        ``\t``, ``\x00``, ...); printable text is returned unchanged.

    Examples
    --------
    >>> from rig.core import printable
    >>> print(printable("views[0].tips\nmm"))
    views[0].tips\nmm
    >>> printable("pin P1") == "pin P1"
    True
    """
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class RigError(Exception):
    """A fault the user can fix; ``str()`` is the one-line message.

    The base of every error the rig raises on purpose: the command line catches it once, prints
    ``rig: error: MESSAGE`` and exits 2.  Catch it to handle any user-fixable fault.

    Parameters
    ----------
    message : str
        One line: the file, the field, the value and what is wrong, in the library's words.

    Examples
    --------
    >>> from rig.core import RigError, SpecError, load_rig
    >>> issubclass(SpecError, RigError)
    True
    >>> try:
    ...     load_rig("no-such-rig")
    ... except RigError as exc:
    ...     print(type(exc).__name__, exc.reason.startswith("no rig named 'no-such-rig'"))
    SpecError True
    """


class SpecError(RigError):
    """A spec file that cannot be used: the file, the field and the reason.

    Raised by :func:`rig.core.load_component`, :func:`rig.core.load_rig` and
    :func:`rig.core.check_fits` (and for the specs inside a dataset's manifest).

    Parameters
    ----------
    path : str or path-like
        The spec file (or a spec's name when it was built in code).
    field : str
        Dotted field name (``camera.pixel_pitch_um``, ``pins[1]``); ``""`` for the whole file.
    reason : str
        What is wrong, in the user's terms.

    Attributes
    ----------
    path, field, reason : str
        As given; ``str(exc)`` is ``"PATH: FIELD: REASON"`` (``"PATH: REASON"`` without a field),
        made :func:`printable`.

    Examples
    --------
    >>> from rig.core import SpecError
    >>> exc = SpecError("scenes/rigs/lab.toml", "camera.pixel_pitch_um", "must be >= 0.5 (got 0.0048)")
    >>> print(exc)
    scenes/rigs/lab.toml: camera.pixel_pitch_um: must be >= 0.5 (got 0.0048)
    >>> exc.field
    'camera.pixel_pitch_um'
    >>> print(SpecError("lab.toml", "", "empty file"))
    lab.toml: empty file
    """

    def __init__(self, path: Path | str, field: str, reason: str):
        self.path, self.field, self.reason = str(path), field, reason
        super().__init__(printable(f"{path}: {field}: {reason}" if field else f"{path}: {reason}"))


class UsageError(RigError):
    """A request whose values make no sense together or out of range (a count below 1, say).

    Raised by the library's functions for bad arguments (:meth:`rig.sim.Scenario.from_specs`,
    :func:`rig.sim.commanded_angles`, :func:`rig.sim.free_intervals`, ...).

    Parameters
    ----------
    message : str
        One line naming the value and the allowed range.

    Examples
    --------
    >>> from rig.core import RigError, UsageError
    >>> try:
    ...     raise UsageError("views must be at least 2, got 1")
    ... except RigError as exc:
    ...     print(exc)
    views must be at least 2, got 1
    """


class DatasetError(RigError):
    """A dataset folder that cannot be written or read as asked.

    Raised by the checks of :mod:`rig.data` (a missing or malformed manifest, an image that fails
    its checksum, truth in the manifest, ...) and by :func:`rig.render.render_dataset`.

    Parameters
    ----------
    message : str
        One line naming the file and what is wrong with it.

    Examples
    --------
    >>> from rig.core import DatasetError, RigError
    >>> exc = DatasetError("set/manifest.json: not found: not a dataset folder")
    >>> isinstance(exc, RigError), str(exc)
    (True, 'set/manifest.json: not found: not a dataset folder')
    """


class FolderOccupiedError(DatasetError):
    """The output folder holds another dataset or other files, and replacing it was not asked for.

    A :class:`DatasetError`, so that a caller catching that also sees it; the command line adds
    the hint to pass ``--force``.

    Parameters
    ----------
    message : str
        One line naming the folder and what it holds.

    Examples
    --------
    >>> from rig.core import DatasetError, FolderOccupiedError
    >>> try:
    ...     raise FolderOccupiedError("out is not empty and holds no manifest.json; refusing to overwrite it")
    ... except DatasetError as exc:
    ...     print(type(exc).__name__)
    FolderOccupiedError
    """


class EstimateError(RigError):
    """A dataset that cannot be estimated or scored as asked.

    Raised by :mod:`rig.evaluate` (an unknown method, estimates that do not match the truth, ...).

    Parameters
    ----------
    message : str
        One line naming the dataset or file and the problem.

    Examples
    --------
    >>> from rig.core import EstimateError, RigError
    >>> issubclass(EstimateError, RigError)
    True
    >>> str(EstimateError("unknown method 'fast'"))
    "unknown method 'fast'"
    """


class BaselineError(RigError):
    """A regression baseline that cannot be used for this dataset.

    Raised by :mod:`rig.harness` (``rig regress``) for a baseline of another dataset or kind.

    Parameters
    ----------
    message : str
        One line naming the baseline file and the problem.

    Examples
    --------
    >>> from rig.core import BaselineError, RigError
    >>> isinstance(BaselineError("baseline.json: made for another dataset"), RigError)
    True
    """


class SweepError(RigError):
    """A sweep that cannot run as asked.

    Raised by :mod:`rig.sweep` (a sweep spec or output folder that cannot be used).

    Parameters
    ----------
    message : str
        One line naming the sweep or file and the problem.

    Examples
    --------
    >>> from rig.core import RigError, SweepError
    >>> isinstance(SweepError("tiny.toml: cells: no cell to run"), RigError)
    True
    """


class RendererError(RigError):
    """Mitsuba cannot render as asked on this machine: the variant is not built or does not start."""


class ReportError(RigError):
    """Input that a report cannot be made from.

    Raised by :mod:`rig.report` for a results file it does not recognise.

    Parameters
    ----------
    message : str
        One line naming the input and the problem.

    Examples
    --------
    >>> from rig.core import ReportError, RigError
    >>> isinstance(ReportError("results.json: not a file the rig writes"), RigError)
    True
    """


class FolderBusyError(RigError):
    """Another process is writing the same folder.

    Raised by :func:`rig.core.folder_lock` when the folder's lock is held (by another process,
    or by another open of the folder in this one).

    Parameters
    ----------
    message : str
        One line naming the folder and the other writer.

    Examples
    --------
    >>> import tempfile
    >>> from rig.core import FolderBusyError, folder_lock
    >>> with tempfile.TemporaryDirectory() as folder, folder_lock(folder, "rig render"):
    ...     try:
    ...         with folder_lock(folder, "rig estimate"):
    ...             pass
    ...     except FolderBusyError as exc:
    ...         print("refused:", "being written by another process" in str(exc))
    refused: True
    """


class DiskFullError(RigError, OSError):
    """No space left on the device while writing a file; a rerun with space resumes.

    Both a :class:`RigError` (the command line reports it in one line) and an :class:`OSError`
    with ``errno`` ENOSPC (code that handles the OS's error still sees it).  Raised by
    :func:`rig.core.atomic_path` and the writers built on it, with the old file left intact.

    Parameters
    ----------
    path : str or path-like
        The file that was being written.

    Attributes
    ----------
    path : pathlib.Path
        As given.
    errno : int
        ``errno.ENOSPC``.

    Examples
    --------
    >>> import errno
    >>> from rig.core import DiskFullError
    >>> exc = DiskFullError("set/manifest.json")
    >>> exc.errno == errno.ENOSPC, isinstance(exc, OSError)
    (True, True)
    >>> print(exc)
    no space left on device while writing set/manifest.json; free space and rerun to resume
    """

    def __init__(self, path: str | os.PathLike):
        OSError.__init__(
            self, errno.ENOSPC, f"no space left on device while writing {path}; free space and rerun to resume"
        )
        self.path = Path(path)

    def __str__(self) -> str:
        return self.strerror


class WriteError(RigError, OSError):
    """A file that cannot be written where it was asked: its folder cannot be made, no permission,
    a folder or a read-only file system in its place.

    Both a :class:`RigError` (one line on the command line) and an :class:`OSError` with the OS's
    ``errno``.  Raised by :func:`rig.core.atomic_path` and the writers built on it; nothing is left
    half-written.

    Parameters
    ----------
    path : str or path-like
        The file that was to be written.
    code : int
        The OS's ``errno``.
    reason : str
        Why, in a few words (``no such file or directory: /proc/nope``).

    Attributes
    ----------
    path : pathlib.Path
        As given.

    Examples
    --------
    >>> import errno
    >>> from rig.core import WriteError
    >>> print(WriteError("/proc/nope/x.json", errno.ENOENT, "no such file or directory: /proc/nope"))
    cannot write /proc/nope/x.json: no such file or directory: /proc/nope
    """

    def __init__(self, path: str | os.PathLike, code: int, reason: str):
        OSError.__init__(self, code, f"cannot write {path}: {reason}")
        self.path = Path(path)

    def __str__(self) -> str:
        return self.strerror
