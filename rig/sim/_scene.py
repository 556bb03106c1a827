"""Renderer-agnostic description of the backlit rig: camera, backlight and the part's meshes.

Everything here is in the axis frame R (mm, docs/conventions.md): the camera's pose comes from
:class:`rig.sim.Camera` (true tilt), the backlight is a uniform emitting rectangle behind the
axis facing the camera, and the part's meshes are placed per view by one rigid transform,
:func:`part_to_axis`, built exactly as :func:`rig.sim.tips_in_axis_frame` and
:func:`rig.sim.points_at_views` place the truth (grip, then true view angle, then runout).
A renderer (:class:`rig.render.MitsubaRenderer`) turns this into its own scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.camera import shaft_rotation_matrix
from rig.core import ComponentSpec, RigSpec

from ._camera import Camera
from ._mesh import component_meshes
from ._motion import GripPose
from ._optics import BACKLIGHT_BEHIND_MM, Diffraction, diffraction_of
from ._trial import PinDraw

__all__ = [
    "BACKLIGHT_BEHIND_MM",
    "part_to_axis",
    "SceneDescription",
    "describe_scene",
    "crop_window",
]


def part_to_axis(grip: GripPose, view_angle_rad: float, runout_mm=(0.0, 0.0)) -> np.ndarray:
    """4x4 transform from the component frame to frame R at one view.

    The grip turns the part by its rotation and shifts it by its offset (this is the first
    view's pose, :func:`rig.sim.tips_in_axis_frame`); the shaft then turns it by the view's
    true angle about +Y (:func:`pipeline.camera.shaft_rotation_matrix`, paper 000 eq. 2) and the
    rotation centre is displaced by the view's runout (x, z) (:func:`rig.sim.points_at_views`).

    Parameters
    ----------
    grip : GripPose
    view_angle_rad : float
        The view's true (absolute) shaft angle, rad.
    runout_mm : (2,) array_like, optional
        The view's runout (x, z), mm (default none).

    Returns
    -------
    (4, 4) ndarray
        Homogeneous transform, mm.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.sim import GripPose, part_to_axis
    >>> m = part_to_axis(GripPose(0.0, 0.0, 0.0), np.pi / 2, (0.001, 0.0))
    >>> np.round(m @ [0.0, 0.0, 1.0, 1.0], 12) + 0.0  # +Z turns to +X, then the runout
    array([1.001, 0.   , 0.   , 1.   ])
    """
    grip_m = np.eye(4)
    grip_m[:3, :3] = shaft_rotation_matrix(grip.rotation_rad)
    grip_m[:3, 3] = (grip.offset_x_mm, 0.0, grip.offset_z_mm)
    view_m = np.eye(4)
    view_m[:3, :3] = shaft_rotation_matrix(view_angle_rad)
    view_m[:3, 3] = (runout_mm[0], 0.0, runout_mm[1])
    return view_m @ grip_m


@dataclass(frozen=True)
class SceneDescription:
    """What any renderer needs to image one part on one rig.

    Attributes
    ----------
    camera : Camera
        True camera (intrinsics and the axis's true tilt).
    camera_to_axis : (4, 4) array
        Pose of the camera frame (x right, y up, z forward) in frame R.
    fov_x_deg : float
        Horizontal field of view of the pinhole, deg.
    principal_offset : (2,) tuple
        Principal point as Mitsuba's offsets, fractions of width/height from the centre.
    f_number, focus_distance_mm : float
        Aperture (0 = pinhole) and focus distance for depth of field.
    backlight_to_axis : (4, 4) array
        Maps the unit square [-1, 1]^2 (normal +z) to the backlight rectangle in frame R.
    finishes : dict name -> (finish, roughness_alpha)
        The surface of each mesh that is not black: a pin's :attr:`rig.core.PinSpec.finish`
        (``tin``) and its GGX roughness alpha; a mesh not listed (the body, black pins) reflects
        nothing.
    meshes : dict name -> (vertices (V, 3) float64 mm, faces (F, 3) int)
        The part in the component frame.
    diffraction : rig.sim.Diffraction or None
        The lens's Airy PSF (``[optics]`` ``diffraction``), or None (default) for none.

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import describe_scene
    >>> scene = describe_scene(load_component("table1-2pin"), load_rig("default"), sections=16)
    >>> scene.resolution_px, scene.camera_to_axis.shape, round(scene.fov_x_deg, 3)
    ((1280, 960), (4, 4), 21.737)
    """

    camera: Camera
    camera_to_axis: np.ndarray
    fov_x_deg: float
    principal_offset: tuple[float, float]
    f_number: float
    focus_distance_mm: float
    backlight_to_axis: np.ndarray
    finishes: dict
    meshes: dict = field(repr=False)
    diffraction: Diffraction | None = None

    @property
    def resolution_px(self) -> tuple[int, int]:
        """(width, height) of the sensor, px."""
        return self.camera.resolution_px


def describe_scene(
    component: ComponentSpec, rig: RigSpec, sections: int | None = None, pins: PinDraw | None = None
) -> SceneDescription:
    """The scene of ``component`` on ``rig`` (meshes from :func:`rig.sim.component_meshes`).

    Parameters
    ----------
    component : ComponentSpec
    rig : RigSpec
        Its true camera (and tilt), lens aperture and the pins' ``grip.tip_y_mm``.
    sections : int, optional
        Sections of each pin mesh (default :data:`PIN_SECTIONS`).
    pins : PinDraw, optional
        One part's drawn pins (:attr:`rig.sim.TrialDraw.pins`): a part whose pins deviate needs
        its trial's scene (default the nominal pins).

    Returns
    -------
    SceneDescription
        In frame R, mm; the backlight 60 mm behind the axis, facing the camera.

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import describe_scene
    >>> scene = describe_scene(load_component("table1-2pin"), load_rig("default"), sections=16)
    >>> list(scene.meshes), scene.principal_offset, scene.f_number, scene.focus_distance_mm
    (['pin_P1', 'pin_P2', 'body'], (0.0, 0.0), 0.0, 121.0)
    >>> vertices, faces = scene.meshes["pin_P1"]
    >>> vertices.shape[1], faces.shape[1]
    (3, 3)
    """
    camera = Camera.from_spec(rig)
    width, height = camera.resolution_px
    fov_x = math.degrees(2 * math.atan(width * camera.pixel_pitch_mm / (2 * camera.focal_length_mm)))
    cx, cy = camera.principal_point_px
    # Mitsuba: cx = W (0.5 - offset_x), and likewise in y (pixel i covers [i, i + 1))
    offset = (0.5 - cx / width, 0.5 - cy / height)
    lz = camera.distance_to_axis_mm
    # half-extent that fills the view at the backlight's depth, with room for the tilt
    depth = lz + BACKLIGHT_BEHIND_MM
    half_w = 1.5 * depth * (width / 2 + abs(cx - width / 2)) * camera.pixel_pitch_mm / camera.focal_length_mm
    half_h = 1.5 * depth * (height / 2 + abs(cy - height / 2)) * camera.pixel_pitch_mm / camera.focal_length_mm
    light = np.diag([half_w, half_h, 1.0, 1.0])
    light[:3, :3] = shaft_rotation_matrix(math.pi) @ light[:3, :3]  # normal -z: faces the camera
    light[:3, 3] = (0.0, 0.0, BACKLIGHT_BEHIND_MM)
    kwargs = {} if sections is None else {"sections": sections}
    meshes = {
        name: (np.asarray(m.vertices, float), np.asarray(m.faces, np.int64))
        for name, m in component_meshes(component, rig.grip.tip_y_mm, pins=pins, **kwargs).items()
    }
    finishes = {f"pin_{p.name}": (p.finish, p.roughness_alpha) for p in component.pins if p.finish != "black"}
    return SceneDescription(
        camera,
        camera.camera_to_axis,
        fov_x,
        offset,
        rig.camera.f_number,
        rig.camera.focus_distance_mm or lz,
        light,
        finishes,
        meshes,
        diffraction_of(rig),
    )


def crop_window(component: ComponentSpec, rig: RigSpec, margin_px: int = 8) -> tuple[int, int, int, int]:
    """(x0, y0, w, h) px of the window that holds every pin tip and line L at every shaft angle.

    Columns span every pin's silhouette at any angle (with the grip's offset bound and the
    axis tilt), rows span from line L (the image of plane A, y = 0) down to below the lowest tip
    silhouette, each widened by ``margin_px`` and clipped to the sensor.  Pixel (i, j) of a crop
    is pixel (x0 + i, y0 + j) of the full frame.

    Parameters
    ----------
    component : ComponentSpec
    rig : RigSpec
        Its camera, grip offset bound, runout and ``grip.tip_y_mm``.
    margin_px : int, optional
        Pixels added on every side (default 8).

    Returns
    -------
    (x0, y0, w, h) : tuple of int
        The window, px (a dataset's ``image.window_px``).

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import crop_window
    >>> x0, y0, w, h = crop_window(load_component("table1-2pin"), load_rig("default"))
    >>> (x0, y0, w, h)
    (307, 472, 666, 169)
    >>> y0 < 480 < y0 + h  # line L (row 480 of the untilted default rig) is inside
    True
    """
    camera = Camera.from_spec(rig)
    width, height = camera.resolution_px
    grip_r = math.hypot(rig.grip.offset_mm, rig.grip.offset_mm) + rig.runout.amplitude_um * 1e-3
    radius = np.hypot(*component.layout_xz_mm.T) + grip_r + np.array([p.reach_mm for p in component.pins])
    if any(p.deviates for p in component.pins):  # the widest a drawn pin can reach
        for i, p in enumerate(component.pins):
            q = p.out_of_round_ratio
            radius[i] += p.length_mm * math.sin(math.radians(p.tilt_bound_deg)) + p.diameter_tolerance_mm / 2
            radius[i] += (p.diameter_mm + p.diameter_tolerance_mm) / 2 * (2 * q / (1 + q) - 1)
    angles = np.linspace(0.0, 2 * math.pi, 721)
    r_max = float(radius.max())
    ring = np.stack((r_max * np.sin(angles), np.zeros_like(angles), r_max * np.cos(angles)), axis=1)
    points = [ring + (0.0, y, 0.0) for y in (0.0, rig.grip.tip_y_mm)]
    uv = camera.project(np.concatenate(points))
    u_lo, v_lo = np.floor(uv.min(axis=0)).astype(int) - margin_px
    u_hi, v_hi = np.ceil(uv.max(axis=0)).astype(int) + margin_px
    x0, y0 = max(u_lo, 0), max(v_lo, 0)
    x1, y1 = min(u_hi, width), min(v_hi, height)
    return int(x0), int(y0), int(x1 - x0), int(y1 - y0)
