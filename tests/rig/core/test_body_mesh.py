"""A mesh body against the pins a part's draw can give: bent, thicker, out of round, square."""

import math

import numpy as np
import pytest
import trimesh

from rig.core import SpecError, load_component, pin_hits_body

# table1-2pin's box in its root frame (y = 0 on the roots): x 0.75 +- 6.75, z 8 +- 1.5, 5 high;
# P1 stands at (6, 8), 8 mm long
BOX_EXTENTS, BOX_CENTRE, P1 = (13.5, 5.0, 3.0), (0.75, 2.5, 8.0), (6.0, 8.0)


LEG_DEPTH_MM = 4.0  # how far the leg beside P1 hangs below the roots


def _box(extents, centre) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=extents)
    box.apply_translation(centre)
    return box


def _leg_beside_p1(gap_mm: float) -> trimesh.Trimesh:
    """A 1 mm square leg hanging LEG_DEPTH_MM below the roots, its face ``gap_mm`` from P1's axis in -x."""
    height = 0.5 + LEG_DEPTH_MM
    return _box((1.0, height, 1.0), (P1[0] - gap_mm - 0.5, -LEG_DEPTH_MM + height / 2, P1[1]))


def _part(folder, leg: trimesh.Trimesh, pin_lines: str = "") -> object:
    trimesh.util.concatenate([_box(BOX_EXTENTS, BOX_CENTRE), leg]).export(folder / "body.stl")
    path = folder / "leg.toml"
    path.write_text(
        f"""name = "leg"
[pin_defaults]
length_mm = 8.0
{pin_lines}

[[pins]]
x_mm = 6.0
z_mm = 8.0

[[pins]]
x_mm = -4.5
z_mm = 8.0

[body]
mesh = "body.stl"
"""
    )
    return path


def _leaning_pin_enters_leg(gap_mm: float, radius_mm: float, lean_deg: float) -> bool:
    """Whether P1 leaning ``lean_deg`` toward the leg (the worst direction) reaches into it: points of
    the tilted cylinder's surface, placed one by one, tested against the leg's box."""
    a = math.radians(lean_deg)
    axis = np.array([-math.sin(a), -math.cos(a), 0.0])  # from the root down, leaning toward -x
    across = np.array([math.cos(a), -math.sin(a), 0.0])  # square to the axis in the lean's plane
    depth = np.array([0.0, 0.0, 1.0])
    t, psi = np.meshgrid(np.linspace(0.0, 8.0, 801), np.linspace(0.0, 2 * math.pi, 721))
    points = (
        t[..., None] * axis
        + radius_mm * (np.cos(psi)[..., None] * across + np.sin(psi)[..., None] * depth)
        + (P1[0], 0.0, P1[1])
    )
    x_face = P1[0] - gap_mm  # the leg: x in [face - 1, face], y in [-LEG_DEPTH_MM, 0.5], z 8 +- 0.5
    inside = (points[..., 0] < x_face) & (points[..., 1] > -LEG_DEPTH_MM) & (points[..., 1] < 0.0)
    return bool(np.any(inside & (np.abs(points[..., 2] - P1[1]) < 0.5)))


def test_a_leg_clear_of_the_straight_pin_but_not_of_a_2_degree_lean_is_refused_in_one_line(tmp_path):
    gap = 0.40  # the straight pin's side is 0.1 mm from the leg; leaning 2 deg it reaches 0.44 mm
    assert not _leaning_pin_enters_leg(gap, 0.3, 0.0) and _leaning_pin_enters_leg(gap, 0.3, 2.0)
    leg = _leg_beside_p1(gap)
    assert load_component(_part(tmp_path, leg, "diameter_mm = 0.6")).body.is_mesh  # straight pins clear it
    with pytest.raises(SpecError) as caught:
        load_component(_part(tmp_path, leg, "diameter_mm = 0.6\ntilt_bound_deg = 2.0"))
    message = str(caught.value)
    assert "\n" not in message
    assert "pins[0]: pin P1" in message
    assert "leaning up to 2 deg" in message and "crosses the body" in message
    assert f"(body mesh {(tmp_path / 'body.stl').resolve()})" in message


def test_a_leg_clear_of_every_2_degree_lean_is_accepted(tmp_path):
    gap = 0.46
    assert not _leaning_pin_enters_leg(gap, 0.3, 2.0)
    part = load_component(_part(tmp_path, _leg_beside_p1(gap), "diameter_mm = 0.6\ntilt_bound_deg = 2.0"))
    assert part.pins[0].tilt_bound_deg == 2.0


@pytest.mark.parametrize(
    ("pin_lines", "reach_mm"),
    [
        ("diameter_mm = 0.6\ndiameter_tolerance_mm = 0.1", 0.35),  # the largest drawn diameter, 0.7 mm
        ("diameter_mm = 0.6\nout_of_round_ratio = 1.2", 0.6 * 1.2 / 2.2),  # its major axis
        ('section = "rect"\nside_mm = [0.6, 0.6]\nsection_rotation_deg = 45.0', 0.3 * math.sqrt(2)),  # a corner
    ],
)
def test_the_widest_pin_a_spec_allows_is_kept_out_of_the_body(tmp_path, pin_lines, reach_mm):
    # a leg 0.01 mm inside the reach is refused, one 0.01 mm beyond it accepted
    with pytest.raises(SpecError, match=r"pins\[0\]: pin P1 .* crosses the body"):
        load_component(_part(tmp_path, _leg_beside_p1(reach_mm - 0.01), pin_lines))
    assert load_component(_part(tmp_path, _leg_beside_p1(reach_mm + 0.01), pin_lines)).body.is_mesh


def test_the_frustum_holds_every_leaning_pin():
    """Random legs around a leaning pin: wherever some lean within the bound reaches into a leg
    (sampled directions and surface points), pin_hits_body refuses it; with no lean the test is
    the straight cylinder's."""
    rng = np.random.default_rng(15)
    refused = 0
    for _ in range(40):
        lean_bound, r, length = rng.uniform(0.5, 6.0), rng.uniform(0.2, 0.5), rng.uniform(3.0, 9.0)
        centre = rng.uniform(-1.5, 1.5, 2)
        half = rng.uniform(0.1, 0.6, 2)
        bottom = -rng.uniform(0.2, length)
        leg = _box((2 * half[0], 1.0 - bottom, 2 * half[1]), (centre[0], (1.0 + bottom) / 2, centre[1]))
        enters = False
        # 1 % of the frustum's widest radius deep at least: beyond what its 32-gon of lines can miss
        margin = 0.01 * (r / math.cos(math.radians(lean_bound)) + length * math.tan(math.radians(lean_bound)))
        for lean in np.radians(np.linspace(0.0, lean_bound, 4)):
            for azimuth in np.linspace(0.0, 2 * math.pi, 16, endpoint=False):
                s_l, c_l = math.sin(lean), math.cos(lean)
                axis = np.array([s_l * math.cos(azimuth), -c_l, s_l * math.sin(azimuth)])
                u = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
                u /= np.linalg.norm(u)
                w = np.cross(axis, u)
                t, psi = np.meshgrid(np.linspace(0.0, length, 81), np.linspace(0.0, 2 * math.pi, 65))
                p = t[..., None] * axis + r * (np.cos(psi)[..., None] * u + np.sin(psi)[..., None] * w)
                inside = (np.abs(p[..., 0] - centre[0]) < half[0] - margin) & (
                    np.abs(p[..., 2] - centre[1]) < half[1] - margin
                )
                enters |= bool(np.any(inside & (p[..., 1] > bottom + 1e-3) & (p[..., 1] < -1e-3)))
        why = pin_hits_body(leg.vertices, leg.faces, 0.0, 0.0, r, -length, lean_bound)
        if enters:
            assert why is not None
        refused += why is not None
        straight = pin_hits_body(leg.vertices, leg.faces, 0.0, 0.0, r, -length)
        gap = math.hypot(max(abs(centre[0]) - half[0], 0.0), max(abs(centre[1]) - half[1], 0.0))
        if gap > r * 1.01 or gap < r * 0.99:  # clear of the cylinder's 32-gon band
            assert (straight is None) == (gap > r)
    assert 5 < refused < 35  # the draws exercise both verdicts
