"""rig validate with the envelope: the whole chain on a tiny rendered DP15 set at the occlusion-free angles."""

import json

import numpy as np
import pytest

from rig.cli import main
from rig.core import load_component, load_rig
from rig.harness import format_tables
from rig.sim import plan_angles


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("validate")
    args = [
        "validate",
        "--component",
        "dp15",
        "--trials",
        "2",
        "--spp",
        "4",
        "--angles",
        "auto",
        "--out",
        str(folder / "set"),
        "--json",
        str(folder / "v.json"),
    ]
    assert main(args) == 0
    return folder


@pytest.mark.render
def test_validate_json_has_the_envelope_and_pose_keys(validated):
    payload = json.loads((validated / "v.json").read_text())
    component, rig = load_component("dp15"), load_rig("default")
    assert payload["commanded_deg"] == pytest.approx([float(a) for a in plan_angles(component, rig, 8)])
    methods = payload["methods"]
    for m in ("noniterative", "iterative", "joint", "map"):
        assert {"max_error_mm", "max_error_y_mm", "failures"} <= set(methods[m]) and m in payload["analytic"]
    for key, angles in (("envelope", "fitted"), ("envelope_commanded", "commanded")):
        env = methods[key]
        assert env["settings"]["envelope"] == "exact" and env["settings"]["angles"] == angles
        assert env["failures"] == 0
        e = env["pitch_error_mm"]
        assert e["n"] == 2 * 13  # 7 + 6 adjacent pairs per part
        # a ghost region or a misplaced ray would put a centre off by a pin radius (0.3 mm)
        assert abs(e["mean"]) < 0.01 and e["min"] <= e["mean"] <= e["max"] and e["std"] >= 0
        a = env["abs_pitch_error_mm"]
        assert a["n"] == e["n"] and a["max"] == pytest.approx(max(abs(e["max"]), abs(e["min"])))
        assert 0 <= a["min"] <= a["mean"] <= a["max"]
        c = env["correction_error"]
        for k in ("x_mm", "z_mm", "theta_deg"):
            assert c[k]["n"] == 2 and np.isfinite(c[k]["max_abs"])
        assert abs(c["theta_deg"]["max_abs"]) < 1.0  # a frame left at the first view's angle is off by > 1 deg
        t = env["stage_ms"]
        assert t["edges_ms_per_image"] > 0 and t["envelope_ms"] > 0
        assert t["total_ms"] >= 8 * t["edges_ms_per_image"] + t["envelope_ms"]
        assert (t["fit_ms"] is None) == (angles == "commanded")
    # `rig score` afterwards scores the headline envelope the validate wrote
    assert (validated / "set" / "estimates-envelope.json").is_file()


@pytest.mark.render
def test_validate_prints_tables_2_and_3(validated):
    payload = json.loads((validated / "v.json").read_text())
    text = format_tables(payload["methods"])
    assert "Table 2" in text and "Table 3" in text and "0.0091" in text and "143.191" in text
    assert "fitted angles" in text and "commanded angles" in text


def test_table_2_without_a_row_says_so():
    methods = {
        "envelope": {
            "pitch_mm": None,
            "settings": {"envelope": "exact", "angles": "fitted"},
            "pitch_error_mm": {"n": 0},
            "abs_pitch_error_mm": {"n": 0},
            "correction_error": {k: {"n": 0} for k in ("x_mm", "z_mm", "theta_deg")},
            "stage_ms": {"edges_ms_per_image": 1.0, "fit_ms": 2.0, "envelope_ms": 3.0, "total_ms": 13.0},
        }
    }
    text = format_tables(methods)
    assert "not defined" in text and "mean" not in text.split("Table 3")[0]


def test_validate_rejects_a_bad_angle_list_in_one_line(tmp_path, capsys):
    args = ["validate", "--component", "dp15", "--trials", "2", "--angles", "10,x", "--out", str(tmp_path / "s")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "commanded angles must be paper, auto, auto-crb or degrees separated by commas, got '10,x'" in err
    assert err.count("\n") == 1
    assert not (tmp_path / "s").exists()  # nothing rendered
