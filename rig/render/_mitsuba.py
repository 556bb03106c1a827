"""Rendering the backlit rig with Mitsuba 3.  The only module that imports mitsuba.

The scene (:class:`rig.sim.SceneDescription`) is loaded once per part with ``optimize=False``
(each pin keeps its own shape and name).  The ``ray`` method never moves the meshes: they stay in
the component frame, the backlight in frame R in a scene of its own, and a view's pose turns each
camera ray into the component frame (in double precision, its origin first moved along it to the
part's bounding sphere, so that float32 holds it to about 1e-6 mm); a ray sees the part when the
part's hit comes before the backlight's.  Moving the vertices instead would rebuild the scene's
whole acceleration structure every view (about 0.1 s for a DP15).  Rounding differs from that of
posed meshes: a sample within about 1e-6 mm of a silhouette (some 3e-5 px) may land on the other
side (one sample of about one pixel per view of the 4-pin regression set, of some 1100 partly
covered pixels).  The ``native`` method, which images the scene as it stands, replaces the
meshes' vertex positions through ``mi.traverse``.  Pins and body are black
(reflectance 0) in front of a uniform emitting rectangle of radiance 1, so the linear image is
the fraction of each pixel through which the backlight is seen: background 1, pin 0.

Shiny leads: a pin whose finish is ``tin`` (:attr:`rig.core.PinSpec.finish`) is a Mitsuba
``roughconductor`` (GGX microfacets of the pin's ``roughness_alpha``, tin's complex index
:data:`TIN_ETA` + i :data:`TIN_K` at :data:`TIN_WAVELENGTH_NM`).  The rays then follow up to
:data:`SHINY_REFLECTIONS` reflections (each sampled from the BSDF with the sample's own random
numbers), and a pixel's value is the backlight's radiance seen directly or in the tin, weighted by
the BSDF: near the silhouette, at grazing incidence, the tin reflects the backlight behind the part
into the camera, a bright rim inside the silhouette.  Without a tin pin nothing of this runs: the
images are those of black pins, bit for bit.

Two ways to integrate a pixel:

* ``ray`` (JIT variants, the default): the rig draws the sub-pixel positions itself, from the
  pixel's absolute index and the seed, asks the sensor for the ray (pinhole or thin lens),
  intersects the scene and averages the emitted radiance over the pixel: an exact box filter.
  Because a pixel's samples depend only on the pixel and the seed, a crop window gives the
  very same numbers as the same pixels of a full frame, and rendering is deterministic.
  Samplers: ``multijitter`` (a multi-jittered pattern, stratified in x, y and 2-D, with a
  per-pixel random toroidal shift), ``stratified`` (jittered sqrt(spp) x sqrt(spp) grid) and
  ``independent``.
  Sampling ``adaptive`` (the default) spends the full count only where a silhouette may be:
  a first pass traces :data:`FIRST_PASS_SPP` of each pixel's own samples (spread over the
  pixel), and a pixel is integrated with all ``spp`` samples when the scene's exact geometry says
  a silhouette may touch it (every contour edge of the posed meshes and the backlight's border,
  projected, widened by the thin lens's blur), when its first-pass samples differ, or when a
  neighbour's (3 x 3) differ where no projected edge explains it.  Every other pixel sees the
  backlight or the part alone: its value is its first-pass samples' common value, exactly what
  the full count gives (all radiances are 0 or 1).  A tin pin's pixels are not 0 or 1: every pixel
  of the bounding box of its projected vertices gets the full count, so adaptive and full
  sampling still give the same image.  Pixels that get the full count get the very
  samples and sums of ``full`` sampling, and the decision for a pixel depends only on the pixel,
  its neighbours and the pose, so the image stays crop-invariant and deterministic.
  :attr:`MitsubaRenderer.rays_traced` counts the rays.
  Diffraction (a scene with :attr:`rig.sim.SceneDescription.diffraction`): the pixel's value
  is the radiance convolved with the Airy PSF and integrated over the pixel, the PSF split at its
  first dark ring (:attr:`rig.sim.Diffraction.core_radius_px`).  The core is sampled by the
  rays: each sample's image-plane position is drawn from the pixel's kernel box * core instead
  of the box alone: the sample's own stratified point (du, dv) is warped by inverting the
  tabulated kernel (:meth:`rig.sim.Diffraction.sampling_tables`: x from the x-marginal's
  quantiles at du, then y from the quantiles at x at dv, each monotonic, so the strata of the
  pattern stay strata of the kernel; four gathers from tables of about 70 kB).  Adaptive
  sampling widens its edge marks by the core's radius, as it does by the thin lens's blur.  The
  tail (the rings beyond, to the truncation radius) is added deterministically
  (:meth:`rig.sim.Diffraction.apply_tail`): the window widened by the tail's reach is imaged by
  the first pass's samples (a marked pixel's mean over them, any other pixel's first sample,
  which is its value: no silhouette touches it) and that image, convolved with the tail
  integrated over a pixel, is added to the window's core image in exact integer arithmetic.
  Every pixel of it has one definition whatever the window (the outermost pixels repeat beyond
  the sensor), so a crop is still the full frame's pixels; the tail brings no Monte Carlo noise
  of its own.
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

from rig.core import ComponentSpec, RendererError, RigSpec, UsageError, raise_if_stopped
from rig.sim import GripPose, SceneDescription, crop_window, describe_scene, part_to_axis

from ._llvm import ensure_libllvm

__all__ = [
    "VARIANTS",
    "RAY_SAMPLERS",
    "NATIVE_SAMPLERS",
    "SAMPLES_PER_BAND",
    "SAMPLINGS",
    "FIRST_PASS_SPP",
    "TIN_WAVELENGTH_NM",
    "TIN_ETA",
    "TIN_K",
    "SHINY_REFLECTIONS",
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


SAMPLINGS = ("adaptive", "full")


FIRST_PASS_SPP = 2  # samples per pixel of the adaptive first pass


# Tin's complex refractive index n + i k at the HeNe line, 632.8 nm (Filmetrics' refractive-index
# database, "a typical sample of Sn"): normal-incidence reflectance 0.72; a red backlight's band
TIN_WAVELENGTH_NM = 632.8


TIN_ETA = 2.384


TIN_K = 4.727


SHINY_REFLECTIONS = 2  # reflections a ray follows off tin (pin to pin to backlight); light reflected more is dropped


EDGE_STEP_PX = 0.1  # spacing of the points along a projected contour edge that mark its pixels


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
            raise_if_stopped()  # a signal raised inside the backend's start is a stop, not a failure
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
    sampling : str
        ``adaptive`` (the full count only for pixels a silhouette may touch; ``ray`` method only)
        or ``full`` (every pixel gets ``spp`` samples).

    Examples
    --------
    >>> from rig.render import RenderSettings
    >>> RenderSettings(spp=16).check()  # a square spp for the multi-jittered sampler: fine
    >>> RenderSettings(spp=10).check()
    Traceback (most recent call last):
    ...
    rig.core._errors.UsageError: the stratified sampler needs a square spp (4, 16, 64, ...), got 10
    >>> RenderSettings(spp=10, sampler="independent").check()  # any spp
    >>> RenderSettings(method="native").check()
    Traceback (most recent call last):
    ...
    rig.core._errors.UsageError: adaptive sampling needs the ray method: use sampling full with native
    """

    spp: int = 64
    sampler: str = "multijitter"
    method: str = "ray"
    rfilter: str = "box"
    sampling: str = "adaptive"

    def check(self) -> None:
        """Refuse settings the renderer cannot use.

        Raises
        ------
        rig.core.UsageError
            An spp below 1; a sampler that is not one of :data:`RAY_SAMPLERS` (``ray``) or
            :data:`NATIVE_SAMPLERS` (``native``); a ``multijitter`` or ``stratified`` sampler
            with an spp that is not a square; a method other than ``ray`` or ``native``; a
            sampling other than :data:`SAMPLINGS`, or ``adaptive`` with ``native``.
        """
        if self.spp < 1:
            raise UsageError(f"spp must be at least 1, got {self.spp}")
        if self.sampling not in SAMPLINGS:
            raise UsageError(f"sampling '{self.sampling}' is not one of {', '.join(SAMPLINGS)}")
        if self.method == "ray":
            if self.sampler not in RAY_SAMPLERS:
                raise UsageError(f"sampler '{self.sampler}' is not one of {', '.join(RAY_SAMPLERS)}")
            if self.sampler != "independent" and math.isqrt(self.spp) ** 2 != self.spp:
                raise UsageError(f"the stratified sampler needs a square spp (4, 16, 64, ...), got {self.spp}")
        elif self.method == "native":
            if self.sampler not in NATIVE_SAMPLERS:
                raise UsageError(f"sampler '{self.sampler}' is not one of {', '.join(NATIVE_SAMPLERS)}")
            if self.sampling == "adaptive":
                raise UsageError("adaptive sampling needs the ray method: use sampling full with native")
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
        lens = _thin_lens(scene, settings, window)
        sensor.update(lens, film={**film, **lens["film"]})  # the virtual film's size and crop
        del sensor["principal_point_offset_x"], sensor["principal_point_offset_y"]
    return sensor


THIN_LENS_MAX_SUBPIXELS = 4096  # virtual film pixels per pixel: the principal point to 1/16384 px


def _aperture_radius_mm(scene: SceneDescription) -> float:
    """Aperture radius A = f / (2 N) of the thin lens focused at s_f with its sensor at the camera
    constant F: its focal length is f = F s_f / (F + s_f) (1/f = 1/F + 1/s_f), mm."""
    f_camera, s_f = scene.camera.focal_length_mm, scene.focus_distance_mm
    return f_camera * s_f / (f_camera + s_f) / (2 * scene.f_number)


def _thin_lens(scene: SceneDescription, settings: RenderSettings, window=None) -> dict:
    """The ``thinlens`` entries of :func:`_sensor_dict`: aperture, focus and a film that puts the
    principal point where the rig's camera has it.

    Mitsuba's ``thinlens`` has no principal-point offset: its optical axis meets the film's
    centre.  The sensor is therefore a crop of a larger virtual film centred on (cx, cy), with
    ``s`` virtual pixels per pixel (the least power of two that puts 2 s cx and 2 s cy on whole
    numbers, at most :data:`THIN_LENS_MAX_SUBPIXELS`); the ``ray`` method's sample positions are
    relative to the crop, so they still address the sensor's own pixels.  The focal plane and
    every ray through the aperture's centre are those of the pinhole (``rig.render`` tests it).

    ``focal_length_mm`` is the camera constant F (the lens-to-sensor distance the pinhole model
    and the calibration use); a thin lens focused at s_f with its sensor at F has the focal
    length f = F s_f / (F + s_f) (1/f = 1/F + 1/s_f), and its aperture is A = f / N.
    """
    width, height = scene.resolution_px
    cx, cy = scene.camera.principal_point_px
    s = 1
    while s < THIN_LENS_MAX_SUBPIXELS and any(abs(2 * s * c - round(2 * s * c)) > 1e-9 for c in (cx, cy)):
        s *= 2
    if s > 1 and settings.method == "native":
        raise UsageError(
            f"the native method renders a thin lens only with a principal point on the half-pixel grid "
            f"(got ({cx:g}, {cy:g}) px); use the ray method"
        )
    film, offset = [], []
    for c, n in ((cx, width), (cy, height)):
        centre2 = round(2 * s * c)  # twice the principal point, virtual px
        lo = max(0, s * n - centre2)  # the sensor's first virtual pixel
        film.append(centre2 + 2 * lo)
        offset.append(lo)
    x0, y0, w, h = window if window is not None else (0, 0, width, height)
    f_camera, s_f = scene.camera.focal_length_mm, scene.focus_distance_mm
    pitch = scene.camera.pixel_pitch_mm
    return {
        "type": "thinlens",
        "fov": math.degrees(2 * math.atan(film[0] / s * pitch / (2 * f_camera))),
        "aperture_radius": _aperture_radius_mm(scene),
        "focus_distance": s_f,
        "film": {
            "width": film[0],
            "height": film[1],
            "crop_offset_x": offset[0] + s * x0,
            "crop_offset_y": offset[1] + s * y0,
            "crop_width": s * w,
            "crop_height": s * h,
        },
    }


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
    rig.core.UsageError
        A scene with diffraction and the ``native`` method (or a scalar variant, which falls back
        to it).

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
            settings = RenderSettings(settings.spp, "multijitter", "native", "box", "full")
        self.settings, self.description = settings, scene
        self.rays_traced = 0
        mi = self._mi = _mitsuba()
        black = {"type": "diffuse", "reflectance": {"type": "spectrum", "value": 0.0}}
        radiance = (
            {"type": "spectrum", "value": 1.0} if "mono" in self.variant else {"type": "rgb", "value": [1.0, 1.0, 1.0]}
        )
        self._shiny = bool(scene.finishes)
        self._shiny_keys = [f"{name}.vertex_positions" for name in scene.finishes]
        # the ray method keeps the meshes still in the component frame and the backlight in frame
        # R, each in a scene of its own (see set_pose); native renders one scene whose meshes move
        moving = settings.method == "native"
        scene_dict = {
            "type": "scene",
            # only the directly seen backlight, or also its reflections in tin
            "integrator": {"type": "path", "max_depth": 1 + SHINY_REFLECTIONS * self._shiny},
            "sensor": _sensor_dict(scene, settings),
        }
        backlight = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f(scene.backlight_to_axis.tolist()),
            "emitter": {"type": "area", "radiance": radiance},
        }
        if moving:
            scene_dict["backlight"] = backlight
        else:
            self._backlight = mi.load_dict({"type": "scene", "backlight": backlight}, optimize=False)
        with tempfile.TemporaryDirectory(prefix="rig-meshes-") as tmp:
            for name, (vertices, faces) in scene.meshes.items():
                path = Path(tmp) / f"{name}.ply"
                trimesh.Trimesh(vertices, faces, process=False).export(path)
                bsdf = _tin(*scene.finishes[name]) if name in scene.finishes else black
                scene_dict[name] = {"type": "ply", "filename": str(path), "face_normals": True, "bsdf": bsdf}
            self.scene = mi.load_dict(scene_dict, optimize=False)
        self.params = mi.traverse(self.scene)
        # the part frame positions as loaded (float32), kept in double for the per-view transform
        self._keys = [f"{name}.vertex_positions" for name in scene.meshes]
        self._base = {k: np.array(self.params[k], dtype=np.float64).reshape(-1, 3) for k in self._keys}
        self.params.keep(self._keys if moving else [])  # an update then looks at the vertices only
        self._posed = dict(self._base)  # the positions of the posed part (float32 values)
        self._pose, self._ray_start_mm = np.eye(4), 0.0  # the component frame is frame R until set_pose
        every = np.concatenate(list(self._base.values()))
        self._centre = (every.min(axis=0) + every.max(axis=0)) / 2  # the part's bounding sphere, component frame
        self._radius = float(np.linalg.norm(every - self._centre, axis=1).max())
        self._topology = _edge_topology(
            [(self._base[k], scene.meshes[name][1]) for name, k in zip(scene.meshes, self._keys)]
        )
        self._sensors: dict = {}
        self._psf = self._psf_warp(scene)
        # how far the PSF's tail reaches, whole px
        self._tail_reach = 0 if self._psf is None else (scene.diffraction.tail_weights()[0].shape[0] - 1) // 2

    def _psf_warp(self, scene: SceneDescription):
        """The sampling tables of the pixel's core kernel box * core (:meth:`rig.sim.Diffraction.sampling_tables`)
        on the device: (x quantiles, y quantiles flat, first x node px, x node spacing px, x node
        count), or None without diffraction."""
        if scene.diffraction is None:
            return None
        if self.settings.method != "ray":
            raise UsageError("diffraction needs the ray render method (a JIT variant: cuda_ad_mono or llvm_ad_mono)")
        x_quantiles, y_quantiles, x_nodes = scene.diffraction.sampling_tables()
        mi = self._mi
        return (
            mi.Float(np.asarray(x_quantiles, np.float32)),
            mi.Float(np.asarray(y_quantiles, np.float32).ravel()),
            float(x_nodes[0]),
            float(x_nodes[1] - x_nodes[0]),
            len(x_nodes),
        )

    def _kernel_offset(self, du, dv):
        """The pixel's kernel box * PSF at the uniform point (du, dv): (x, y) px about the pixel's
        centre, x from the x-marginal's quantiles at du, y from the quantiles of the x node nearest
        x at dv (each linear between quantiles): monotonic in du, and in dv."""
        mi = self._mi
        import drjit as dr  # deferred: with mitsuba, only a render needs it

        x_quantiles, y_quantiles, first, step, count = self._psf
        q = dr.width(x_quantiles) - 1
        t = du * q
        i = dr.minimum(mi.UInt32(dr.floor(t)), q - 1)
        x = dr.lerp(dr.gather(mi.Float, x_quantiles, i), dr.gather(mi.Float, x_quantiles, i + 1), t - mi.Float(i))
        j = mi.UInt32(dr.clip(dr.round((x - first) / step), 0.0, count - 1.0))
        qc = dr.width(y_quantiles) // count - 1
        s = dv * qc
        k = dr.minimum(mi.UInt32(dr.floor(s)), qc - 1)
        row = j * (qc + 1) + k
        y = dr.lerp(dr.gather(mi.Float, y_quantiles, row), dr.gather(mi.Float, y_quantiles, row + 1), s - mi.Float(k))
        return x, y

    def set_pose(self, part_to_axis_m: np.ndarray) -> None:
        """Place the part: vertices (component frame) -> frame R by the 4x4 ``part_to_axis_m``
        (the ``ray`` method turns the rays by its inverse instead; ``native`` moves the vertices).

        Parameters
        ----------
        part_to_axis_m : ndarray, shape (4, 4)
            Homogeneous transform from the component frame to frame R, mm
            (:func:`rig.sim.part_to_axis` of the grip, the shaft angle and the runout).
        """
        rot, shift = part_to_axis_m[:3, :3], part_to_axis_m[:3, 3]
        self._pose = np.array(part_to_axis_m, float)
        for key in self._keys:
            moved = (self._base[key] @ rot.T + shift).astype(np.float32)
            self._posed[key] = moved.astype(np.float64)
            if self.settings.method == "native":  # mi.render traces the scene as it stands
                self.params[key] = type(self.params[key])(moved.ravel())  # Float on a JIT variant, ArrayXf on scalar
        if self.settings.method == "native":
            self.params.update()
            return
        # the ray method moves the rays instead (no rebuild of the scene's acceleration structure):
        # each ray starts at the distance from the optical centre where the part's bounding sphere
        # (widened by the aperture) may begin, so that its origin in the component frame lies near
        # the part and float32 rounds it to within about 1e-6 mm, as it rounds the posed vertices
        lens_mm = _aperture_radius_mm(self.description) if self.description.f_number > 0 else 0.0
        centre = rot @ self._centre + shift
        reach = np.linalg.norm(centre - self.description.camera_to_axis[:3, 3]) - self._radius - lens_mm
        self._ray_start_mm = max(0.0, float(reach) - 1.0)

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
            self.rays_traced += w * h * self.settings.spp
            return self._render_native((x0, y0, w, h), seed)
        first = first_pass_samples(self.settings)
        window = (x0, y0, w, h)
        adaptive = self.settings.sampling == "adaptive" and len(first) < self.settings.spp
        # with diffraction the tail needs the marks of the window widened by its reach
        around = window if self._psf is None else self._widened(window, self._tail_reach)
        marks = self._marks(self._widened(around, 1)) if adaptive or self._psf is not None else None
        if adaptive:
            image, first_pass = self._render_adaptive(window, seed, first, marks)
        else:
            rows = max(1, SAMPLES_PER_BAND // (w * self.settings.spp))
            bands = [self._render_band(x0, y0 + r, w, min(rows, h - r), seed) for r in range(0, h, rows)]
            image, first_pass = np.concatenate(bands, axis=0), None
        if self._psf is None:
            return image
        return self._add_tail(window, around, seed, image, first, first_pass, marks)

    def _widened(self, window, by: int) -> tuple[int, int, int, int]:
        """The window widened by ``by`` px on every side, clipped to the sensor."""
        width, height = self.description.resolution_px
        x0, y0, w, h = window
        gx0, gy0 = max(x0 - by, 0), max(y0 - by, 0)
        return gx0, gy0, min(x0 + w + by, width) - gx0, min(y0 + h + by, height) - gy0

    def _marks(self, window) -> tuple[tuple[int, int, int, int], np.ndarray]:
        """(the window, its (h, w) bool pixels that a silhouette or a tin reflection may touch)."""
        marks = self._silhouette_pixels(window)
        if self._shiny_keys:
            marks |= self._shiny_pixels(window)
        return window, marks

    def _render_adaptive(self, window, seed: int, first: np.ndarray, marks) -> tuple[np.ndarray, tuple]:
        """The window: first-pass values where it is uniform, the full count where a silhouette may be.

        ``marks`` covers the window widened by one pixel at least.  Returns (the image, (the
        first pass's grid (x0, y0, w, h), its pixels' mean, smallest and largest sample))."""
        x0, y0, w, h = window
        # the first pass covers one pixel more on every side: a pixel's decision needs its 3 x 3 neighbours
        grid = gx0, gy0, gw, gh = self._widened(window, 1)
        v_grid, u_grid = np.mgrid[gy0 : gy0 + gh, gx0 : gx0 + gw]
        reduce = ("min", "max") if self._psf is None else ("min", "max", "mean")
        traced = [a.reshape(gh, gw) for a in self._trace_pixels(u_grid.ravel(), v_grid.ravel(), first, seed, reduce)]
        low, high = traced[:2]
        mixed = low != high
        (mx0, my0, _, _), marked = marks
        edges = marked[gy0 - my0 : gy0 - my0 + gh, gx0 - mx0 : gx0 - mx0 + gw]
        # mixed pixels that no projected edge explains (a feature the geometry missed) take their
        # 3 x 3 neighbours with them
        unexplained = np.pad(mixed & ~edges, 1)
        near = edges | mixed
        for dy in range(3):
            for dx in range(3):
                near |= unexplained[dy : dy + gh, dx : dx + gw]
        inside = (slice(y0 - gy0, y0 - gy0 + h), slice(x0 - gx0, x0 - gx0 + w))
        full = near[inside]
        image = low[inside].copy()
        v_full, u_full = np.nonzero(full)
        if len(v_full):
            spp = self.settings.spp
            image[v_full, u_full] = self._trace_pixels(u_full + x0, v_full + y0, np.arange(spp), seed)[0]
        return image, (grid, traced[2] if self._psf is not None else None, low, high)

    def _add_tail(self, window, around, seed: int, image, first, first_pass, marks) -> np.ndarray:
        """The window's image with the PSF's tail (:meth:`rig.sim.Diffraction.apply_tail`) added to
        ``image``, its render with the core.

        The tail spreads, over the window widened by its reach (``around``), the first pass's
        image: each marked pixel's mean over its ``first`` samples, every other pixel's first
        sample (no silhouette touches it: any sample is its value).  One definition for every
        pixel, so the window's values are those of any other window, the full frame's too; it is
        known from the adaptive first pass (``first_pass``: its grid, mean, smallest and largest
        sample) where that ran, traced elsewhere.  Beyond the sensor the outermost pixels repeat."""
        x0, y0, w, h = window
        ax0, ay0, aw, ah = around
        (mx0, my0, _, _), marked = marks
        marked = marked[ay0 - my0 : ay0 - my0 + ah, ax0 - mx0 : ax0 - mx0 + aw]
        source = np.full((ah, aw), np.nan, np.float32)
        if first_pass is not None:
            (gx0, gy0, gw, gh), mean, low, high = first_pass
            grid = (slice(gy0 - ay0, gy0 - ay0 + gh), slice(gx0 - ax0, gx0 - ax0 + gw))
            source[grid] = np.where(marked[grid], mean, np.where(low == high, low, np.nan))
        for samples, pick in ((first, marked), (first[:1], ~marked)):
            v, u = np.nonzero(pick & np.isnan(source))
            if len(v):
                source[v, u] = self._trace_pixels(u + ax0, v + ay0, samples, seed)[0]
        reach = self._tail_reach
        source = np.pad(
            source,
            ((ay0 - (y0 - reach), y0 + h + reach - (ay0 + ah)), (ax0 - (x0 - reach), x0 + w + reach - (ax0 + aw))),
            mode="edge",
        )
        return self.description.diffraction.apply_tail(image, source)

    def _silhouette_pixels(self, window) -> np.ndarray:
        """(h, w) bool: the window's pixels that a silhouette of the posed scene may touch.

        Every contour edge of the meshes (between a face turned towards the optical centre and one
        turned away, or on an open border) and the backlight's border is projected; points every
        :data:`EDGE_STEP_PX` along it (at fractions of the whole edge, whatever the window) mark
        the pixels of the corners of a square of that side around them, which covers every pixel
        the edge crosses; a thin lens widens the marks by the largest blur radius of the edges.
        """
        x0, y0, w, h = window
        scene = self.description
        camera = scene.camera
        centre = scene.camera_to_axis[:3, 3]
        vertices = np.concatenate([self._posed[k] for k in self._keys])
        normals, offsets, pairs, always, edges = self._topology
        # a face's side towards the optical centre: n' . (v' - c) for v' = A v + s and n' ~ A^-T n
        # is n . v + n . A^-1 (s - c)
        facing = offsets + normals @ np.linalg.solve(self._pose[:3, :3], self._pose[:3, 3] - centre)
        contour = always | (facing[pairs[:, 0]] * facing[pairs[:, 1]] <= 0.0)
        corners = scene.backlight_to_axis @ np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [1, 1, 0, 1], [-1, 1, 0, 1.0]]).T
        border = corners[:3].T[[0, 1, 2, 3, 1, 2, 3, 0]].reshape(2, 4, 3).transpose(1, 0, 2)
        ends = vertices[edges[contour]]  # (E, 2, 3)
        to_camera = np.linalg.inv(scene.camera_to_axis)
        depths = [(e.reshape(-1, 3) @ to_camera[:3, :3].T + to_camera[:3, 3])[:, 2] for e in (ends, border)]
        if min(d.min() for d in depths if d.size) <= 1.0:  # behind the near plane: no projection, integrate all
            return np.ones((h, w), bool)
        # a sample sees the scene within the blur radius plus, with diffraction, the PSF core's radius
        reach_px = 0.0 if scene.diffraction is None else scene.diffraction.core_radius_px
        grow, border_grow = (int(math.ceil(self._blur_px(d).max(initial=0.0) + reach_px)) for d in depths)
        # the backlight fills the view: its border, blurred, reaching the window is not expected
        reach = border_grow + 1
        if len(_points_along(camera.project(border), (x0 - reach, y0 - reach, x0 + w + reach, y0 + h + reach))):
            return np.ones((h, w), bool)
        uv = camera.project(ends)  # (E, 2, 2) px
        points = _points_along(uv, (x0 - grow - 1, y0 - grow - 1, x0 + w + grow + 1, y0 + h + grow + 1))
        # the points lie in that box to within a step: marked on a frame 3 px wider, then cut to size
        pad = 3
        wide = np.zeros((h + 2 * grow + 2 * pad, w + 2 * grow + 2 * pad), bool)
        cols = [np.floor(points[:, 0] + du * EDGE_STEP_PX).astype(np.int64) - (x0 - grow - pad) for du in (-0.5, 0.5)]
        rows = [np.floor(points[:, 1] + dv * EDGE_STEP_PX).astype(np.int64) - (y0 - grow - pad) for dv in (-0.5, 0.5)]
        for row in rows:
            for col in cols:
                wide.flat[row * wide.shape[1] + col] = True
        marks = wide[pad:-pad, pad:-pad]
        if grow == 0:
            return marks
        # the square dilation, separably: along the rows, then along the columns
        rows = np.zeros((h + 2 * grow, w), bool)
        for dx in range(2 * grow + 1):
            rows |= marks[:, dx : dx + w]
        out = np.zeros((h, w), bool)
        for dy in range(2 * grow + 1):
            out |= rows[dy : dy + h]
        return out

    def _shiny_pixels(self, window) -> np.ndarray:
        """(h, w) bool: the window's pixels inside the bounding box of a tin mesh's projected
        vertices (widened by one pixel and by a thin lens's largest blur): where the tin may show
        a reflection, whose value is neither 0 nor 1."""
        x0, y0, w, h = window
        scene = self.description
        to_camera = np.linalg.inv(scene.camera_to_axis)
        out = np.zeros((h, w), bool)
        for key in self._shiny_keys:
            vertices = self._posed[key]
            depth = (vertices @ to_camera[:3, :3].T + to_camera[:3, 3])[:, 2]
            if depth.min() <= 1.0:  # behind the near plane: no projection, integrate all
                return np.ones((h, w), bool)
            grow = 1 + int(math.ceil(self._blur_px(depth).max()))
            uv = scene.camera.project(vertices)
            (u0, v0), (u1, v1) = np.floor(uv.min(axis=0)).astype(int) - grow, np.ceil(uv.max(axis=0)).astype(int) + grow
            out[max(v0 - y0, 0) : max(v1 - y0, 0), max(u0 - x0, 0) : max(u1 - x0, 0)] = True
        return out

    def _blur_px(self, depth_mm: np.ndarray) -> np.ndarray:
        """Radius of the thin lens's blur disc of points at camera depths ``depth_mm``, px: a point
        at depth z is seen by the image positions within F A |1/z - 1/d| of its pinhole image
        (camera constant F, aperture radius A, focus distance d); 0 for a pinhole."""
        scene = self.description
        if scene.f_number <= 0:
            return np.zeros_like(depth_mm)
        camera = scene.camera
        focal_px = camera.focal_length_mm / camera.pixel_pitch_mm
        return focal_px * _aperture_radius_mm(scene) * np.abs(1 / depth_mm - 1 / scene.focus_distance_mm)

    def _trace_pixels(self, u_px, v_px, samples, seed: int, reduce=("mean",)) -> tuple[np.ndarray, ...]:
        """Trace the given samples (indices into the pixel's pattern) of pixels (u_px, v_px) (n,):
        per name in ``reduce`` one (n,) float32 array: ``mean`` each pixel's mean over them (summed
        as :meth:`_render_band` sums), ``min`` and ``max`` their smallest and largest."""
        mi = self._mi
        import drjit as dr  # deferred: with mitsuba, only a render needs it

        count = len(samples)
        table = mi.UInt32(np.asarray(samples, np.uint32))
        chunk = max(1, SAMPLES_PER_BAND // count)
        out = []
        for start in range(0, len(u_px), chunk):
            us = mi.UInt32(np.asarray(u_px[start : start + chunk], np.uint32))
            vs = mi.UInt32(np.asarray(v_px[start : start + chunk], np.uint32))
            idx = dr.arange(mi.UInt32, len(us) * count)
            pixel = idx // count
            slot = idx - pixel * count
            radiance = self._radiance(
                dr.gather(mi.UInt32, us, pixel),
                dr.gather(mi.UInt32, vs, pixel),
                dr.gather(mi.UInt32, table, slot),
                seed,
            )
            self.rays_traced += len(us) * count
            if len(reduce) > 1:
                dr.eval(radiance)  # traced once for all the reductions
            parts = [
                dr.block_sum(radiance, count) * (1.0 / count)
                if name == "mean"
                else dr.block_reduce(dr.ReduceOp.Min if name == "min" else dr.ReduceOp.Max, radiance, count)
                for name in reduce
            ]
            out.append([np.array(part, dtype=np.float32) for part in parts])
        return tuple(np.concatenate(column) for column in zip(*out))

    def _render_band(self, x0: int, y0: int, w: int, h: int, seed: int) -> np.ndarray:
        mi = self._mi
        import drjit as dr  # deferred: with mitsuba, only a render needs it

        spp = self.settings.spp
        idx = dr.arange(mi.UInt32, w * h * spp)
        pixel = idx // spp
        sample = idx - pixel * spp
        w_o = dr.opaque(mi.UInt32, w)  # opaque: one kernel for every window and seed
        row = pixel // w_o
        u_px = pixel - row * w_o + dr.opaque(mi.UInt32, x0)
        v_px = row + dr.opaque(mi.UInt32, y0)
        radiance = self._radiance(u_px, v_px, sample, seed)
        self.rays_traced += w * h * spp
        # sequential per-pixel sums: deterministic, and only w*h values leave the device
        values = dr.block_sum(radiance, spp) * (1.0 / spp)
        return np.array(values, dtype=np.float32).reshape(h, w)

    def _radiance(self, u_px, v_px, sample, seed: int):
        """The backlight's radiance along the ray of each sample (index ``sample`` of pixel (u_px, v_px))."""
        mi = self._mi
        import drjit as dr  # deferred: with mitsuba, only a render needs it

        spp = self.settings.spp
        width, height = self.description.resolution_px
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
        if self._psf is not None:  # the sample's point in the pixel's kernel box * PSF, about the pixel's centre
            x, y = self._kernel_offset(du, dv)
            du, dv = 0.5 + x, 0.5 + y
        position = mi.Point2f((mi.Float(u_px) + du) / width, (mi.Float(v_px) + dv) / height)
        ray, _ = self.scene.sensors()[0].sample_ray(0.0, 0.5, position, mi.Point2f(uniform(2), uniform(3)))
        si, on_part, radiance = self._nearest(*self._to_part(ray), ray, True)
        if self._shiny:
            radiance += self._reflected(si, on_part, key, sample)
        return radiance

    def _to_part(self, ray):
        """A ray of frame R in the component frame of the posed part (double precision, then
        float32), its origin moved ``_ray_start_mm`` along it: (that ray, the distance moved, mm)."""
        mi = self._mi
        import drjit as dr  # deferred: with mitsuba, only a render needs it

        # opaque: the pose changes every view, the kernel stays the same
        start = dr.opaque(mi.Float64, self._ray_start_mm)
        inverse = [[dr.opaque(mi.Float64, x) for x in row] for row in np.linalg.inv(self._pose)[:3]]
        point = [mi.Float64(ray.o[i]) + start * mi.Float64(ray.d[i]) for i in range(3)]
        direction = [mi.Float64(ray.d[i]) for i in range(3)]

        def turn(v, last):
            return [sum((inverse[i][j] * v[j] for j in range(3)), inverse[i][3] if last else 0.0) for i in range(3)]

        origin = mi.Point3f(*(mi.Float(c) for c in turn(point, True)))
        start = mi.Float(start)
        return mi.Ray3f(origin, mi.Vector3f(*(mi.Float(c) for c in turn(direction, False))), ray.maxt - start), start

    def _nearest(self, part_ray, start_mm, axis_ray, active):
        """The first thing a ray meets, given in the component frame (``part_ray``, whose origin lies
        ``start_mm`` along it) and in frame R (``axis_ray``): (its hit on the part (component frame),
        whether the part comes first, the backlight's radiance where the backlight does); black pins
        need only where the part is hit, tin pins the whole surface interaction."""
        intersect = self.scene.ray_intersect if self._shiny else self.scene.ray_intersect_preliminary
        si = intersect(part_ray, active)
        light = self._backlight.ray_intersect(axis_ray, active)
        on_part = si.is_valid() & (~light.is_valid() | (si.t + start_mm < light.t))
        return si, on_part, light.emitter(self._backlight).eval(light, light.is_valid() & ~on_part)[0]

    def _reflected(self, si, on_part, key, sample):
        """The backlight's radiance seen in up to :data:`SHINY_REFLECTIONS` reflections from the
        first hits ``si`` (component frame; where ``on_part``), each reflection sampled from the BSDF
        (weight: BSDF x cosine / pdf) with random numbers of their own (indices from 2^31 up, apart
        from the pixel position's)."""
        mi = self._mi
        import drjit as dr  # deferred: with mitsuba, only a render needs it

        ctx = mi.BSDFContext()
        to_axis = mi.Transform4f(dr.opaque(mi.Matrix4f, self._pose.tolist()))  # opaque: one kernel for every pose
        active = mi.Bool(on_part)
        throughput = mi.Float(1.0)
        radiance = mi.Float(0.0)
        for bounce in range(SHINY_REFLECTIONS):

            def uniform(dim, bounce=bounce):
                return mi.sample_tea_float32(key, (sample * SHINY_REFLECTIONS + bounce) * 3 + dim + 0x80000000)

            bs, weight = si.bsdf().sample(ctx, si, uniform(0), mi.Point2f(uniform(1), uniform(2)), active)
            throughput = dr.select(active, throughput * weight[0], 0.0)
            active &= throughput > 0.0
            ray = si.spawn_ray(si.to_world(bs.wo))
            si, on_part, light = self._nearest(ray, 0.0, to_axis @ ray, active)
            radiance += throughput * light
            active &= on_part
        return radiance

    def _render_native(self, window, seed: int) -> np.ndarray:
        mi = self._mi
        if window not in self._sensors:
            self._sensors[window] = mi.load_dict(_sensor_dict(self.description, self.settings, window))
        image = mi.render(self.scene, sensor=self._sensors[window], seed=seed & 0xFFFFFFFF, spp=self.settings.spp)
        return np.array(image, dtype=np.float32)[..., 0]


def _tin(finish: str, roughness_alpha: float) -> dict:
    """The Mitsuba BSDF of a pin's finish: tin, a GGX rough conductor of the given alpha."""
    if finish != "tin":
        raise RendererError(f"no BSDF for the pin finish '{finish}'")
    return {"type": "roughconductor", "distribution": "ggx", "alpha": roughness_alpha, "eta": TIN_ETA, "k": TIN_K}


def first_pass_samples(settings: RenderSettings) -> np.ndarray:
    """Indices of the samples of each pixel that the adaptive first pass traces.

    For the square patterns (``multijitter``, ``stratified``) the cells at a quarter and at three
    quarters of the grid on its diagonal, near the centres of two opposite quadrants of the pixel
    (the pattern's per-pixel shift moves both alike); for ``independent`` the first
    :data:`FIRST_PASS_SPP`.

    Parameters
    ----------
    settings : RenderSettings

    Returns
    -------
    ndarray of int
        Sample indices in [0, spp) (all of them when spp is :data:`FIRST_PASS_SPP` or less).

    Examples
    --------
    >>> from rig.render import RenderSettings
    >>> from rig.render._mitsuba import first_pass_samples
    >>> first_pass_samples(RenderSettings(spp=64)).tolist()  # cells (2, 2) and (6, 6) of 8 x 8
    [18, 54]
    >>> first_pass_samples(RenderSettings(spp=4)).tolist()  # cells (0, 0) and (1, 1) of 2 x 2
    [0, 3]
    """
    spp = settings.spp
    if spp <= FIRST_PASS_SPP:
        return np.arange(spp)
    if settings.sampler == "independent":
        return np.arange(FIRST_PASS_SPP)
    side = math.isqrt(spp)
    cells = (side // 4, (3 * side) // 4)
    return np.array([cell * side + cell for cell in cells])


def _edge_topology(meshes) -> tuple[np.ndarray, ...]:
    """What finds a mesh's contour edges, for meshes [(vertices (V, 3), faces (F, 3)), ...] stacked
    into one vertex array: (face normals (F, 3), their offsets n . v0 (F,), the two faces of each
    edge (E, 2), whether an edge is always a contour (E,), its two vertices (E, 2)).

    A face's normal is n = (v1 - v0) x (v2 - v0); it faces the optical centre c when n . (v0 - c)
    is negative.  An edge with one face (an open border), or any edge of a mesh whose faces are
    not wound consistently (whose facing says nothing), is always a contour."""
    normals, offsets, pairs, always, ends, offset, face_offset = [], [], [], [], [], 0, 0
    for vertices, mesh_faces in meshes:
        mesh = trimesh.Trimesh(vertices, mesh_faces, process=False)
        unique, inverse, counts = np.unique(mesh.edges_sorted, axis=0, return_inverse=True, return_counts=True)
        owner = np.repeat(np.arange(len(mesh_faces)), 3)[np.argsort(inverse.ravel(), kind="stable")]
        starts = np.cumsum(counts) - counts  # each edge's faces, in the owners sorted by edge
        first = owner[starts]
        second = np.where(counts == 2, owner[np.minimum(starts + 1, len(owner) - 1)], first)
        corner = vertices[mesh_faces]
        normal = np.cross(corner[:, 1] - corner[:, 0], corner[:, 2] - corner[:, 0])
        normals.append(normal)
        offsets.append(np.einsum("ij,ij->i", normal, corner[:, 0]))
        pairs.append(np.stack((first, second), axis=1) + face_offset)
        always.append((counts != 2) | (not mesh.is_winding_consistent))
        ends.append(unique + offset)
        offset += len(vertices)
        face_offset += len(mesh_faces)
    return tuple(np.concatenate(a) for a in (normals, offsets, pairs, always, ends))


def _points_along(uv: np.ndarray, box) -> np.ndarray:
    """(P, 2) points every :data:`EDGE_STEP_PX` or less along segments uv (E, 2, 2) px, at fractions
    k / n of each whole segment (n = its length over the step), only those near ``box`` (x0, y0, x1,
    y1) px: the same points for every window."""
    # segments whose bounding box misses the box have no points there
    near = (np.minimum(uv[:, 0, 0], uv[:, 1, 0]) <= box[2]) & (np.maximum(uv[:, 0, 0], uv[:, 1, 0]) >= box[0])
    near &= (np.minimum(uv[:, 0, 1], uv[:, 1, 1]) <= box[3]) & (np.maximum(uv[:, 0, 1], uv[:, 1, 1]) >= box[1])
    uv = uv[near]
    a, b = uv[:, 0], uv[:, 1]
    n = np.maximum(1, np.ceil(np.hypot(*(b - a).T) / EDGE_STEP_PX)).astype(np.int64)
    # the part of each segment inside the box (Liang-Barsky), as fractions of the segment
    lo, hi = np.zeros(len(uv)), np.ones(len(uv))
    d = b - a
    for axis, (low, high) in enumerate(((box[0], box[2]), (box[1], box[3]))):
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = (low - a[:, axis]) / d[:, axis], (high - a[:, axis]) / d[:, axis]
        flat = d[:, axis] == 0
        inside = (low <= a[:, axis]) & (a[:, axis] <= high)
        lo = np.where(flat, np.where(inside, lo, 1.0), np.maximum(lo, np.minimum(t0, t1)))
        hi = np.where(flat, np.where(inside, hi, 0.0), np.minimum(hi, np.maximum(t0, t1)))
    k0 = np.floor(lo * n).astype(np.int64)
    counts = np.where(hi >= lo, np.ceil(hi * n).astype(np.int64) - k0 + 1, 0)
    which = np.repeat(np.arange(len(uv)), counts)
    k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + k0[which]
    t = (k / n[which])[:, None]
    return a[which] + t * d[which]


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
