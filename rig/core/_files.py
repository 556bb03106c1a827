"""File output of the rig: everything it writes goes through here, atomically.

A file is written to a temporary beside it (``.NAME.XXXXXXXX.tmpSUFFIX``), flushed to the disk and
renamed onto its name, so a reader (or a rerun after a kill) sees either the old file or the whole
new one, never part of one.  A kill can leave such a temporary behind; :func:`remove_temporaries`
clears them when a run resumes, and no reader lists them.  A full disk raises :class:`DiskFullError`
(one line naming the file), with the temporary removed and the old file intact.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ._errors import DiskFullError, FolderBusyError
from ._json import json_text

__all__ = [
    "is_temporary",
    "atomic_path",
    "write_bytes_atomic",
    "write_json_atomic",
    "remove_temporaries",
    "folder_lock",
]

# errors that mean "the disk (or the user's quota) is full"
_FULL = (errno.ENOSPC, errno.EDQUOT)


_TEMPORARY = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?$")


def _umask() -> int:
    """The process's umask now: read from /proc on Linux, without changing it; elsewhere by setting
    it and setting it straight back."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def is_temporary(name: str) -> bool:
    """Whether a file name is one of :func:`atomic_path`'s temporaries."""
    return bool(_TEMPORARY.match(name))


@contextmanager
def atomic_path(path: str | os.PathLike):
    """A temporary path beside ``path`` to write to; flushed and renamed onto ``path`` when the block
    succeeds, removed when it fails, so that ``path`` is never half-written.

    Raises
    ------
    DiskFullError : the disk filled up while writing (``path`` is left as it was)
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp" + path.suffix)
        os.fchmod(fd, 0o666 & ~_umask())  # as open() would make it (mkstemp's are private to the user)
        os.close(fd)
    except OSError as exc:
        if exc.errno in _FULL:
            raise DiskFullError(path) from exc
        raise
    try:
        yield Path(tmp)
        # flush the data before the rename: after a crash the name holds the old or the new file
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if not isinstance(exc, DiskFullError) and _is_disk_full(exc):
            raise DiskFullError(path) from exc
        raise


def _is_disk_full(exc: BaseException) -> bool:
    """ENOSPC or EDQUOT, also from a library that reports it in its own exception (OpenEXR raises
    RuntimeError with the OS's message)."""
    if isinstance(exc, OSError):
        return exc.errno in _FULL
    return isinstance(exc, RuntimeError) and any(os.strerror(e) in str(exc) for e in _FULL)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write to a temporary file beside ``path`` and rename it into place."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_json_atomic(path: str | os.PathLike, payload) -> Path:
    """Write ``payload`` as the rig's JSON text (:func:`rig.core.json_text`), atomically."""
    return write_bytes_atomic(path, json_text(payload).encode())


def remove_temporaries(folder: str | os.PathLike, recursive: bool = False) -> list[Path]:
    """Remove the temporaries a killed writer left in ``folder`` (and below, with ``recursive``).

    Only names of :func:`atomic_path`'s pattern are touched.  Call it only while holding the
    folder's :func:`folder_lock`, so that no live writer's temporary is removed.

    Returns the paths removed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = folder.rglob(".*") if recursive else folder.glob(".*")
    removed = []
    for p in found:
        if p.is_file() and is_temporary(p.name):
            p.unlink()
            removed.append(p)
    return removed


@contextmanager
def folder_lock(folder: str | os.PathLike, what: str):
    """Hold an exclusive lock on ``folder`` itself (flock on the directory, no lock file) for the
    block: a second writer of the same folder is refused instead of interleaving with the first.
    The lock dies with its process, so a killed run never leaves the folder locked.

    Raises
    ------
    FolderBusyError : another process holds the lock
    """
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FolderBusyError(
                f"{folder} is being written by another process ({what}); wait for it to finish"
            ) from None
        yield
    finally:
        os.close(fd)  # closing releases the lock
