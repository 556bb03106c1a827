"""The one JSON encoding of the rig: numpy arrays and scalars as lists and numbers, strict JSON.

Every JSON text the rig makes comes from here, and it is strict JSON (RFC 8259): a NaN or an
infinity (a statistic over no values, a time not measured) is written as ``null``, never as the
``NaN`` / ``Infinity`` tokens that Python's ``json`` would write and that jq, browsers and most
languages' parsers reject.
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

__all__ = ["jsonable", "json_text", "json_line", "json_digest", "round_trip"]


def jsonable(obj):
    """``json.dumps``'s ``default``: a numpy array as a list, a numpy scalar as a number."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _finite_or_null(obj):
    """The payload with None for every NaN and infinity, numpy arrays as lists, numpy scalars as numbers."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_null(v) for v in obj]
    if isinstance(obj, (np.ndarray, np.generic)):
        return _finite_or_null(jsonable(obj))
    return obj


def _dumps(payload, **options) -> str:
    """``json.dumps`` refusing NaN and infinities; a payload holding one is written with null there."""
    try:  # the common case, no non-finite number: no copy of the payload
        return json.dumps(payload, default=jsonable, allow_nan=False, **options)
    except ValueError:
        return json.dumps(_finite_or_null(payload), default=jsonable, allow_nan=False, **options)


def json_text(payload, indent: int = 2) -> str:
    """The text of a JSON file the rig writes: indented, ending in a newline.

    Parameters
    ----------
    payload : JSON-able object
        Dicts, lists, numbers, strings, None; numpy arrays become lists and numpy scalars numbers,
        NaN and infinities ``null``.
    indent : int, optional
        Spaces per level (default 2).

    Returns
    -------
    str
        Strict JSON text (no ``NaN`` or ``Infinity`` tokens), keys in the payload's order, with a
        final newline.

    Raises
    ------
    TypeError
        A value that is neither JSON nor numpy (a set, a Path, ...).

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import json_text
    >>> print(json_text({"tips_mm": np.array([[1.5, -5.0]]), "n": np.int64(2)}), end="")
    {
      "tips_mm": [
        [
          1.5,
          -5.0
        ]
      ],
      "n": 2
    }
    """
    return _dumps(payload, indent=indent) + "\n"


def json_line(payload) -> str:
    """The payload as one line of JSON, without a newline (a table cell, say).

    Parameters
    ----------
    payload : JSON-able object
        As for :func:`json_text` (numpy arrays and scalars included).

    Returns
    -------
    str
        Compact strict JSON with ``", "`` and ``": "`` separators, keys in the payload's order;
        NaN and infinities as ``null``.

    Raises
    ------
    TypeError
        A value that is neither JSON nor numpy.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import json_line
    >>> json_line({"commanded_deg": np.array([0.0, 45.0]), "ok": True})
    '{"commanded_deg": [0.0, 45.0], "ok": true}'
    >>> json_line({"mean_mm": [float("nan"), 0.5], "max_mm": -np.inf})
    '{"mean_mm": [null, 0.5], "max_mm": null}'
    """
    return _dumps(payload)


def round_trip(payload) -> object:
    """The payload as it reads back from JSON (to compare with a stored file).

    Parameters
    ----------
    payload : JSON-able object
        As for :func:`json_text`.

    Returns
    -------
    object
        The payload encoded and decoded: arrays and tuples become lists, numpy scalars Python
        numbers, dict keys strings, NaN and infinities None.

    Raises
    ------
    TypeError
        A value that is neither JSON nor numpy.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import round_trip
    >>> round_trip({"window_px": (0, 0, 4, 3), 1: np.float64(0.5)})
    {'window_px': [0, 0, 4, 3], '1': 0.5}
    """
    return json.loads(json_line(payload))


def json_digest(payload) -> str:
    """SHA-256 (hex) of the payload's canonical JSON: sorted keys, no whitespace.

    What identifies a dataset in a baseline, a checkpoint's settings or a sweep's definition.

    Parameters
    ----------
    payload : JSON-able object
        As for :func:`json_text`; numpy arrays digest as the lists they are written as, NaN and
        infinities as null.

    Returns
    -------
    str
        64 hexadecimal digits; equal payloads (in any key order) give equal digests.

    Raises
    ------
    TypeError
        A value that is neither JSON nor numpy.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import json_digest
    >>> json_digest({"b": 1, "a": [1.5]}) == json_digest({"a": [1.5], "b": 1})
    True
    >>> json_digest({"a": np.array([1.5])}) == json_digest({"a": [1.5]}), len(json_digest({}))
    (True, 64)
    """
    text = _dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()
