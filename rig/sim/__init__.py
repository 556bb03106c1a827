"""Simulation layer: the physics and geometry of the rig, without a renderer.

The camera, the shaft's motion and error models, one trial's draws, the scene description and
meshes, the analytic truth of a view, the lens's diffraction and the illumination's
non-uniformity, the sensor model, analytic observations, occlusion planning and the commanded
angles of a run.  It imports :mod:`rig.core` and :mod:`pipeline`.
"""

from ._analytic import Scenario, image_errors, simulate_trial
from ._angles import commanded_angles
from ._camera import Camera, rig_calibration
from ._mesh import PIN_SECTIONS, component_meshes, export_ply, pin_mesh
from ._motion import (
    GripPose,
    angle_error_prior,
    draw_grip,
    draw_runout,
    points_at_views,
    shaft_angle_errors,
    tips_in_axis_frame,
)
from ._occlusion import (
    DEFAULT_MARGIN_PX,
    DEFAULT_MIN_SEPARATION_DEG,
    GRIP_SCHEMES,
    METHODS,
    SELECTIONS,
    OcclusionPlan,
    focal_length_px,
    free_intervals,
    plan_angles,
    predicted_error_mm,
    split_at_zero,
)
from ._optics import (
    BAND_WAVELENGTHS,
    CONDITIONAL_QUANTILES,
    GLARE_GRID_PX,
    KERNEL_NODES_PER_LAMBDA_N,
    MARGINAL_QUANTILES,
    PSF_ENCIRCLED_ENERGY,
    TEXTURE_MODES,
    Diffraction,
    airy_encircled_energy,
    airy_psf,
    diffraction_of,
    illuminate,
    illumination_field,
    veiling_glare,
    working_f_number,
)
from ._scene import SceneDescription, crop_window, describe_scene, part_to_axis
from ._sensor import (
    background_dn,
    distort_image,
    distort_points,
    fixed_patterns,
    has_distortion,
    sensor_model,
    to_digital,
    undistort_points,
)
from ._trial import PIN_STREAM, PinDraw, TrialDraw, draw_pins, draw_trial, pin_frames, pin_rng, trial_rng
from ._truth import edge_u_at_row, tangent_points, view_truth, views_truth

__all__ = [
    "Scenario",
    "image_errors",
    "simulate_trial",
    "commanded_angles",
    "Camera",
    "rig_calibration",
    "PIN_SECTIONS",
    "pin_mesh",
    "component_meshes",
    "export_ply",
    "GripPose",
    "draw_grip",
    "draw_runout",
    "shaft_angle_errors",
    "angle_error_prior",
    "tips_in_axis_frame",
    "points_at_views",
    "DEFAULT_MARGIN_PX",
    "DEFAULT_MIN_SEPARATION_DEG",
    "METHODS",
    "GRIP_SCHEMES",
    "SELECTIONS",
    "OcclusionPlan",
    "focal_length_px",
    "free_intervals",
    "predicted_error_mm",
    "plan_angles",
    "split_at_zero",
    "PSF_ENCIRCLED_ENERGY",
    "BAND_WAVELENGTHS",
    "KERNEL_NODES_PER_LAMBDA_N",
    "MARGINAL_QUANTILES",
    "CONDITIONAL_QUANTILES",
    "TEXTURE_MODES",
    "GLARE_GRID_PX",
    "airy_psf",
    "airy_encircled_energy",
    "working_f_number",
    "Diffraction",
    "diffraction_of",
    "illumination_field",
    "veiling_glare",
    "illuminate",
    "part_to_axis",
    "SceneDescription",
    "describe_scene",
    "crop_window",
    "sensor_model",
    "fixed_patterns",
    "background_dn",
    "to_digital",
    "has_distortion",
    "distort_points",
    "undistort_points",
    "distort_image",
    "PIN_STREAM",
    "PinDraw",
    "draw_pins",
    "pin_frames",
    "pin_rng",
    "TrialDraw",
    "draw_trial",
    "trial_rng",
    "tangent_points",
    "view_truth",
    "views_truth",
    "edge_u_at_row",
]
