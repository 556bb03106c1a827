"""Rendering the backlit rig with Mitsuba 3.  The only module that imports mitsuba.

The scene (:class:`rig.sim.SceneDescription`) is loaded once per part with ``optimize=False``
(each pin keeps its own shape and name); between views only the meshes' vertex positions are
replaced through ``mi.traverse`` (no reload, no recompilation).  Pins and body are black
(reflectance 0) in front of a uniform emitting rectangle of radiance 1, so the linear image is
the fraction of each pixel through which the backlight is seen: background 1, pin 0.

Two ways to integrate a pixel:

* ``ray`` (JIT variants, the default): the rig draws the sub-pixel positions itself, from the
  pixel's absolute index and the seed, asks the sensor for the ray (pinhole or thin lens),
  intersects the scene and averages the emitted radiance over the pixel: an exact box filter.
  Because a pixel's samples depend only on the pixel and the seed, a crop window gives the
  very same numbers as the same pixels of a full frame, and rendering is deterministic.
  Samplers: ``multijitter`` (a multi-jittered pattern, stratified in x, y and 2-D, with a
  per-pixel random toroidal shift), ``stratified`` (jittered sqrt(spp) x sqrt(spp) grid) and
  ``independent``.
* ``native``: ``mi.render`` with Mitsuba's own film, reconstruction filter and sampler (kept for
  the scalar variant, which has no vectorised ray API, and for comparisons in
  ``rig check-render``).  Its sample streams depend on the film's crop, so a crop is only
  statistically equal to the full frame.

Variant: ``cuda_ad_mono`` where a GPU works, else ``llvm_ad_mono``, else ``scalar_rgb``
(``scalar_mono`` is not in this Mitsuba build); the choice is logged once (under the logger
``rig``), as the device it renders on and, when that is not the GPU, why.
"""

from __future__ import annotations

import logging
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from rig.core import ComponentSpec, RendererError, RigSpec, UsageError
from rig.sim import GripPose, SceneDescription, crop_window, describe_scene, part_to_axis

from ._llvm import ensure_libllvm

__all__ = [
    "VARIANTS",
    "RAY_SAMPLERS",
    "NATIVE_SAMPLERS",
    "SAMPLES_PER_BAND",
    "mitsuba_variants",
    "choose_variant",
    "announce_variant",
    "RenderSettings",
    "MitsubaRenderer",
    "NOMINAL_GRIP",
    "render_silhouettes",
]

_log = logging.getLogger(__name__)

VARIANTS = ("cuda_ad_mono", "llvm_ad_mono", "scalar_rgb")


RAY_SAMPLERS = ("multijitter", "stratified", "independent")


NATIVE_SAMPLERS = ("independent", "stratified", "multijitter", "ldsampler", "orthogonal")


SAMPLES_PER_BAND = 1 << 22  # ray samples per kernel launch (bounds memory)


_chosen: dict[str | None, tuple[str, str]] = {}  # requested -> (variant, the note on the choice)


_announced: set[str | None] = set()  # the requests whose note has been logged


def _mitsuba():
    ensure_libllvm(verbose=False)
    import mitsuba as mi  # deferred: loading Mitsuba takes a second and commands without renders skip it

    return mi


def mitsuba_variants() -> list[str]:
    """The Mitsuba variants this installation was built with (whether or not each starts here).

    Imports Mitsuba (about a second), after :func:`ensure_libllvm`.

    Returns
    -------
    list of str
        The variants' names (``cuda_ad_mono``, ``llvm_ad_mono``, ``scalar_rgb``, ...).

    Examples
    --------
    The answer depends on the installed Mitsuba; ``rig info`` prints it::

        from rig.render import mitsuba_variants

        mitsuba_variants()  # e.g. ['scalar_rgb', 'scalar_spectral', ..., 'llvm_ad_mono', ..., 'cuda_ad_mono', ...]
    """
    return list(_mitsuba().variants())


def choose_variant(requested: str | None = None, verbose: bool = True) -> str:
    """Set and return the Mitsuba variant: ``requested``, or the first of :data:`VARIANTS` that works.

    The choice is made once per process and request; its note is one line: the device it renders
    on and, for each variant before it, why not, in plain words (``Mitsuba renders on the CPU
    (llvm_ad_mono, 2 threads, libLLVM /usr/lib/.../libLLVM.so.19); not cuda_ad_mono: no usable
    CUDA GPU here``).  It is logged once, here when ``verbose``, else by a later :func:`announce_variant`.

    Raises
    ------
    rig.core.RendererError
        The requested variant (or, with none requested, every one of :data:`VARIANTS`) is not
        built or does not start here.
    """
    mi = _mitsuba()
    if requested not in _chosen:
        _chosen[requested] = _first_working(mi, requested)
    variant = _chosen[requested][0]
    mi.set_variant(variant)
    if verbose:
        announce_variant(requested)
    return variant


def announce_variant(requested: str | None = None) -> None:
    """Log the note on the variant :func:`choose_variant` chose for ``requested``, unless it was logged."""
    if requested in _chosen and requested not in _announced:
        _announced.add(requested)
        _log.info(_chosen[requested][1])


def _device(dr, variant: str) -> str:
    """Where a variant renders, in words."""
    if variant.startswith("cuda"):
        return f"the GPU ({variant}, CUDA)"
    if variant.startswith("llvm"):
        return f"the CPU ({variant}, {dr.thread_count()} threads, libLLVM {os.environ.get('DRJIT_LIBLLVM_PATH')})"
    return f"the CPU ({variant}, one ray at a time: slow)"


def _not_started(dr, variant: str, exc: Exception | None) -> str:
    """Why a variant did not start, in plain words (the backend's own first line only when no
    plainer cause is known)."""
    if exc is None:
        return "not built"
    if variant.startswith("cuda") and not dr.has_backend(dr.JitBackend.CUDA):
        return "no usable CUDA GPU here"
    if variant.startswith("llvm") and not os.environ.get("DRJIT_LIBLLVM_PATH"):
        return "needs libLLVM >= 16, and none was found"
    first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return f"did not start ({first})"


def _first_working(mi, requested: str | None) -> tuple[str, str]:
    """(the first candidate variant that starts, the note on the choice)."""
    import drjit as dr  # deferred: with mitsuba, whose variant it serves

    candidates = [requested] if requested else list(VARIANTS)
    failures = []
    for variant in candidates:
        if variant not in mi.variants():
            failures.append((variant, None))
            continue
        if variant.startswith("cuda") and not dr.has_backend(dr.JitBackend.CUDA):
            failures.append((variant, RuntimeError("no CUDA backend")))  # no GPU: not even tried
            continue
        try:
            mi.set_variant(variant)
            probe = mi.Float(1.0) + 1.0  # starts the backend: fails here without a GPU/LLVM
            dr.eval(probe)
        except Exception as exc:  # noqa: BLE001 - any backend failure means "try the next one"
            failures.append((variant, exc))
            continue
        why = "".join(f"; not {v}: {_not_started(dr, v, e)}" for v, e in failures)
        return variant, f"Mitsuba renders on {_device(dr, variant)}{why}"
    reasons = "; ".join(f"{v}: {_not_started(dr, v, e)}" for v, e in failures)
    raise RendererError(f"no usable Mitsuba variant: {reasons} (built: {', '.join(mi.variants())})")


@dataclass(frozen=True)
class RenderSettings:
    """How pixels are integrated.

    Attributes
    ----------
    spp : int
        Samples per pixel (a perfect square for the ``multijitter`` and ``stratified`` samplers).
    sampler : str
        ``multijitter``, ``stratified`` or ``independent`` (``ray`` method); any of
        :data:`NATIVE_SAMPLERS` (``native``).
    method : str
        ``ray`` (exact box filter, crop-invariant) or ``native`` (``mi.render``).
    rfilter : str
        Reconstruction filter of the ``native`` method (``box``, ``gaussian``, ...).

    Examples
    --------
    >>> from rig.render import RenderSettings
    >>> RenderSettings(spp=16).check()  # a square spp for the multi-jittered sampler: fine
    >>> RenderSettings(spp=10).check()
    Traceback (most recent call last):
    ...
    rig.core._errors.UsageError: the stratified sampler needs a square spp (4, 16, 64, ...), got 10
    >>> RenderSettings(spp=10, sampler="independent").check()  # any spp
    """

    spp: int = 64
    sampler: str = "multijitter"
    method: str = "ray"
    rfilter: str = "box"

    def check(self) -> None:
        """Refuse settings the renderer cannot use.

        Raises
        ------
        rig.core.UsageError
            An spp below 1; a sampler that is not one of :data:`RAY_SAMPLERS` (``ray``) or
            :data:`NATIVE_SAMPLERS` (``native``); a ``multijitter`` or ``stratified`` sampler
            with an spp that is not a square; a method other than ``ray`` or ``native``.
        """
        if self.spp < 1:
            raise UsageError(f"spp must be at least 1, got {self.spp}")
        if self.method == "ray":
            if self.sampler not in RAY_SAMPLERS:
                raise UsageError(f"sampler '{self.sampler}' is not one of {', '.join(RAY_SAMPLERS)}")
            if self.sampler != "independent" and math.isqrt(self.spp) ** 2 != self.spp:
                raise UsageError(f"the stratified sampler needs a square spp (4, 16, 64, ...), got {self.spp}")
        elif self.method == "native":
            if self.sampler not in NATIVE_SAMPLERS:
                raise UsageError(f"sampler '{self.sampler}' is not one of {', '.join(NATIVE_SAMPLERS)}")
        else:
            raise UsageError(f"render method '{self.method}' is not ray or native")


def _sensor_dict(scene: SceneDescription, settings: RenderSettings, window=None) -> dict:
    mi = _mitsuba()
    # Mitsuba's image u runs along its camera's -x, ours along camera +x (pipeline.camera)
    to_world = scene.camera_to_axis @ np.diag([-1.0, 1.0, 1.0, 1.0])
    width, height = scene.resolution_px
    film = {
        "type": "hdrfilm",
        "width": width,
        "height": height,
        "rfilter": {"type": settings.rfilter},
        "pixel_format": "luminance",
        "sample_border": settings.rfilter != "box",
    }
    if window is not None:
        x0, y0, w, h = window
        film.update(crop_offset_x=x0, crop_offset_y=y0, crop_width=w, crop_height=h)
    sensor = {
        "type": "perspective",
        "to_world": mi.ScalarTransform4f(to_world.tolist()),
        "fov": scene.fov_x_deg,
        "fov_axis": "x",
        "principal_point_offset_x": scene.principal_offset[0],
        "principal_point_offset_y": scene.principal_offset[1],
        "near_clip": 1.0,
        "far_clip": 1e4,
        "film": film,
        "sampler": {
            "type": settings.sampler if settings.method == "native" else "independent",
            "sample_count": settings.spp,
        },
    }
    if scene.f_number > 0:
        sensor.update(
            type="thinlens",
            aperture_radius=scene.camera.focal_length_mm / (2 * scene.f_number),
            focus_distance=scene.focus_distance_mm,
        )
    return sensor


class MitsubaRenderer:
    """One part on one rig, loaded once; :meth:`set_pose` moves it, :meth:`render` images it.

    Loading imports Mitsuba and builds the scene (about a second); a ``ray`` setting on a scalar
    variant, which has no vectorised ray API, becomes the ``native`` method with a box filter.

    Parameters
    ----------
    scene : rig.sim.SceneDescription
        The part's meshes (component frame, mm), the camera and the backlight
        (:func:`rig.sim.describe_scene`).
    settings : RenderSettings, optional
        How pixels are integrated (default 64 spp, multi-jittered, ``ray``).
    variant : str, optional
        Mitsuba variant; default :func:`choose_variant`'s automatic choice.
    verbose : bool, optional
        Log the variant chosen (logger ``rig``).

    Attributes
    ----------
    variant : str
        The Mitsuba variant in use.
    settings : RenderSettings
        The settings in use.

    Raises
    ------
    ValueError
        Settings that :meth:`RenderSettings.check` refuses, or no usable Mitsuba variant (or the
        requested one is not built or does not start).

    Examples
    --------
    Needs Mitsuba; ``rig render``, ``rig check-render`` and ``rig check-edges`` render this way::

        import math

        from rig.core import load_component, load_rig
        from rig.render import MitsubaRenderer, RenderSettings
        from rig.sim import GripPose, crop_window, describe_scene, part_to_axis

        component, rig = load_component("dp15"), load_rig("default")
        renderer = MitsubaRenderer(describe_scene(component, rig), RenderSettings(spp=16))
        renderer.set_pose(part_to_axis(GripPose(0.0, 0.0, 0.0), math.radians(45.0)))
        image = renderer.render(crop_window(component, rig), seed=0)  # (h, w) float32, background 1
    """

    def __init__(
        self,
        scene: SceneDescription,
        settings: RenderSettings = RenderSettings(),
        variant: str | None = None,
        verbose: bool = True,
    ):
        settings.check()
        self.variant = choose_variant(variant, verbose=verbose)
        if settings.method == "ray" and self.variant.startswith("scalar"):
            settings = RenderSettings(settings.spp, "multijitter", "native", "box")
        self.settings, self.description = settings, scene
        mi = self._mi = _mitsuba()
        black = {"type": "diffuse", "reflectance": {"type": "spectrum", "value": 0.0}}
        radiance = (
            {"type": "spectrum", "value": 1.0} if "mono" in self.variant else {"type": "rgb", "value": [1.0, 1.0, 1.0]}
        )
        scene_dict = {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": 1},  # only the directly seen backlight
            "sensor": _sensor_dict(scene, settings),
            "backlight": {
                "type": "rectangle",
                "to_world": mi.ScalarTransform4f(scene.backlight_to_axis.tolist()),
                "emitter": {"type": "area", "radiance": radiance},
            },
        }
        with tempfile.TemporaryDirectory(prefix="rig-meshes-") as tmp:
            for name, (vertices, faces) in scene.meshes.items():
                path = Path(tmp) / f"{name}.ply"
                trimesh.Trimesh(vertices, faces, process=False).export(path)
                scene_dict[name] = {"type": "ply", "filename": str(path), "face_normals": True, "bsdf": black}
            self.scene = mi.load_dict(scene_dict, optimize=False)
        self.params = mi.traverse(self.scene)
        # the part frame positions as loaded (float32), kept in double for the per-view transform
        self._keys = [f"{name}.vertex_positions" for name in scene.meshes]
        self._base = {k: np.array(self.params[k], dtype=np.float64).reshape(-1, 3) for k in self._keys}
        self._sensors: dict = {}

    def set_pose(self, part_to_axis_m: np.ndarray) -> None:
        """Place the part: vertices (component frame) -> frame R by the 4x4 ``part_to_axis_m``.

        Parameters
        ----------
        part_to_axis_m : ndarray, shape (4, 4)
            Homogeneous transform from the component frame to frame R, mm
            (:func:`rig.sim.part_to_axis` of the grip, the shaft angle and the runout).
        """
        rot, shift = part_to_axis_m[:3, :3], part_to_axis_m[:3, 3]
        for key in self._keys:
            moved = self._base[key] @ rot.T + shift
            self.params[key] = self._mi.Float(moved.ravel().astype(np.float32))
        self.params.update()

    def render(self, window: tuple[int, int, int, int] | None = None, seed: int = 0) -> np.ndarray:
        """Linear image (h, w) float32 of the window (x0, y0, w, h) px, default the full frame.

        Parameters
        ----------
        window : tuple of int, optional
            (x0, y0, w, h) inside the sensor, px (default: the full frame).
        seed : int, optional
            The render's seed (with the pixel, it fixes every sample of the ``ray`` method).

        Returns
        -------
        ndarray of float32, shape (h, w)
            The fraction of each pixel through which the backlight is seen: background 1, pin 0.

        Raises
        ------
        ValueError
            A window that is not inside the sensor.
        """
        width, height = self.description.resolution_px
        x0, y0, w, h = window if window is not None else (0, 0, width, height)
        if not (0 <= x0 and 0 <= y0 and w > 0 and h > 0 and x0 + w <= width and y0 + h <= height):
            raise ValueError(f"window {window} is not inside the {width}x{height} sensor")
        if self.settings.method == "native":
            return self._render_native((x0, y0, w, h), seed)
        rows = max(1, SAMPLES_PER_BAND // (w * self.settings.spp))
        bands = [self._render_band(x0, y0 + r, w, min(rows, h - r), seed) for r in range(0, h, rows)]
        return np.concatenate(bands, axis=0)

    def _render_band(self, x0: int, y0: int, w: int, h: int, seed: int) -> np.ndarray:
        mi = self._mi
        import drjit as dr  # deferred: with mitsuba, only a render needs it

        spp = self.settings.spp
        width, height = self.description.resolution_px
        idx = dr.arange(mi.UInt32, w * h * spp)
        pixel = idx // spp
        sample = idx - pixel * spp
        w_o = dr.opaque(mi.UInt32, w)  # opaque: one kernel for every window and seed
        row = pixel // w_o
        u_px = pixel - row * w_o + dr.opaque(mi.UInt32, x0)
        v_px = row + dr.opaque(mi.UInt32, y0)
        key, _ = mi.sample_tea_32(v_px * width + u_px, dr.opaque(mi.UInt32, seed & 0xFFFFFFFF))

        def uniform(dim):
            return mi.sample_tea_float32(key, sample * 4 + dim)

        if self.settings.sampler == "multijitter":
            # canonical multi-jittered pattern (a grid whose x and y projections are each stratified
            # into spp bins), turned by a per-pixel toroidal shift so that every sample is uniform
            side = math.isqrt(spp)
            col, line = mi.Float(sample % side), mi.Float(sample // side)
            du = (col + (line + uniform(0)) / side) / side + mi.sample_tea_float32(key, 0xFFFF0000)
            dv = (line + (col + uniform(1)) / side) / side + mi.sample_tea_float32(key, 0xFFFF0001)
            du, dv = du - dr.floor(du), dv - dr.floor(dv)
        elif self.settings.sampler == "stratified":
            side = math.isqrt(spp)
            du = (mi.Float(sample % side) + uniform(0)) / side
            dv = (mi.Float(sample // side) + uniform(1)) / side
        else:
            du, dv = uniform(0), uniform(1)
        position = mi.Point2f((mi.Float(u_px) + du) / width, (mi.Float(v_px) + dv) / height)
        ray, _ = self.scene.sensors()[0].sample_ray(0.0, 0.5, position, mi.Point2f(uniform(2), uniform(3)))
        si = self.scene.ray_intersect(ray)
        radiance = si.emitter(self.scene).eval(si, si.is_valid())
        # sequential per-pixel sums: deterministic, and only w*h values leave the device
        values = dr.block_sum(radiance[0], spp) * (1.0 / spp)
        return np.array(values, dtype=np.float32).reshape(h, w)

    def _render_native(self, window, seed: int) -> np.ndarray:
        mi = self._mi
        if window not in self._sensors:
            self._sensors[window] = mi.load_dict(_sensor_dict(self.description, self.settings, window))
        image = mi.render(self.scene, sensor=self._sensors[window], seed=seed & 0xFFFFFFFF, spp=self.settings.spp)
        return np.array(image, dtype=np.float32)[..., 0]


NOMINAL_GRIP = GripPose(0.0, 0.0, 0.0)


def render_silhouettes(
    component: ComponentSpec,
    rig: RigSpec,
    view_angles_deg,
    *,
    spp: int = 16,
    crop: bool = True,
    variant: str | None = None,
    seed: int = 0,
) -> list[np.ndarray]:
    """Noise-free linear renders of a part at the nominal grip, without runout.

    Parameters
    ----------
    component, rig : specs
    view_angles_deg : sequence of float
        Shaft angles, deg; the part is turned about +Y by each (docs/conventions.md, "The shaft's rotation").
    spp : int
        Samples per pixel (square numbers: 4, 16, 64, ...).
    crop : bool
        True: each image is the :func:`rig.sim.crop_window` of the part (pixel (i, j) of the crop
        is pixel (x0 + i, y0 + j) of the frame; call ``crop_window(component, rig)`` for x0, y0);
        False: the full frame.
    variant : str, optional
        Mitsuba variant (default: automatic choice).

    seed : int, optional
        The renders' seed.

    Returns
    -------
    list of ndarray
        One (h, w) float32 array per angle, background 1, pin 0.

    Raises
    ------
    ValueError
        An spp the multi-jittered sampler refuses (not a square), or no usable Mitsuba variant.

    Examples
    --------
    Needs Mitsuba (seconds); ``rig occlusion --component dp15 --json outputs/occ/dp15.json
    --check outputs/occ/dp15-check`` renders its sweep this way::

        from rig.core import load_component, load_rig
        from rig.render import render_silhouettes

        images = render_silhouettes(load_component("dp15"), load_rig("default"), [0.0, 45.0, 90.0], spp=16)
        [image.shape for image in images]  # the crop window's (h, w), each
    """
    renderer = MitsubaRenderer(describe_scene(component, rig), RenderSettings(spp=spp), variant)
    window = crop_window(component, rig) if crop else None
    images = []
    for angle in view_angles_deg:
        renderer.set_pose(part_to_axis(NOMINAL_GRIP, math.radians(angle)))
        images.append(renderer.render(window, seed))
    return images
