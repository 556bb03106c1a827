"""The shaft rotation of paper 000 eq. 2, in its three forms in pipeline.camera: on (x, z) pairs, on
3-D points and as matrices.  Expected values are hand computations, or one form checked against
another, never the formula under test copied into the test."""

import numpy as np
import pytest

from pipeline.camera import (
    rotate_about_axis,
    rotate_xz,
    rotate_xz_components,
    shaft_rotation_matrix,
    shaft_rotation_matrix_xz,
)

QUARTER = np.pi / 2
RNG = np.random.default_rng(20260513)
POINTS = RNG.normal(scale=20.0, size=(7, 3))  # mm
ANGLES = RNG.uniform(-3 * np.pi, 3 * np.pi, size=5)  # rad


def test_a_quarter_turn_takes_plus_z_to_plus_x():
    # x' = x cos t + z sin t, z' = -x sin t + z cos t at t = 90 deg: (0, 0, 1) -> (1, 0, 0)
    assert rotate_about_axis([0.0, 0.0, 1.0], QUARTER) == pytest.approx([1.0, 0.0, 0.0], abs=1e-15)
    assert rotate_xz([0.0, 1.0], QUARTER) == pytest.approx([1.0, 0.0], abs=1e-15)
    assert shaft_rotation_matrix(QUARTER) @ [0.0, 0.0, 1.0] == pytest.approx([1.0, 0.0, 0.0], abs=1e-15)
    assert shaft_rotation_matrix_xz(QUARTER) @ [0.0, 1.0] == pytest.approx([1.0, 0.0], abs=1e-15)
    # and +X to -Z, the axis direction +Y fixed
    assert rotate_about_axis([1.0, 0.0, 0.0], QUARTER) == pytest.approx([0.0, 0.0, -1.0], abs=1e-15)
    assert rotate_about_axis([0.0, 1.0, 0.0], QUARTER) == pytest.approx([0.0, 1.0, 0.0], abs=1e-15)


def test_a_turn_by_30_degrees_by_hand():
    # (2, 5, -1) at 30 deg: x' = 2 (sqrt 3 / 2) - 1 / 2, z' = -2 / 2 - sqrt 3 / 2; y stays 5
    expected = [1.7320508075688772 - 0.5, 5.0, -1.0 - 0.8660254037844386]
    assert rotate_about_axis([2.0, 5.0, -1.0], np.deg2rad(30.0)) == pytest.approx(expected, abs=1e-14)
    assert rotate_xz([2.0, -1.0], np.deg2rad(30.0)) == pytest.approx(expected[::2], abs=1e-14)
    assert shaft_rotation_matrix(np.deg2rad(30.0)) @ [2.0, 5.0, -1.0] == pytest.approx(expected, abs=1e-14)


def test_a_pin_on_a_circle_advances_its_start_angle():
    # paper 000 eq. 6-7: a pin at radius r and start angle a (from +Z toward +X) is at
    # (r sin a, r cos a); turned by t it is at (r sin(a + t), r cos(a + t))
    r, a = 7.5, np.deg2rad(-40.0)
    for t in ANGLES:
        turned = rotate_xz([r * np.sin(a), r * np.cos(a)], t)
        assert turned == pytest.approx([r * np.sin(a + t), r * np.cos(a + t)], abs=1e-12)


def test_the_3d_turn_is_the_xz_turn_with_y_unchanged_bitwise():
    # the rig's outputs are compared byte for byte, so the two forms must agree to the last bit
    for t in ANGLES:
        turned = rotate_about_axis(POINTS, t)
        assert np.array_equal(turned[:, [0, 2]], rotate_xz(POINTS[:, [0, 2]], t))
        assert np.array_equal(turned[:, 1], POINTS[:, 1])


def test_the_component_form_is_the_xz_turn_bitwise():
    x, z = POINTS[:, 0], POINTS[:, 2]
    for t in ANGLES:
        turned = rotate_xz(POINTS[:, [0, 2]], t)
        xt, zt = rotate_xz_components(x, z, t)
        assert np.array_equal(xt, turned[:, 0]) and np.array_equal(zt, turned[:, 1])
    # x and z broadcast against a column of angles: one row per angle
    xt, zt = rotate_xz_components(x, z, ANGLES[:, None])
    assert xt.shape == zt.shape == (len(ANGLES), len(POINTS))
    assert np.array_equal(np.stack((xt, zt), -1), rotate_xz(POINTS[None, :, ::2], ANGLES[:, None]))
    assert rotate_xz_components(0.0, 1.0, QUARTER) == pytest.approx((1.0, 0.0), abs=1e-15)


def test_the_matrix_columns_are_the_turned_unit_vectors_bitwise():
    for t in ANGLES:
        turned = rotate_about_axis(np.eye(3), t)  # row j: unit vector j turned
        assert np.array_equal(shaft_rotation_matrix(t), turned.T)
        assert np.array_equal(shaft_rotation_matrix_xz(t), rotate_xz(np.eye(2), t).T)
        assert np.array_equal(shaft_rotation_matrix_xz(t), shaft_rotation_matrix(t)[::2, ::2])


def test_the_matrices_turn_points_as_the_functions_do():
    for t in ANGLES:
        assert POINTS @ shaft_rotation_matrix(t).T == pytest.approx(rotate_about_axis(POINTS, t), rel=1e-14, abs=1e-13)
        xz = POINTS[:, [0, 2]]
        assert xz @ shaft_rotation_matrix_xz(t).T == pytest.approx(rotate_xz(xz, t), rel=1e-14, abs=1e-13)


def test_turning_back_undoes_a_turn():
    for t in ANGLES:
        assert rotate_about_axis(rotate_about_axis(POINTS, t), -t) == pytest.approx(POINTS, abs=1e-12)
        xz = POINTS[:, [0, 2]]
        assert rotate_xz(rotate_xz(xz, t), -t) == pytest.approx(xz, abs=1e-12)
        m = shaft_rotation_matrix(t)
        assert m @ shaft_rotation_matrix(-t) == pytest.approx(np.eye(3), abs=1e-15)
        assert shaft_rotation_matrix(-t) == pytest.approx(m.T, abs=1e-15)  # the inverse is the transpose
        assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-14)
        assert shaft_rotation_matrix_xz(t) @ shaft_rotation_matrix_xz(-t) == pytest.approx(np.eye(2), abs=1e-15)


def test_turns_compose_by_adding_angles():
    a, b = ANGLES[:2]
    assert shaft_rotation_matrix(a) @ shaft_rotation_matrix(b) == pytest.approx(shaft_rotation_matrix(a + b), abs=1e-14)
    assert rotate_xz(rotate_xz(POINTS[:, ::2], a), b) == pytest.approx(rotate_xz(POINTS[:, ::2], a + b), abs=1e-12)


def test_shapes_broadcast_points_against_angles():
    k, n = len(ANGLES), len(POINTS)
    assert rotate_about_axis(POINTS[None], ANGLES[:, None]).shape == (k, n, 3)
    assert rotate_about_axis(POINTS[0], ANGLES).shape == (k, 3)  # one point at every angle
    assert rotate_xz(POINTS[None, :, ::2], ANGLES[:, None]).shape == (k, n, 2)
    assert rotate_xz([1.0, 2.0], 0.3).shape == (2,)
    assert shaft_rotation_matrix(0.3).shape == (3, 3)
    assert shaft_rotation_matrix(ANGLES).shape == (k, 3, 3)
    assert shaft_rotation_matrix(ANGLES.reshape(1, k)).shape == (1, k, 3, 3)
    assert shaft_rotation_matrix_xz(ANGLES).shape == (k, 2, 2)
    # each view's matrix is that of its own angle
    per_view = rotate_about_axis(POINTS[None], ANGLES[:, None])
    for j, t in enumerate(ANGLES):
        assert np.array_equal(per_view[j], rotate_about_axis(POINTS, t))
        assert np.array_equal(shaft_rotation_matrix(ANGLES)[j], shaft_rotation_matrix(t))
