"""The one JSON encoding of the rig: numpy arrays and scalars as lists and numbers."""

from __future__ import annotations

import hashlib
import json

import numpy as np

__all__ = ["jsonable", "json_text", "json_line", "json_digest", "round_trip"]


def jsonable(obj):
    """``json.dumps``'s ``default``: a numpy array as a list, a numpy scalar as a number."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def json_text(payload, indent: int = 2) -> str:
    """The text of a JSON file the rig writes: indented, ending in a newline."""
    return json.dumps(payload, indent=indent, default=jsonable) + "\n"


def json_line(payload) -> str:
    """The payload as one line of JSON, without a newline (a table cell, say)."""
    return json.dumps(payload, default=jsonable)


def round_trip(payload) -> object:
    """The payload as it reads back from JSON (to compare with a stored file)."""
    return json.loads(json_line(payload))


def json_digest(payload) -> str:
    """SHA-256 (hex) of the payload's canonical JSON: sorted keys, no whitespace.

    What identifies a dataset in a baseline, a checkpoint's settings or a sweep's definition.

    Examples
    --------
    >>> json_digest({"b": 1, "a": [1.5]}) == json_digest({"a": [1.5], "b": 1})
    True
    """
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=jsonable)
    return hashlib.sha256(text.encode()).hexdigest()
