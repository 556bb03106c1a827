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
    "ReportError",
    "DiskFullError",
    "FolderBusyError",
    "printable",
]


def printable(text: str) -> str:
    """A message on one line: control characters (a newline in a key, say) escaped as Python does."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class RigError(Exception):
    """A fault the user can fix; ``str()`` is the one-line message."""


class SpecError(RigError):
    """A spec file that cannot be used: the file, the field and the reason."""

    def __init__(self, path: Path | str, field: str, reason: str):
        self.path, self.field, self.reason = str(path), field, reason
        super().__init__(printable(f"{path}: {field}: {reason}" if field else f"{path}: {reason}"))


class UsageError(RigError):
    """A request whose values make no sense together or out of range (a count below 1, say)."""


class DatasetError(RigError):
    """A dataset folder that cannot be written or read as asked."""


class FolderOccupiedError(DatasetError):
    """The output folder holds another dataset or other files, and replacing it was not asked for."""


class EstimateError(RigError):
    """A dataset that cannot be estimated or scored as asked."""


class BaselineError(RigError):
    """A regression baseline that cannot be used for this dataset."""


class SweepError(RigError):
    """A sweep that cannot run as asked."""


class ReportError(RigError):
    """Input that a report cannot be made from."""


class FolderBusyError(RigError):
    """Another process is writing the same folder."""


class DiskFullError(RigError, OSError):
    """No space left on the device while writing a file; a rerun with space resumes."""

    def __init__(self, path: str | os.PathLike):
        OSError.__init__(
            self, errno.ENOSPC, f"no space left on device while writing {path}; free space and rerun to resume"
        )
        self.path = Path(path)

    def __str__(self) -> str:
        return self.strerror
