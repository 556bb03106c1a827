"""The frames and conventions of docs/conventions.md, each against a hand computation."""

import numpy as np
import pytest

from pipeline.camera import Calibration, project, ray_directions, rotate_about_axis, tilt_rotation
from rig.sim import Camera, points_at_views, rig_calibration

F_MM, PITCH_MM, LZ = 16.0, 4.8e-3, 121.0
FX = F_MM / PITCH_MM


def test_rotation_about_axis_is_paper_eq2():
    # (x, z) -> (x cos t + z sin t, -x sin t + z cos t)
    t = np.deg2rad(30.0)
    out = rotate_about_axis(np.array([6.0, -5.0, 8.0]), t)
    assert out == pytest.approx([6 * np.cos(t) + 8 * np.sin(t), -5.0, -6 * np.sin(t) + 8 * np.cos(t)])


def test_pin_at_start_angle_moves_on_its_circle():
    # a pin at radius r and start angle theta0 (from +Z toward +X) sits at (r sin theta0, r cos theta0)
    r, theta0, theta = 10.0, np.deg2rad(20.0), np.deg2rad(55.0)
    pin = np.array([r * np.sin(theta0), 0.0, r * np.cos(theta0)])
    out = rotate_about_axis(pin, theta)
    assert out[[0, 2]] == pytest.approx([r * np.sin(theta0 + theta), r * np.cos(theta0 + theta)])


def test_projection_is_paper_eq6_7(default_rig):
    cal = rig_calibration(default_rig)
    r, theta0, theta, y = 10.0, np.deg2rad(37.0), np.deg2rad(45.0), -5.0
    pin = np.array([r * np.sin(theta0), y, r * np.cos(theta0)])
    u, v = project(cal, rotate_about_axis(pin, theta))
    x_sensor = F_MM * r * np.sin(theta0 + theta) / (r * np.cos(theta0 + theta) + LZ)  # eq. 7, mm
    y_sensor = F_MM * y / (r * np.cos(theta0 + theta) + LZ)
    assert u == pytest.approx(640.0 + x_sensor / PITCH_MM, abs=1e-9)
    assert v == pytest.approx(480.0 - y_sensor / PITCH_MM, abs=1e-9)  # v grows downward, +Y is up


def test_hand_computed_pixel(default_rig):
    # tip (6, -5, 8) at angle 0: z_C = 129, u = 640 + 3333.33 * 6 / 129, v = 480 + 3333.33 * 5 / 129
    u, v = Camera.from_spec(default_rig).project(np.array([6.0, -5.0, 8.0]))
    assert u == pytest.approx(640.0 + FX * 6 / 129)
    assert v == pytest.approx(480.0 + FX * 5 / 129)


def test_principal_point_is_sensor_centre_in_continuous_coordinates(default_rig):
    cam = Camera.from_spec(default_rig)
    # pixel i covers [i, i + 1): the centre of a 1280 x 960 sensor is (640, 480)
    assert cam.principal_point_px == (640.0, 480.0)
    assert cam.project(np.array([0.0, 0.0, 0.0])) == pytest.approx([640.0, 480.0])
    # camera at (0, 0, -Lz) looking along +Z: +X is image right
    u, _ = cam.project(np.array([1.0, 0.0, 0.0]))
    assert u > 640.0


def test_true_camera_and_calibration_agree_with_tilt(default_rig):
    from rig.core import AxisSpec

    rig = default_rig.model_copy(update={"axis": AxisSpec(tilt_deg=(0.7, -0.4))})
    points = np.random.default_rng(1).uniform([-15, -8, -15], [15, 2, 15], (50, 3))
    assert Camera.from_spec(rig).project(points) == pytest.approx(project(rig_calibration(rig), points), abs=1e-9)


def test_tilt_convention():
    alpha, beta = np.deg2rad(0.5), np.deg2rad(-0.3)
    axis_in_camera = tilt_rotation(alpha, beta) @ [0.0, 1.0, 0.0]
    # Rx(alpha) Rz(beta) (0, 1, 0) = (-sin b, cos a cos b, sin a cos b)
    expected = [-np.sin(beta), np.cos(alpha) * np.cos(beta), np.sin(alpha) * np.cos(beta)]
    assert axis_in_camera == pytest.approx(expected)


def test_rays_pass_through_projected_points():
    cal = Calibration(F_MM, PITCH_MM, (640.0, 480.0), LZ, (0.01, -0.02))
    points = np.array([[3.0, -4.0, 7.0], [-9.0, 1.0, -12.0]])
    d = ray_directions(cal, project(cal, points))
    to_point = points - np.array([0.0, 0.0, -LZ])
    assert np.cross(d, to_point) == pytest.approx(np.zeros((2, 3)), abs=1e-9)


def test_rig_and_pipeline_rotations_agree():
    pts = np.array([[6.0, -5.0, 8.0], [-4.5, -5.0, 8.0]])
    angles = np.deg2rad([0.0, 45.0, 200.0])
    rig_side = points_at_views(pts, angles, np.zeros((3, 2)))
    assert rig_side == pytest.approx(rotate_about_axis(pts[None], angles[:, None]))
