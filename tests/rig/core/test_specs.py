"""Shipped specs load; every kind of bad spec stops the command with one line and exit 2."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rig.cli import main
from rig.core import SpecError, check_fits, load_component, load_rig

PAPER_TABLE1 = [(6, 8), (-4.5, 8), (9, 4), (-10, 5), (6, -8), (-7.6, 8), (14.5, 12), (-13, -18)]

GOOD = (Path(__file__).parents[3] / "tests/data/probe.toml").read_text()


@pytest.mark.parametrize("n", range(2, 9))
def test_table1_parts_are_the_papers_first_n_pins(default_rig, n):
    part = load_component(f"table1-{n}pin")
    assert part.layout_xz_mm.tolist() == [list(map(float, p)) for p in PAPER_TABLE1[:n]]
    check_fits(part, default_rig)


def test_dp15_layout(default_rig):
    part = load_component("dp15")
    xz = part.layout_xz_mm
    assert len(xz) == 15
    rows = [xz[xz[:, 1] > 0], xz[xz[:, 1] < 0]]
    assert [len(r) for r in rows] == [8, 7]
    for row in rows:
        assert np.diff(np.sort(row[:, 0])) == pytest.approx(np.full(len(row) - 1, 2.77))
    assert rows[0][0, 1] - rows[1][0, 1] == pytest.approx(2.84)
    assert rows[1][:, 0].min() - rows[0][:, 0].min() == pytest.approx(2.77 / 2)  # staggered by half a pitch
    check_fits(part, default_rig)


def test_default_rig_is_the_papers(default_rig):
    cam = default_rig.camera
    assert (cam.focal_length_mm, cam.pixel_pitch_um, cam.distance_to_axis_mm) == (16.0, 4.8, 121.0)
    assert tuple(cam.resolution_px) == (1280, 960)
    assert default_rig.shooting.angles_deg == [45.0 * k for k in range(8)]
    assert (default_rig.shaft.amplitude_deg, default_rig.runout.amplitude_um) == (0.5, 5.0)
    assert (default_rig.image.noise_um, default_rig.image.quantisation_px) == (1.2, 0.2)
    assert (default_rig.grip.offset_mm, default_rig.grip.rotation_deg) == (1.0, 1.0)


def _bad(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


BAD_COMPONENTS = {
    "missing field": (GOOD.replace("length_mm = 8.0\n", ""), r"pins\[0\]\.length_mm: required field is missing"),
    "wrong unit": (
        GOOD.replace("diameter_mm = 0.6", "diameter_in = 0.024"),
        r"diameter_in: wrong unit: expected diameter_mm",
    ),
    "unit in value": (GOOD.replace("diameter_mm = 0.6", 'diameter_mm = "0.6 mm"'), r"diameter_mm: expected a number"),
    "negative diameter": (
        GOOD.replace("diameter_mm = 0.6", "diameter_mm = -0.6"),
        r"pins\[0\]\.diameter_mm: must be positive",
    ),
    "overlap": (GOOD.replace("x_mm = -4.5", "x_mm = 6.3"), r"pins\[1\]: pin P2 overlaps pin P1"),
    "outside view": (
        GOOD.replace("x_mm = -4.5", "x_mm = -30.0"),
        r"pins\[1\]: pin P2 leaves the camera's field of view",
    ),
    "bad toml": (GOOD.replace("[body]", "[body"), r"invalid TOML"),
}


@pytest.mark.parametrize("case", BAD_COMPONENTS)
def test_bad_component_gives_one_line_and_exit_2(tmp_path, capsys, case):
    text, pattern = BAD_COMPONENTS[case]
    path = _bad(tmp_path, text)
    out_json = tmp_path / "out.json"
    code = main(["simulate", "--component", str(path), "--trials", "5", "--json", str(out_json)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(path) in err
    assert __import__("re").search(pattern, err), err
    assert not out_json.exists()


BAD_PIN_DEVIATIONS = {
    "tilt in rad read as deg": ("tilt_bound_deg = 20.0", r"pins\[0\]\.tilt_bound_deg: must be <= 10"),
    "negative tilt": ("tilt_bound_deg = -1.0", r"pins\[0\]\.tilt_bound_deg: must be >= 0"),
    "tolerance in um given as mm": ("diameter_tolerance_mm = 20.0", r"diameter_tolerance_mm: must be <= 0.2"),
    "tolerance eats the pin": ("diameter_tolerance_mm = 0.15", r"diameter_tolerance_mm: must be below a quarter"),
    "not a ratio": ("out_of_round_ratio = 0.9", r"out_of_round_ratio: must be >= 1"),
    "tilt as text": ('tilt_bound_deg = "1 deg"', r"tilt_bound_deg: expected a number"),
}


@pytest.mark.parametrize("case", BAD_PIN_DEVIATIONS)
def test_bad_pin_deviation_names_the_field(tmp_path, case):
    line, pattern = BAD_PIN_DEVIATIONS[case]
    path = _bad(tmp_path, GOOD.replace("diameter_mm = 0.6", f"diameter_mm = 0.6\n{line}", 1))
    with pytest.raises(SpecError) as exc:
        load_component(path)
    assert __import__("re").search(pattern, str(exc.value)), str(exc.value)


def test_tip_shape_must_fit_the_smallest_drawn_section(tmp_path):
    # a chamfer of 0.26 fits the nominal radius 0.3 but not the smallest (0.6 - 0.05) / (1 + 1.2) = 0.25
    deviating = "diameter_mm = 0.6\ndiameter_tolerance_mm = 0.05\nout_of_round_ratio = 1.2\ntip = 'chamfered'"
    text = GOOD.replace("diameter_mm = 0.6", deviating + "\ntip_size_mm = 0.26")
    with pytest.raises(SpecError, match="smallest drawn radius"):
        load_component(_bad(tmp_path, text))
    ok = load_component(_bad(tmp_path, text.replace("tip_size_mm = 0.26", "tip_size_mm = 0.24")))
    assert all(p.deviates for p in ok.pins)


def test_pin_deviations_default_off_and_change_nothing_in_the_shipped_parts():
    for name in ("table1-2pin", "dp15"):
        part = load_component(name)
        fields = [(p.tilt_bound_deg, p.diameter_tolerance_mm, p.out_of_round_ratio) for p in part.pins]
        assert fields == [(0.0, 0.0, 1.0)] * len(part.pins)
        assert not any(p.deviates for p in part.pins)


def test_bad_rig_names_file_and_field(tmp_path, capsys):
    text = (Path(__file__).parents[3] / "scenes/rigs/default.toml").read_text()
    path = _bad(tmp_path, text.replace("distance_to_axis_mm = 121.0", "distance_to_axis_mm = -121.0"))
    assert main(["simulate", "--rig", str(path), "--trials", "5"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: camera.distance_to_axis_mm: must be positive" in err


def test_unknown_name_lists_the_known_ones(capsys):
    assert main(["simulate", "--component", "no-such-part"]) == 2
    assert "known: dp15, table1-2pin" in capsys.readouterr().err


def test_cli_exit_code_without_traceback(tmp_path):
    path = _bad(tmp_path, GOOD.replace("diameter_mm = 0.6", "diameter_mm = -0.6"))
    proc = subprocess.run(
        [sys.executable, "-m", "rig.cli", "simulate", "--component", str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_spec_error_message_shape():
    with pytest.raises(SpecError) as info:
        load_rig("/nonexistent/rig.toml")
    assert str(info.value) == "/nonexistent/rig.toml: no such file"
