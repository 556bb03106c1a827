"""rig estimate --method envelope and its score on a tiny rendered DP15 set whose first view is not at 0 deg."""

import json

import numpy as np
import pytest

from pipeline.envelope import Correction
from rig.cli import main
from rig.core import EstimateError, load_component, load_rig
from rig.evaluate import correction_at_shaft_zero, estimate_envelope_dataset, row_pitch_mm
from rig.render import render_dataset
from rig.sim import plan_angles


@pytest.fixture(scope="module")
def dp15(tmp_path_factory):
    component, rig = load_component("dp15"), load_rig("default")
    angles = [float(a) for a in plan_angles(component, rig, 8)]  # what --angles auto renders
    out = tmp_path_factory.mktemp("env") / "set"
    render_dataset(component, rig, out, trials=2, commanded_deg=angles, seed=5, spp=4, progress=False)
    return out


def test_correction_turns_back_to_shaft_angle_zero():
    grip = np.array([0.3, -0.7]), np.deg2rad(0.8)
    c0 = np.deg2rad(37.0)
    # the grip's pose as the first view shows it: Rot(c0) (Rot(g) p + o)
    c, s = np.cos(c0), np.sin(c0)
    offset = np.array([grip[0][0] * c + grip[0][1] * s, -grip[0][0] * s + grip[0][1] * c])
    got = correction_at_shaft_zero(Correction(offset[0], offset[1], grip[1] + c0), c0)
    assert got["x_mm"] == pytest.approx(0.3) and got["z_mm"] == pytest.approx(-0.7)
    assert got["theta_deg"] == pytest.approx(0.8)


def test_row_pitch_of_dp15_is_its_pitch():
    assert row_pitch_mm(load_component("dp15").layout_xz_mm) == pytest.approx(2.77)
    assert row_pitch_mm(np.array([[0.0, 0.0], [1.0, 2.0]])) is None


@pytest.mark.render
@pytest.mark.parametrize("angles", ["commanded", "fitted"])
def test_cli_envelope_estimate_and_score(dp15, angles, capsys):
    manifest = json.loads((dp15 / "manifest.json").read_text())
    assert abs(manifest["commanded_deg"][0]) > 1.0  # the frame conversion is exercised
    assert main(["estimate", str(dp15), "--method", "envelope", "--angles", angles]) == 0
    est = json.loads((dp15 / "estimates-envelope.json").read_text())
    assert est["settings"]["angles"] == angles and est["settings"]["envelope"] == "exact"
    for t in est["trials"]:
        assert t["error"] is None and t["status"] == ["ok"] * 15
        assert t["envelope_ms"] > 0 and t["edges_ms_per_image"] > 0
    assert main(["score", str(dp15)]) == 0
    assert "pitch error" in capsys.readouterr().out
    s = json.loads((dp15 / "score.json").read_text())["methods"]["envelope"]
    e = s["pitch_error_mm"]
    assert e["n"] == 2 * 13  # 7 + 6 adjacent pairs per part
    # the ±0.05 mm requirement: a pin assigned to a ghost or a misplaced ray is off by a pin radius
    assert abs(e["mean"]) < 0.01 and max(abs(e["max"]), abs(e["min"])) < 0.05 and e["std"] >= 0
    # a correction left in the first view's frame would be off by the first commanded angle
    # (> 1 deg) and its offset turned by it (up to 1 mm x sin 8 deg ~ 0.14 mm)
    c = s["correction_error"]
    assert c["x_mm"]["max_abs"] < 0.05 and c["z_mm"]["max_abs"] < 0.05 and c["theta_deg"]["max_abs"] < 0.5
    # centres: a pin given a ghost region is off by about its radius (0.3 mm); with commanded angles
    # the 0.5 deg belt error alone moves a centre by up to about r x 0.5 deg (~0.08 mm at 10 mm)
    assert np.abs(np.asarray(s["centre_error_mm"], float)).max() < (0.05 if angles == "fitted" else 0.15)
    assert len(s["per_pin"]) == 15 and s["max_error_mm"] == pytest.approx(max(max(p["bound_mm"]) for p in s["per_pin"]))


@pytest.mark.render
def test_a_failed_joint_fit_is_a_recorded_failure(dp15, monkeypatch):
    import rig.evaluate._envelope as module

    monkeypatch.setattr(module, "fit_trial", lambda *a, **k: {"tips_mm": None, "error": "singular", "fit_ms": 1.0})
    est = estimate_envelope_dataset(dp15, "raster", "fitted")
    assert est["failures"] == 2
    assert all(t["centres_xz_mm"] is None and "singular" in t["error"] for t in est["trials"])
    with pytest.raises(EstimateError, match="unknown envelope"):
        estimate_envelope_dataset(dp15, "bogus")
