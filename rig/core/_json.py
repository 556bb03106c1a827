"""The one JSON encoding of the rig: numpy arrays and scalars as lists and numbers."""

from __future__ import annotations

import json

import numpy as np


def jsonable(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def json_text(payload) -> str:
    """The JSON text the rig writes (numpy arrays and scalars as lists and numbers)."""
    return json.dumps(payload, indent=2, default=jsonable) + "\n"


def round_trip(payload) -> object:
    """The payload as it reads back from JSON (to compare with a stored file)."""
    return json.loads(json.dumps(payload, default=jsonable))
