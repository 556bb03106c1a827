"""The one JSON encoding of the rig: numpy arrays and scalars as lists and numbers."""

from __future__ import annotations

import json

import numpy as np

__all__ = ["jsonable", "json_text", "json_line", "round_trip"]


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
