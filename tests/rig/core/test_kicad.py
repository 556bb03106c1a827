"""rig part from-kicad: the four footprint fixtures give the pins their files state, by the stated rules.

The expected positions are the pad coordinates written into tests/data/footprints/*.kicad_mod,
shifted by the centre of the pins' bounding box worked out by hand; the diameters are the drills
minus 0.2 mm (KLC F7.6); the bodies are the outlines' extremes, worked out by hand (the TO-92's
arc is a circle of radius 2.5 mm about (1.27, 0)).
"""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rig.cli import main
from rig.core import SpecError, component_toml, lead_diameter_mm, load_component, load_rig, read_footprint
from rig.sim import Camera

FOOTPRINTS = Path(__file__).resolve().parents[2] / "data" / "footprints"
TOL = 1e-6


def pins_of(part):
    return {p.name: (p.x_mm, p.z_mm, p.diameter_mm) for p in part.spec.pins}


def assert_pins(part, expected: dict):
    got = pins_of(part)
    assert list(got) == list(expected)
    for name, (x, z, d) in expected.items():
        assert got[name] == pytest.approx((x, z, d), abs=TOL), name


def test_to92_inline_pins_and_fab_arc():
    part = read_footprint(FOOTPRINTS / "TO-92_Inline.kicad_mod", body="fab")
    # KiCad x 0, 1.27, 2.54 at y 0; the pins' centre is x 1.27; drill 0.75
    assert_pins(part, {"1": (-1.27, 0.0, 0.55), "2": (0.0, 0.0, 0.55), "3": (1.27, 0.0, 0.55)})
    assert part.origin_kicad_mm == (1.27, 0.0)
    # F.Fab: a chord at y 2 and the arc over the top through (1.27, -2.5): x from 1.27 - 2.5 to
    # 1.27 + 2.5 (the arc passes both sides' extremes), y from -2.5 to 2
    body = part.spec.body
    assert body.center_mm == pytest.approx((0.0, -0.25), abs=TOL)
    assert body.size_mm == pytest.approx((5.0, 4.5), abs=TOL)
    court = read_footprint(FOOTPRINTS / "TO-92_Inline.kicad_mod").spec.body  # F.CrtYd rect (-1.6,-2.75)-(4.14,2.35)
    assert court.center_mm == pytest.approx((1.27 - 1.27, -0.2), abs=TOL)
    assert court.size_mm == pytest.approx((5.74, 5.1), abs=TOL)


def test_header_2x5_pins_and_courtyard():
    part = read_footprint(FOOTPRINTS / "PinHeader_2x05_P2.54mm_Vertical.kicad_mod")
    # odd pads at x 0, even at x 2.54, rows at y 0, 2.54, ..., 10.16; centre (1.27, 5.08); drill 1.0
    expected = {}
    for row in range(5):
        expected[str(2 * row + 1)] = (-1.27, -5.08 + 2.54 * row, 0.8)
        expected[str(2 * row + 2)] = (1.27, -5.08 + 2.54 * row, 0.8)
    assert_pins(part, expected)
    body = part.spec.body  # F.CrtYd lines (-1.8, -1.8) to (4.35, 11.95)
    assert body.center_mm == pytest.approx((1.275 - 1.27, 5.075 - 5.08), abs=TOL)
    assert body.size_mm == pytest.approx((6.15, 13.75), abs=TOL)


def test_dip8_pins_counter_clockwise_and_fab_poly():
    part = read_footprint(FOOTPRINTS / "DIP-8_W7.62mm.kicad_mod", body="fab")
    # pins 1-4 down the left row (x 0), 5-8 up the right row (x 7.62); centre (3.81, 3.81); drill 0.8
    expected = {str(i): (-3.81, -3.81 + 2.54 * (i - 1), 0.6) for i in range(1, 5)}
    expected |= {str(i): (3.81, 3.81 - 2.54 * (i - 5), 0.6) for i in range(5, 9)}
    assert_pins(part, expected)
    body = part.spec.body  # the F.Fab polygon spans x 0.635..6.985, y -1.27..8.89
    assert body.center_mm == pytest.approx((0.0, 0.0), abs=TOL)
    assert body.size_mm == pytest.approx((6.35, 10.16), abs=TOL)


def test_connector_mounting_holes_are_left_out_with_a_note():
    part = read_footprint(FOOTPRINTS / "Connector_1x04_P2.50mm_MountingHoles.kicad_mod")
    # pads 1-4 at x 0, 2.5, 5, 7.5 (centre 3.75); drill 1.0, pad 4 a slot 1.2 x 0.9 (its width 0.9 counts)
    assert_pins(part, {"1": (-3.75, 0.0, 0.8), "2": (-1.25, 0.0, 0.8), "3": (1.25, 0.0, 0.8), "4": (3.75, 0.0, 0.7)})
    left_out = [n for n in part.notes if "left out" in n]
    assert len(left_out) == 3
    assert sum("non-plated hole" in n for n in left_out) == 2
    assert any("'MP'" in n and "mechanical" in n for n in left_out)
    text = component_toml(part)
    assert text.count("left out") == 3 and "oval drill 1.2 x 0.9" in text


@pytest.mark.parametrize(
    "name",
    [
        "TO-92_Inline",
        "PinHeader_2x05_P2.54mm_Vertical",
        "DIP-8_W7.62mm",
        "Connector_1x04_P2.50mm_MountingHoles",
    ],
)
@pytest.mark.parametrize("body", ["courtyard", "fab", "none"])
def test_toml_loads_back_to_the_same_spec(tmp_path, name, body):
    part = read_footprint(FOOTPRINTS / f"{name}.kicad_mod", body=body)
    out = tmp_path / "part.toml"
    out.write_text(component_toml(part))
    assert load_component(out) == part.spec
    assert tomllib.loads(out.read_text())["pins"][0]["name"] == part.spec.pins[0].name


def test_lead_rules():
    assert lead_diameter_mm(1.0) == 0.8
    assert lead_diameter_mm(1.0, "ratio:0.7") == 0.7
    part = read_footprint(FOOTPRINTS / "TO-92_Inline.kicad_mod", lead_rule="minus:0.25")
    assert [p.diameter_mm for p in part.spec.pins] == pytest.approx([0.5] * 3, abs=TOL)
    part = read_footprint(FOOTPRINTS / "TO-92_Inline.kicad_mod", lead_diameter=0.45, pin_length_mm=6.0)
    assert {(p.diameter_mm, p.length_mm) for p in part.spec.pins} == {(0.45, 6.0)}
    for rule in ("minus", "times:2", "ratio:1.5", "minus:0.8"):
        with pytest.raises(SpecError):
            read_footprint(FOOTPRINTS / "TO-92_Inline.kicad_mod", lead_rule=rule)


def write_fp(folder: Path, pads: str, graphics: str = "") -> Path:
    path = folder / "probe.kicad_mod"
    path.write_text(f'(footprint "Probe" (version 20211014) (generator pcbnew)\n  (layer "F.Cu")\n{graphics}{pads})\n')
    return path


RECT = '  (fp_rect (start -2 -2) (end 6 4) (layer "F.CrtYd") (width 0.05))\n'


def pad(number, x, y, kind="thru_hole", drill="(drill 1)"):
    return f'  (pad "{number}" {kind} circle (at {x} {y}) (size 1.6 1.6) {drill} (layers *.Cu *.Mask))\n'


def test_frame_convention_kicad_x_is_image_right_and_top_row_faces_the_camera(tmp_path):
    """KiCad +x -> component +x -> right in the image at commanded angle 0; KiCad +y (down the
    screen) -> component +z -> away from the camera, which sits at z = -Lz."""
    path = write_fp(tmp_path, pad(1, 0, 0) + pad(2, 3, 0) + pad(3, 0, 2), RECT)
    part = read_footprint(path, origin="footprint")
    assert_pins(part, {"1": (0.0, 0.0, 0.8), "2": (3.0, 0.0, 0.8), "3": (0.0, 2.0, 0.8)})
    rig = load_rig("default")
    tips = np.array([[p.x_mm, rig.grip.tip_y_mm, p.z_mm] for p in part.spec.pins])
    u = Camera.from_spec(rig).project(tips)[:, 0]
    assert u[1] > u[0]  # KiCad +x is to the right in the image
    centre = np.array([0.0, 0.0, -rig.camera.distance_to_axis_mm])
    depth = np.linalg.norm(tips - centre, axis=1)
    assert depth[2] > depth[0]  # KiCad's top row (small y) is the one nearer the camera
    moved = read_footprint(path)  # the pins' centre as origin: KiCad (1.5, 1)
    assert_pins(moved, {"1": (-1.5, -1.0, 0.8), "2": (1.5, -1.0, 0.8), "3": (-1.5, 1.0, 0.8)})


@pytest.mark.parametrize(
    "text, body, words",
    [
        (
            '(module "Old" (layer F.Cu)\n  (pad 1 thru_hole circle (at 0 0) (size 1 1) (drill 0.8)))\n',
            "courtyard",
            "KiCad 5",
        ),
        ("hello", "courtyard", "not a KiCad 6+ footprint"),
        (
            '(footprint "S" (layer "F.Cu")\n  (pad "1" smd rect (at 0 0) (size 1 1) (layers "F.Cu")))\n',
            "none",
            "no through-hole",
        ),
        (
            '(footprint "N" (layer "F.Cu")\n' + pad(1, 0, 0) + pad(2, 3, 0) + ")\n",
            "courtyard",
            "no graphics on layer F.CrtYd",
        ),
        ('(footprint "O" (layer "F.Cu")\n' + pad(1, 0, 0) + pad(2, 0.5, 0) + ")\n", "none", "overlaps pin 1"),
        ('(footprint "B" (layer "F.Cu"\n', "courtyard", "not a readable KiCad footprint"),
    ],
)
def test_bad_footprints_are_one_line_spec_errors(tmp_path, text, body, words):
    path = tmp_path / "bad.kicad_mod"
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        read_footprint(path, body=body)
    message = str(info.value)
    assert words in message and "\n" not in message and str(path) in message


def test_missing_file(tmp_path):
    with pytest.raises(SpecError, match="no such file"):
        read_footprint(tmp_path / "none.kicad_mod")


def test_cli_writes_a_spec_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "dip8.toml"
    src = str(FOOTPRINTS / "DIP-8_W7.62mm.kicad_mod")
    assert main(["part", "from-kicad", src, "--out", str(out), "--body", "fab", "--pin-length-mm", "7"]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}" in printed and "fits rig default" in printed
    spec = load_component(out)
    assert spec.name == "dip8" and len(spec.pins) == 8 and spec.pins[0].length_mm == 7.0
    assert main(["part", "from-kicad", src, "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["part", "from-kicad", src, "--out", str(out), "--force", "--lead-diameter-mm", "0.5"]) == 0
    assert load_component(out).pins[0].diameter_mm == 0.5
    assert main(["part", "from-kicad", src, "--out", str(out), "--force", "--lead-from-drill", "bad"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rig: error: ") and err.count("\n") == 1


@pytest.mark.render
@pytest.mark.parametrize(
    "footprint, flags",
    [("TO-92_Inline", ["--angles", "paper"]), ("DIP-8_W7.62mm", ["--angles", "auto"])],
)
def test_generated_spec_renders_and_validates(tmp_path, capsys, footprint, flags):
    """rig validate on the generated spec: two trials at spp 4 on the default rig, every method.
    (The DIP-8's rows hide each other at k*45 deg: its views are the occlusion-free plan.)"""
    spec = tmp_path / "part.toml"
    assert main(["part", "from-kicad", str(FOOTPRINTS / f"{footprint}.kicad_mod"), "--out", str(spec)]) == 0
    data = tmp_path / "set"
    argv = ["validate", "--component", str(spec), "--trials", "2", "--spp", "4", "--out", str(data)]
    assert main(argv + flags + ["--json", str(tmp_path / "validate.json")]) == 0
    capsys.readouterr()
    methods = json.loads((tmp_path / "validate.json").read_text())["methods"]
    truth = np.array([t["tips_mm"] for t in json.loads((data / "truth.json").read_text())["trials"]])
    n_pins = len(load_component(spec).pins)
    assert truth.shape == (2, n_pins, 3)
    for method in ("iterative", "joint", "map"):
        assert methods[method]["failures"] == 0, method
        est = json.loads((data / f"estimates-{method}.json").read_text())
        errors = np.abs(np.array([t["tips_mm"] for t in est["trials"]]) - truth)
        assert errors[:, :, [0, 2]].max() < 0.05, method  # the machine's tolerance on every tip, x and z
