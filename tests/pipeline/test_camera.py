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


# ---- lens distortion: OpenCV's model, and its inverse checked against OpenCV itself ----

LENS = (-0.1, 0.05, 1e-3, -5e-4, 0.002)  # k1, k2, p1, p2, k3


def _lens_calibration(distortion=LENS, tilt=(0.0, 0.0)):
    from pipeline.camera import Calibration

    return Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, tilt, distortion)


def _opencv_camera(cal):
    # OpenCV's pixel centres are at integers: its principal point is ours less 0.5
    f = cal.focal_length_px
    cx, cy = cal.principal_point_px
    return np.array([[f, 0.0, cx - 0.5], [0.0, f, cy - 0.5], [0.0, 0.0, 1.0]]), np.array(cal.distortion)


def _full_frame_points(n=400, seed=5):
    rng = np.random.default_rng(seed)
    return np.column_stack((rng.uniform(0.0, 1280.0, n), rng.uniform(0.0, 960.0, n)))


def test_distort_points_is_opencvs_projection():
    import cv2

    from pipeline.camera import distort_points

    cal = _lens_calibration()
    k, dist = _opencv_camera(cal)
    ideal = _full_frame_points()
    # the ideal pixel's ray (x, y, 1) projected by OpenCV through its lens model, no rotation or shift
    x = (ideal - np.array(cal.principal_point_px)) / cal.focal_length_px
    rays = np.column_stack((x, np.ones(len(x))))
    projected, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k, dist)
    assert distort_points(cal, ideal) == pytest.approx(projected.reshape(-1, 2) + 0.5, abs=1e-9)


def test_undistort_points_matches_opencvs_iterative_undistortion_to_1e_6_px():
    import cv2

    from pipeline.camera import undistort_points

    cal = _lens_calibration()
    k, dist = _opencv_camera(cal)
    measured = _full_frame_points(seed=6)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-15)
    reference = cv2.undistortPoints(measured[:, None, :] - 0.5, k, dist, None, None, k, criteria).reshape(-1, 2) + 0.5
    assert np.abs(undistort_points(cal, measured) - reference).max() <= 1e-6


def test_undistortion_inverts_distortion_over_the_frame():
    from pipeline.camera import distort_points, undistort_points

    cal = _lens_calibration()
    ideal = _full_frame_points(seed=7)
    assert np.abs(undistort_points(cal, distort_points(cal, ideal)) - ideal).max() <= 1e-6
    measured = _full_frame_points(seed=8)
    assert np.abs(distort_points(cal, undistort_points(cal, measured)) - measured).max() <= 1e-6


def test_a_pinhole_calibration_leaves_points_as_they_are_bitwise():
    from pipeline.camera import undistort_line_L, undistort_points

    cal = _lens_calibration(distortion=(0.0,) * 5, tilt=(0.004, -0.003))
    uv = _full_frame_points(n=20)
    assert np.array_equal(undistort_points(cal, uv), uv) and np.array_equal(undistort_line_L(cal, uv), uv)


def test_unmeasured_points_stay_nan_and_do_not_stop_the_others():
    from pipeline.camera import distort_points, undistort_points

    cal = _lens_calibration()
    ideal = np.array([[100.0, 50.0], [np.nan, np.nan], [1200.0, 900.0]])
    back = undistort_points(cal, distort_points(cal, ideal))
    assert np.isnan(back[1]).all() and back[[0, 2]] == pytest.approx(ideal[[0, 2]], abs=1e-6)


def test_a_model_that_does_not_invert_is_a_clear_error():
    from pipeline.camera import undistort_points

    # k1 = -1 folds the model back at r = 1/sqrt(3): a point measured beyond its largest image has no inverse
    cal = _lens_calibration(distortion=(-1.0, 0.0, 0.0, 0.0, 0.0))
    beyond = np.array([[640.0 + 0.5 * cal.focal_length_px, 480.0]])  # x_d = 0.5 > 2 / (3 sqrt 3) = 0.385
    with pytest.raises(ValueError, match="does not invert"):
        undistort_points(cal, beyond)


def test_a_calibration_refuses_a_malformed_distortion():
    with pytest.raises(ValueError, match="five finite numbers"):
        _lens_calibration(distortion=(0.1, 0.0))
    with pytest.raises(ValueError, match="five finite numbers"):
        _lens_calibration(distortion=(np.nan, 0.0, 0.0, 0.0, 0.0))


def test_undistort_line_L_puts_a_sides_point_back_on_plane_A():
    from pipeline.camera import distort_points, project, ray_directions, undistort_line_L

    cal = _lens_calibration(tilt=(np.deg2rad(0.4), np.deg2rad(-0.3)))
    # a pin side: the points (x, y, z) + s (0, 1, 0) of frame R; where it crosses plane A is s = -y
    foot = np.array([[4.0, -1.5, 6.0], [-5.5, 2.0, -3.0], [0.7, 0.8, 9.0]])
    on_plane_a = foot * np.array([1.0, 0.0, 1.0])
    measured = distort_points(cal, project(cal, foot))  # the distorted image of a point off L
    carried = undistort_line_L(cal, measured)
    assert carried == pytest.approx(project(cal, on_plane_a), abs=1e-6)
    # its ray lies in plane A: no component along the axis
    assert ray_directions(cal, carried)[:, 1] == pytest.approx(0.0, abs=1e-9)
