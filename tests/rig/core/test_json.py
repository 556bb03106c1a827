"""rig.core's one JSON encoding is strict JSON: NaN and infinities are written as null, numpy's
included, and every other value exactly as Python's json writes it."""

import json
import math

import numpy as np
import pytest

from rig.core import json_digest, json_line, json_text, round_trip, write_json_atomic


def strict_loads(text: str):
    """json.loads that refuses the NaN, Infinity and -Infinity tokens, as jq and browsers do."""

    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


NON_FINITE = [float("nan"), float("inf"), -float("inf"), np.nan, np.float64("inf"), np.float32("nan")]


@pytest.mark.parametrize("value", NON_FINITE, ids=repr)
@pytest.mark.parametrize("encode", [json_text, json_line], ids=["json_text", "json_line"])
def test_a_non_finite_number_is_null(encode, value):
    payload = {"mean_mm": value, "per_pin": [{"std_mm": [0.5, value]}], "bounds": (value, 1.0)}
    assert strict_loads(encode(payload)) == {
        "mean_mm": None,
        "per_pin": [{"std_mm": [0.5, None]}],
        "bounds": [None, 1.0],
    }


def test_numpy_arrays_with_nan_are_lists_with_null():
    payload = {"errors_mm": np.array([[0.1, np.nan], [np.inf, -0.2]]), "n": np.int64(3), "ok": np.bool_(True)}
    assert strict_loads(json_line(payload)) == {"errors_mm": [[0.1, None], [None, -0.2]], "n": 3, "ok": True}


def test_finite_payloads_are_written_as_json_writes_them():
    # the common case is untouched: the same text as Python's own encoder, float digits included
    payload = {"a": [0.1, 1e-300, 1.7976931348623157e308, -0.0], "b": {"c": None, "d": "π", "e": 10**30}}
    assert json_text(payload) == json.dumps(payload, indent=2) + "\n"
    assert json_line(payload) == json.dumps(payload)


def test_the_digest_of_nan_is_the_digest_of_null():
    assert json_digest({"x": [float("nan"), 1.0]}) == json_digest({"x": [None, 1.0]})
    assert round_trip({"x": np.array([np.nan])}) == {"x": [None]}


def test_written_files_parse_strictly(tmp_path):
    path = write_json_atomic(tmp_path / "score.json", {"max_error_y_mm": float("nan"), "t": [math.inf]})
    assert strict_loads(path.read_text()) == {"max_error_y_mm": None, "t": [None]}


def test_what_json_cannot_hold_is_still_refused():
    with pytest.raises(TypeError, match="not JSON serialisable: set"):
        json_text({"a": {1, 2}})
