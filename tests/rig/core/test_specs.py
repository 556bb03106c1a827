"""Shipped specs load; every kind of bad spec stops the command with one line and exit 2."""

import re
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
    shipped = sorted(p.stem for p in (Path(__file__).parents[3] / "scenes/components").glob("*.toml"))
    assert f"(known: {', '.join(shipped)})" in capsys.readouterr().err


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


# --------------------------------------------------------------------------- physical bounds

ROOT = Path(__file__).parents[3]

# (where in the spec, an amplitude or size beyond what the field can mean, the field named, the
# bound, a word of the reason): one case per bound, each refused with its reason
BOUNDS = [
    ("component", "pins.0.x_mm", 600.0, "pins[0].x_mm", "<= 500", "half a metre"),
    ("component", "pins.1.z_mm", -600.0, "pins[1].z_mm", ">= -500", "half a metre"),
    ("component", "pins.0.diameter_mm", 25.0, "pins[0].diameter_mm", "<= 20", "through-hole pin"),
    ("component", "pins.0.length_mm", 600.0, "pins[0].length_mm", "<= 500", "half a metre long"),
    ("component", "body.center_mm", [600.0, 8.0], "body.center_mm[0]", "<= 500", "half a metre"),
    ("component", "body.size_mm", [13.5, 2000.0], "body.size_mm[1]", "<= 1000", "over a metre"),
    ("component", "body.height_mm", 2000.0, "body.height_mm", "<= 1000", "over a metre"),
    ("rig", "camera.focal_length_mm", 3000.0, "camera.focal_length_mm", "<= 2000", "focal length"),
    ("rig", "camera.pixel_pitch_um", 0.0048, "camera.pixel_pitch_um", ">= 0.5", "mm for um"),
    ("rig", "camera.pixel_pitch_um", 200.0, "camera.pixel_pitch_um", "<= 100", "0.5 to 100 um"),
    ("rig", "camera.resolution_px", [100000, 960], "camera.resolution_px[0]", "<= 65536", "pixels a side"),
    ("rig", "camera.principal_point_px", [-5.0, 480.0], "camera.principal_point_px", "off the", "sensor"),
    ("rig", "camera.distance_to_axis_mm", 20000.0, "camera.distance_to_axis_mm", "<= 10000", "10 m"),
    ("rig", "camera.f_number", 200.0, "camera.f_number", "<= 128", "f/128"),
    ("rig", "camera.focus_distance_mm", 2e6, "camera.focus_distance_mm", "<= 1e+06", "infinity"),
    ("rig", "axis.tilt_deg", [60.0, 0.0], "axis.tilt_deg[0]", "<= 45", "radians"),
    ("rig", "axis.calibration_error_deg", [0.0, -50.0], "axis.calibration_error_deg[1]", ">= -45", "radians"),
    ("rig", "shooting.angles_deg", [float(a) for a in range(361)], "shooting.angles_deg", "at most 360", ""),
    ("rig", "shaft.amplitude_deg", 400.0, "shaft.amplitude_deg", "<= 90", "no physical meaning"),
    ("rig", "shaft.belt.windup_per_rev", -20.0, "shaft.belt.windup_per_rev", ">= -10", "fraction of the amplitude"),
    ("rig", "shaft.belt.windup_spread", 1.5, "shaft.belt.windup_spread", "<= 1", "reverses the wind-up"),
    ("rig", "shaft.belt.backlash", 11.0, "shaft.belt.backlash", "<= 10", "fraction of the amplitude"),
    ("rig", "shaft.belt.tooth_amplitude", 11.0, "shaft.belt.tooth_amplitude", "<= 10", "fraction of the amplitude"),
    ("rig", "shaft.belt.tooth_period_deg", 400.0, "shaft.belt.tooth_period_deg", "<= 360", "one tooth a turn"),
    ("rig", "shaft.belt.noise", 11.0, "shaft.belt.noise", "<= 10", "fraction of the amplitude"),
    ("rig", "runout.amplitude_um", 5000.0, "runout.amplitude_um", "<= 1000", "loose part"),
    ("rig", "grip.offset_mm", 30.0, "grip.offset_mm", "<= 20", "not gripped"),
    ("rig", "grip.rotation_deg", 200.0, "grip.rotation_deg", "<= 180", "wraps round"),
    ("rig", "grip.tip_y_mm", -600.0, "grip.tip_y_mm", ">= -500", "half a metre"),
    ("rig", "image.noise_um", 150.0, "image.noise_um", "<= 100", "tens of pixels"),
    ("rig", "image.quantisation_px", 20.0, "image.quantisation_px", "<= 10", "no edge"),
    ("rig", "sensor.exposure", 1.5, "sensor.exposure", "<= 1", "saturates"),
    ("rig", "sensor.full_well_e", 1e8, "sensor.full_well_e", "<= 1e+07", "10 million electrons"),
    ("rig", "sensor.read_noise_e", 2000.0, "sensor.read_noise_e", "<= 1000", "no camera"),
    ("rig", "sensor.black_level_dn", 70000.0, "sensor.black_level_dn", "<= 65535", "16-bit"),
    ("rig", "sensor.distortion", [20.0, 0.0, 0.0, 0.0, 0.0], "sensor.distortion[0]", "<= 10", "folds the image"),
    ("rig", "render.spp", 100000, "render.spp", "<= 65536", "only takes longer"),
    ("rig", "optics.wavelength_nm", 0.55, "optics.wavelength_nm", ">= 200", "um for nm"),
    ("rig", "backlight.falloff_at_corner", 0.95, "backlight.falloff_at_corner", "<= 0.9", "no contrast"),
    ("rig", "backlight.texture_amplitude", 3.0, "backlight.texture_amplitude", "<= 0.2", "percent for a fraction"),
    ("rig", "backlight.texture_scale_mm", 0.01, "backlight.texture_scale_mm", ">= 0.05", "um for mm"),
    ("rig", "backlight.veiling_glare_fraction", 2.0, "backlight.veiling_glare_fraction", "<= 0.5", "washes"),
]


def _with(kind: str, where: str, value) -> dict:
    """The probe part or the default rig as data, one field replaced (``pins.0.x_mm``)."""
    import tomllib

    text = (ROOT / ("tests/data/probe.toml" if kind == "component" else "scenes/rigs/default.toml")).read_text()
    data = tomllib.loads(text)
    *path, leaf = where.split(".")
    target = data
    for key in path:
        target = target[int(key)] if key.isdigit() else target.setdefault(key, {})
    target[leaf] = value
    return data


@pytest.mark.parametrize(
    "kind, where, value, field, bound, reason", BOUNDS, ids=[f"{b[1]}={b[2]!r}"[:60] for b in BOUNDS]
)
def test_a_value_beyond_its_physical_bound_is_refused_with_the_reason(kind, where, value, field, bound, reason):
    from pydantic import ValidationError

    from rig.core import ComponentSpec, RigSpec, validation_reason

    model = ComponentSpec if kind == "component" else RigSpec
    model.model_validate(_with(kind, "name", "probe"))  # the spec as shipped passes
    with pytest.raises(ValidationError) as info:
        model.model_validate(_with(kind, where, value))
    errors = sorted(info.value.errors(), key=lambda e: e["type"] != "extra_forbidden")  # as load_rig orders them
    got_field, got_reason = validation_reason(errors[0], model)
    assert got_field == field
    assert bound in got_reason and reason in got_reason, got_reason


def test_a_bound_reaches_the_command_line_in_one_line(tmp_path, capsys):
    text = (ROOT / "scenes/rigs/default.toml").read_text()
    path = _bad(tmp_path, text.replace("amplitude_deg = 0.5", "amplitude_deg = 400.0"))
    assert "amplitude_deg = 400.0" in path.read_text()
    assert main(["simulate", "--rig", str(path), "--trials", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"rig: error: {path}: shaft.amplitude_deg: must be <= 90 (got 400.0): a shaft angle error beyond a "
        "quarter turn has no physical meaning (arcminutes for degrees?)"
    )


def test_a_component_without_pins_is_refused_for_its_missing_pins(tmp_path):
    path = _bad(tmp_path, GOOD.split("[[pins]]")[0] + "[body]\n" + GOOD.split("[body]\n")[1])
    assert "[[pins]]" not in path.read_text() and "[pin_defaults]" in path.read_text()
    with pytest.raises(SpecError) as info:
        load_component(path)
    assert (info.value.field, info.value.reason) == ("pins", "required field is missing")


EMVA_BOUNDS = [
    ("system_gain_dn_per_e", 5000.0, "<= 1000", "electrons per DN"),
    ("dark_noise_e", 2e4, "<= 10000", "buries any signal"),
    ("saturation_capacity_e", 1e9, "<= 1e+08", "100 million electrons"),
    ("dsnu_e", 2e4, "<= 10000", "buries any signal"),
    ("hot_pixel_dark_e", 1e9, "<= 1e+08", "100 million electrons"),
]


@pytest.mark.parametrize("field, value, bound, reason", EMVA_BOUNDS, ids=[b[0] for b in EMVA_BOUNDS])
def test_an_emva_figure_beyond_its_physical_bound_is_refused_with_the_reason(field, value, bound, reason):
    from pydantic import ValidationError

    from rig.core import EmvaSpec

    sheet = dict(quantum_efficiency=0.5, system_gain_dn_per_e=0.35, dark_noise_e=10.0, saturation_capacity_e=11000.0)
    EmvaSpec(**sheet)  # the data sheet as given passes
    with pytest.raises(ValidationError) as info:
        EmvaSpec(**{**sheet, field: value})
    message = str(info.value)
    assert bound in message and reason in message, message


def _lens_rig(tmp_path, distortion, calibration=None):
    """The default rig with the true lens ``distortion`` (and a calibrated one), as a TOML file."""
    text = (Path(__file__).parents[3] / "scenes/rigs/default.toml").read_text()
    line = "distortion = [0.0, 0.0, 0.0, 0.0, 0.0]"
    assert line in text
    lens = f"distortion = {list(distortion)}"
    if calibration:
        lens += f"\ncalibration_distortion = {list(calibration)}"
    return _bad(tmp_path, text.replace(line, lens))


def _corner_inverts(rig, distortion) -> bool:
    """Whether the pipeline's Newton inverse finds an ideal point for the sensor's corner pixel."""
    from dataclasses import replace

    from pipeline.camera import undistort_points
    from rig.sim import rig_calibration

    try:
        undistort_points(replace(rig_calibration(rig), distortion=tuple(distortion)), [[0.5, 0.5]])
    except ValueError:
        return False
    return True


@pytest.mark.parametrize("field", ["distortion", "calibration_distortion"])
def test_a_lens_that_folds_inside_the_sensor_is_refused_with_the_radius(tmp_path, default_rig, field):
    """Barrel k1 = -2.7 on the default rig (f = 3333.3 px, corner 800 px from the principal point):
    r_d(r) = r (1 + k1 r^2) stops increasing at 781 px, inside the sensor, where the pipeline's
    inverse cannot find the corner's ideal point; k1 = -2.5 folds at 811 px, beyond the corner,
    and is accepted (and inverts there)."""
    folding, inside = (-2.7, 0.0, 0.0, 0.0, 0.0), (-2.5, 0.0, 0.0, 0.0, 0.0)
    # the fold, independently: scan r_d(r) on a fine grid for its first maximum
    r = np.linspace(0.0, 1.0, 1_000_001)
    r_d = r * (1 + folding[0] * r**2)
    fold_px = r_d[np.argmax(np.diff(r_d) < 0)] * default_rig.camera.focal_length_mm / 4.8e-3
    assert 780.0 < fold_px < 800.0
    args = (folding, None) if field == "distortion" else ((-0.1, 0.0, 0.0, 0.0, 0.0), folding)
    with pytest.raises(SpecError, match=rf"sensor\.{field}: the radial lens model folds [\d.]+ px") as exc:
        load_rig(_lens_rig(tmp_path, *args))
    said = float(re.search(r"folds ([\d.]+) px", str(exc.value)).group(1))
    assert said == pytest.approx(fold_px, abs=0.1) and "\n" not in str(exc.value)
    assert "800.0 px away" in str(exc.value)
    assert not _corner_inverts(default_rig, folding)
    accepted = load_rig(_lens_rig(tmp_path, *((inside, None) if field == "distortion" else (LENS, inside))))
    assert _corner_inverts(accepted, inside)


LENS = (-0.1, 0.05, 0.0002, -0.0001, 0.0)  # scenes/rigs/realistic.toml's lens


@pytest.mark.parametrize(
    "distortion",
    [LENS, (10.0, 0.0, 0.0, 0.0, 0.0), (0.0, -10.0, 0.0, 0.0, 0.0), (-0.3, 0.1, 0.0, 0.0, 0.05)],
    ids=["realistic", "pincushion-10", "k2-10-folds-beyond", "strong-barrel"],
)
def test_a_lens_that_inverts_over_the_sensor_is_accepted(tmp_path, default_rig, distortion):
    rig = load_rig(_lens_rig(tmp_path, distortion))
    assert rig.sensor.distortion == distortion and _corner_inverts(rig, distortion)
