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

from ._errors import DiskFullError, FolderBusyError, WriteError
from ._interrupt import track_temporary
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
    """Whether a file name is one of :func:`atomic_path`'s temporaries.

    Parameters
    ----------
    name : str
        A file name without its folder (``.NAME.XXXXXXXX.tmpSUFFIX`` is a temporary).

    Returns
    -------
    bool
        True for a name of the temporaries' pattern; readers skip such files.

    Examples
    --------
    >>> from rig.core import is_temporary
    >>> is_temporary(".manifest.json.k2j4_x9a.tmp.json")
    True
    >>> is_temporary("manifest.json"), is_temporary(".hidden")
    (False, False)
    """
    return bool(_TEMPORARY.match(name))


@contextmanager
def atomic_path(path: str | os.PathLike):
    """A temporary path beside ``path`` to write to; flushed and renamed onto ``path`` when the block
    succeeds, removed when it fails, so that ``path`` is never half-written.

    A context manager.  The temporary (``.NAME.XXXXXXXX.tmpSUFFIX``, :func:`is_temporary`) is
    created empty, with the mode ``open`` would give a new file under the current umask; the
    parent folders of ``path`` are created.

    Parameters
    ----------
    path : str or path-like
        The file to write.

    Yields
    ------
    pathlib.Path
        The temporary to write to (by name: a library that opens the file itself, say).

    Raises
    ------
    DiskFullError
        The disk (or the user's quota) filled up while writing; ``path`` is left as it was and the
        temporary is removed.
    WriteError
        ``path`` cannot be written there: its folder cannot be made, no permission, or a folder in
        its place (``path`` left as it was, no temporary).  Any other exception in the block propagates, also with the
        temporary removed.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.core import atomic_path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     with atomic_path(Path(folder) / "note.txt") as tmp:
    ...         _ = tmp.write_text("done")
    ...     print(sorted(p.name for p in Path(folder).iterdir()), (Path(folder) / "note.txt").read_text())
    ['note.txt'] done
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
        raise _write_error(path, exc) from exc
    track_temporary(tmp, True)  # a stop that cannot wait for this block removes it
    try:
        yield Path(tmp)
        # flush the data before the rename: after a crash the name holds the old or the new file
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        try:
            os.replace(tmp, path)
        except OSError as exc:  # a folder in the file's place, say
            if exc.errno in _FULL:
                raise
            raise _write_error(path, exc) from exc
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if not isinstance(exc, DiskFullError) and _is_disk_full(exc):
            raise DiskFullError(path) from exc
        raise
    finally:
        track_temporary(tmp, False)


def _write_error(path: Path, exc: OSError) -> WriteError:
    """The OS's refusal to write ``path`` in the user's terms: which part of the path is at fault."""
    # os.path's tests, not Path's: they answer False for a name the OS refuses (too long, say)
    if isinstance(exc, IsADirectoryError) or os.path.isdir(path):
        return WriteError(path, exc.errno, "it is a folder; give a file name")
    above = next((p for p in path.parents if os.path.exists(p)), None)
    if above is not None and not os.path.isdir(above):
        return WriteError(path, errno.ENOTDIR, f"{above} is a file, not a folder")
    where = exc.filename if exc.filename and not is_temporary(Path(exc.filename).name) else None
    return WriteError(path, exc.errno, (exc.strerror or str(exc)).lower() + (f": {where}" if where else ""))


def _is_disk_full(exc: BaseException) -> bool:
    """ENOSPC or EDQUOT, also from a library that reports it in its own exception (OpenEXR raises
    RuntimeError with the OS's message)."""
    if isinstance(exc, OSError):
        return exc.errno in _FULL
    return isinstance(exc, RuntimeError) and any(os.strerror(e) in str(exc) for e in _FULL)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write to a temporary file beside ``path`` and rename it into place.

    Parameters
    ----------
    path : str or path-like
        The file to write (its folders are created); an existing file is replaced whole.
    data : bytes
        The file's new content.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    DiskFullError
        No space left; the old file (if any) is intact (:func:`atomic_path`).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.core import write_bytes_atomic
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = write_bytes_atomic(Path(folder) / "images" / "a.bin", b"data")
    ...     print(path.relative_to(folder), path.read_bytes())
    images/a.bin b'data'
    """
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_json_atomic(path: str | os.PathLike, payload) -> Path:
    """Write ``payload`` as the rig's JSON text (:func:`rig.core.json_text`), atomically.

    Parameters
    ----------
    path : str or path-like
        The file to write (its folders are created).
    payload : JSON-able object
        Dicts, lists, numbers, strings; numpy arrays and scalars are written as lists and numbers.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    DiskFullError
        No space left; the old file (if any) is intact.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from rig.core import write_json_atomic
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = write_json_atomic(Path(folder) / "score.json", {"errors_mm": np.array([0.5, 0.25])})
    ...     print(json.loads(path.read_text()))
    {'errors_mm': [0.5, 0.25]}
    """
    return write_bytes_atomic(path, json_text(payload).encode())


def remove_temporaries(folder: str | os.PathLike, recursive: bool = False) -> list[Path]:
    """Remove the temporaries a killed writer left in ``folder`` (and below, with ``recursive``).

    Only names of :func:`atomic_path`'s pattern are touched.  Call it only while holding the
    folder's :func:`folder_lock`, so that no live writer's temporary is removed.

    Parameters
    ----------
    folder : str or path-like
        The folder to clean; one that does not exist has nothing to remove.
    recursive : bool, optional
        Also look in every folder below it (a dataset's ``images/trial_TTTT/``).

    Returns
    -------
    list of pathlib.Path
        The files removed.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.core import remove_temporaries
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     _ = (Path(folder) / ".truth.json.ab12cd34.tmp.json").write_text("{")
    ...     _ = (Path(folder) / "truth.json").write_text("{}")
    ...     print([p.name for p in remove_temporaries(folder)], sorted(p.name for p in Path(folder).iterdir()))
    ['.truth.json.ab12cd34.tmp.json'] ['truth.json']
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

    A context manager; the lock is released when the block ends.

    Parameters
    ----------
    folder : str or path-like
        An existing folder.
    what : str
        The writer, for the other one's error message (``"rig render"``).

    Raises
    ------
    FolderBusyError
        Another process holds the lock (or another open of the folder in this process does).
    FileNotFoundError
        ``folder`` does not exist.

    Examples
    --------
    >>> import tempfile
    >>> from rig.core import FolderBusyError, folder_lock
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     with folder_lock(folder, "rig render"):
    ...         try:
    ...             with folder_lock(folder, "rig render"):
    ...                 pass
    ...         except FolderBusyError:
    ...             print("busy")
    ...     with folder_lock(folder, "rig render"):  # released: free again
    ...         print("locked")
    busy
    locked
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
