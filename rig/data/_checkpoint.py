"""Per-trial checkpoints of a run over a dataset, so that a killed ``rig estimate`` resumes.

A run (one method and its options on one dataset) keeps each finished trial's record in
``DIR/.NAME-KEY.partial/trial_TTTT.json``, written atomically, beside ``key.json`` that holds what
the run depends on: the SHA-256 of the dataset's ``manifest.json`` (which lists the SHA-256 of
every image), the run's name and settings, and the SHA-256 of the rig's and the pipeline's
sources.  KEY is a digest of that, so a run with other settings, another dataset or other code
never reads this checkpoint (and ``key.json`` is compared in full before one is read).  A rerun
reads the finished trials back and computes only the others; when the run's result is written
the checkpoint is removed.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from contextlib import nullcontext, suppress
from functools import lru_cache
from pathlib import Path

from rig.core import (
    folder_lock,
    is_temporary,
    json_digest,
    json_text,
    remove_temporaries,
    round_trip,
    write_bytes_atomic,
    write_json_atomic,
)

from ._format import read_png, sha256_file

__all__ = ["code_digest", "remove_checkpoints", "Checkpoint"]

_TRIAL = re.compile(r"^trial_(\d{4,})\.json$")


@lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 over the sources of the packages ``rig`` and ``pipeline`` (a checkpoint is only
    reused by the code that wrote it).

    Every ``*.py`` file's path and bytes, in sorted order; computed once per process.  Any edit
    of the sources (a docstring too) changes it.

    Returns
    -------
    str
        64 hexadecimal digits.

    Examples
    --------
    >>> from rig.data import code_digest
    >>> len(code_digest()), code_digest() == code_digest()
    (64, True)
    """
    h = hashlib.sha256()
    root = Path(__file__).resolve().parents[2]
    for package in ("pipeline", "rig"):
        for path in sorted((root / package).rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def _remove_own_files(path: Path) -> list[Path]:
    """A checkpoint folder's own files (the key, trial records and temporaries), then the folder
    when nothing else is in it; returns the files removed."""
    removed = []
    for p in path.iterdir():
        if p.is_file() and (p.name == "key.json" or _TRIAL.match(p.name) or is_temporary(p.name)):
            p.unlink()
            removed.append(p)
    with suppress(OSError):  # something else was put there: it stays, and so does the folder
        path.rmdir()
    return removed


def remove_checkpoints(folder: str | Path) -> list[Path]:
    """Every run's checkpoint in a dataset folder (when the dataset is replaced); returns the files removed."""
    return [p for d in sorted(Path(folder).glob(".*.partial")) if d.is_dir() for p in _remove_own_files(d)]


class Checkpoint:
    """The checkpoint of one run on a dataset folder.

    Its records live in ``folder/.NAME-KEY.partial/``; KEY digests the manifest's SHA-256, the
    name, the settings and :func:`code_digest`, so another dataset, other settings or other code
    is another checkpoint (see the module notes).

    Parameters
    ----------
    folder : str or path-like
        Dataset folder (its ``manifest.json`` must exist).
    name : str
        The run, as the result file is named (``estimates-joint``).
    settings : dict
        JSON-able settings the records depend on (method options, ...).

    Attributes
    ----------
    key : dict
        What the records depend on (kept in ``key.json``).
    path : pathlib.Path
        The checkpoint's folder.
    enabled : bool
        False for a read-only dataset folder: nothing is read or written.

    Raises
    ------
    FileNotFoundError
        ``folder`` has no ``manifest.json``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.data import Checkpoint
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     _ = (Path(folder) / "manifest.json").write_text("{}")
    ...     run = Checkpoint(folder, "estimates-joint", {"outer": 3})
    ...     _ = run.save(0, {"tips_mm": [[1.0, -5.0, 8.0]]})
    ...     print(Checkpoint(folder, "estimates-joint", {"outer": 3}).load())  # a rerun reads it back
    ...     print(Checkpoint(folder, "estimates-joint", {"outer": 4}).load())  # other settings: not
    ...     run.clear()
    ...     print(run.path.exists())
    {0: {'trial': 0, 'tips_mm': [[1.0, -5.0, 8.0]]}}
    {}
    False
    """

    def __init__(self, folder: str | Path, name: str, settings: dict):
        self.folder = Path(folder)
        self.key = {
            "name": name,
            "manifest_sha256": sha256_file(self.folder / "manifest.json"),
            "settings": round_trip(settings),
            "code_sha256": code_digest(),
        }
        digest = json_digest(self.key)[:16]
        self.path = self.folder / f".{name}-{digest}.partial"
        # a read-only dataset (an archive) is estimated without a checkpoint
        self.enabled = os.access(self.folder, os.W_OK)

    def load(self) -> dict[int, dict]:
        """The records of the trials a previous run of the same key finished: {trial: record}.

        Empty when disabled, when there is no checkpoint or when its ``key.json`` differs from
        this run's key; a temporary left by a kill and an unreadable record are skipped (those
        trials are computed again).
        """
        key_path = self.path / "key.json"
        if not self.enabled or not key_path.is_file() or json.loads(key_path.read_text()) != self.key:
            return {}
        remove_temporaries(self.path)  # a kill mid-write: that trial is simply not finished
        done = {}
        for p in self.path.iterdir():
            m = _TRIAL.match(p.name)
            if m:
                try:
                    record = json.loads(p.read_text())
                except ValueError:  # unreadable (a disk error): that trial is computed again
                    continue
                if isinstance(record, dict) and record.get("trial") == int(m.group(1)):
                    done[int(m.group(1))] = record
        return done

    def save(self, trial: int, record: dict) -> dict:
        """Store one finished trial's record; returns it as it reads back (JSON types)."""
        text = json_text({"trial": trial, **record})
        if self.enabled:
            if not (self.path / "key.json").is_file():
                write_json_atomic(self.path / "key.json", self.key)
            write_bytes_atomic(self.path / f"trial_{trial:04d}.json", text.encode())
        return json.loads(text)

    def clear(self) -> None:
        """Remove the checkpoint (only its own files: the key, trial records and temporaries)."""
        if self.enabled and self.path.is_dir():
            _remove_own_files(self.path)

    def records(self, views: list[dict], compute) -> dict[int, dict]:
        """Every trial's record, in a run holding :meth:`lock`: a finished one read back, the others
        computed by ``compute(images)`` from their images and saved as each finishes.

        Parameters
        ----------
        views : the manifest's ``views`` (per trial its ``trial`` and image ``files``)
        compute : callable(list of images as stored) -> the trial's record
        """

        done = self.load()
        for entry in views:
            t = entry["trial"]
            if t not in done:
                done[t] = self.save(t, compute([read_png(self.folder / name) for name in entry["files"]]))
        return done

    def lock(self):
        """Exclusive lock on the checkpoint folder for the run (a second run of the same key is
        refused with :class:`rig.core.FolderBusyError`)."""
        if not self.enabled:
            return nullcontext()
        self.path.mkdir(parents=True, exist_ok=True)
        return folder_lock(self.path, f"rig estimate {self.key['name']}")
