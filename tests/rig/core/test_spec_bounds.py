"""Spec bounds and range checks refused at their edges: the shaft's amplitude bound and the
field-of-view check of a part on a rig (:func:`rig.core.check_fits`)."""

import math

import pytest
from pydantic import ValidationError

from rig.core import SCENES_DIR as SCENES
from rig.core import ShaftSpec, SpecError, check_fits, load_component, load_rig


@pytest.mark.parametrize("amplitude_deg", [0.0, 0.5, 90.0])
def test_shaft_amplitude_inside_0_to_90_deg_is_accepted(amplitude_deg):
    assert ShaftSpec(amplitude_deg=amplitude_deg).amplitude_deg == amplitude_deg


@pytest.mark.parametrize("amplitude_deg", [-1e-9, 90.000001, 180.0, math.inf, math.nan])
def test_shaft_amplitude_outside_0_to_90_deg_is_refused(amplitude_deg):
    with pytest.raises(ValidationError, match="amplitude_deg"):
        ShaftSpec(amplitude_deg=amplitude_deg)


def test_shaft_amplitude_out_of_range_in_a_rig_file_names_the_field(tmp_path):
    path = tmp_path / "rig.toml"
    text = (SCENES / "rigs" / "default.toml").read_text()
    assert "amplitude_deg = 0.5 " in text
    path.write_text(text.replace("amplitude_deg = 0.5 ", "amplitude_deg = 91.0 "))
    with pytest.raises(SpecError) as info:
        load_rig(path)
    assert info.value.field == "shaft.amplitude_deg"


def _with_tip_y(rig, tip_y_mm):
    return rig.model_copy(update={"grip": rig.grip.model_copy(update={"tip_y_mm": tip_y_mm})})


def _deepest_tip_in_view_mm(rig, part):
    """How far below plane A the tips may reach and still image inside the sensor's last row: the
    tip row is v = cy + f |y| / z, largest where a pin is nearest the camera, z = Lz - r over a turn
    (r the pin's distance from the axis), so |y| <= (H - cy) (Lz - r_max) / f."""
    cam = rig.camera
    f_px = cam.focal_length_mm / (cam.pixel_pitch_um * 1e-3)
    r_max = max(math.hypot(p.x_mm, p.z_mm) for p in part.pins)
    return (cam.resolution_px[1] - cam.principal_point[1]) * (cam.distance_to_axis_mm - r_max) / f_px


def test_tips_below_the_image_are_refused_at_the_geometric_limit():
    rig, part = load_rig("default"), load_component("table1-2pin")
    limit = _deepest_tip_in_view_mm(rig, part)
    check_fits(part, _with_tip_y(rig, -0.999 * limit))
    with pytest.raises(SpecError, match="leaves the camera's field of view") as info:
        check_fits(part, _with_tip_y(rig, -1.001 * limit))
    assert info.value.field == "pins[0]"  # P1, 10 mm from the axis, comes nearest the camera


def test_tips_above_the_image_are_refused():
    rig, part = load_rig("default"), load_component("table1-2pin")
    limit = _deepest_tip_in_view_mm(rig, part)  # the principal point is centred: the same height above
    check_fits(part, _with_tip_y(rig, 0.999 * limit))
    with pytest.raises(SpecError, match="leaves the camera's field of view"):
        check_fits(part, _with_tip_y(rig, 1.001 * limit))


def _one_pin_at(part, x_mm):
    return part.model_copy(update={"pins": [part.pins[0].model_copy(update={"x_mm": x_mm, "z_mm": 0.0})]})


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["right", "left"])
def test_a_pin_beyond_the_image_side_is_refused(sign):
    # over a turn a pin's rim sweeps a circle of radius r + d/2 about the axis; its image is widest where the
    # camera's line of sight is tangent to that circle, at sin(phi) = (r + d/2) / Lz, and that edge is inside
    # the image while tan(phi) <= (W / 2) / f
    rig, part = load_rig("default"), load_component("table1-2pin")
    cam = rig.camera
    f_px = cam.focal_length_mm / (cam.pixel_pitch_um * 1e-3)
    half_width = cam.resolution_px[0] - cam.principal_point[0]
    r_max = cam.distance_to_axis_mm * math.sin(math.atan(half_width / f_px)) - part.pins[0].diameter_mm / 2
    with pytest.raises(SpecError, match="leaves the camera's field of view"):
        check_fits(_one_pin_at(part, sign * 1.01 * r_max), rig)
    check_fits(_one_pin_at(part, sign * 0.99 * r_max), rig)


def test_a_pin_reaching_the_camera_is_refused():
    rig, part = load_rig("default"), load_component("table1-2pin")
    near = rig.model_copy(update={"camera": rig.camera.model_copy(update={"distance_to_axis_mm": 9.0})})
    with pytest.raises(SpecError, match="reaches the camera"):
        check_fits(part, near)
