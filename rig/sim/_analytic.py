"""Analytic mode: the paper's Monte-Carlo study with closed-form projection (no rendering).

A :class:`Scenario` is a component on a rig with the study's overrides; :func:`simulate_trial`
draws one trial (grip pose, true view angles, runout, :func:`rig.sim.draw_trial`) and projects the
true tips with the rig's camera, adding the paper's image errors (:func:`image_errors`);
:func:`rig.harness.run_cell` repeats that over many trials and runs an estimator on each.
Bent pins move the tips the trial projects (:attr:`rig.sim.TrialDraw.tips_mm`); the drawn
diameters and sections change no tip, so analytic mode sees them only through the tips.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from pipeline.camera import undistort_points
from pipeline.pose import AnglePrior
from rig.core import ComponentSpec, RigSpec, UsageError, check_fits

from ._camera import Camera, rig_calibration
from ._motion import GripPose, angle_error_prior, points_at_views
from ._sensor import distort_points
from ._trial import draw_trial

__all__ = ["Scenario", "AnalyticTrial", "image_errors", "simulate_trial"]


@dataclass(frozen=True)
class Scenario:
    """A component on a rig, with the Monte-Carlo study's overrides applied.

    Build it with :meth:`from_specs`, which checks the part fits the image and fills in the rig's
    own values for what the study does not override.

    Parameters
    ----------
    component : ComponentSpec
        The part.
    rig : RigSpec
        The rig.
    commanded_deg : tuple of float
        (K,) commanded shaft angles, deg.
    angle_error_deg : float
        Shaft angle error amplitude A, deg (the rig's ``[shaft]`` model with this amplitude).
    noise_um : float
        Image noise amplitude at the sensor, µm.
    quantisation_px : float
        Edge-localisation resolution, px.

    Attributes
    ----------
    commanded_rad : (K,) ndarray
        The commanded angles, rad.
    camera : Camera
        The rig's true camera (:meth:`rig.sim.Camera.from_spec`).

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import Scenario
    >>> s = Scenario.from_specs(load_component("table1-2pin"), load_rig("default"), views=4, noise_um=0.0)
    >>> s.commanded_deg, s.angle_error_deg, s.noise_um, s.quantisation_px
    ((0.0, 90.0, 180.0, 270.0), 0.5, 0.0, 0.2)
    >>> round(s.image_sigma_px(), 4)  # quantisation only: 0.2 px x N(0, 1/3)
    0.0667
    """

    component: ComponentSpec
    rig: RigSpec
    commanded_deg: tuple[float, ...]
    angle_error_deg: float
    noise_um: float
    quantisation_px: float

    @classmethod
    def from_specs(
        cls,
        component: ComponentSpec,
        rig: RigSpec,
        *,
        angle_error_deg: float | None = None,
        views: int | None = None,
        noise_um: float | None = None,
        quantisation_px: float | None = None,
    ) -> Scenario:
        """The study's scenario: ``None`` keeps the rig's own value.

        Parameters
        ----------
        component, rig : ComponentSpec, RigSpec
            The part and the rig.
        angle_error_deg : float, optional
            Shaft angle error amplitude A, deg (default the rig's ``shaft.amplitude_deg``).
        views : int, optional
            K views evenly spaced over a turn, 360 k / K deg (default the rig's
            ``shooting.angles_deg``).
        noise_um : float, optional
            Image noise amplitude, µm (default the rig's ``image.noise_um``).
        quantisation_px : float, optional
            Edge resolution, px (default the rig's ``image.quantisation_px``).

        Returns
        -------
        Scenario

        Raises
        ------
        SpecError
            A pin leaves the image at some shaft angle (:func:`rig.core.check_fits`).
        UsageError
            Fewer than 2 views, or a negative (or NaN) angle error, noise or resolution.

        Examples
        --------
        >>> from rig.core import UsageError, load_component, load_rig
        >>> from rig.sim import Scenario
        >>> part, rig = load_component("table1-2pin"), load_rig("default")
        >>> len(Scenario.from_specs(part, rig).commanded_deg)  # the rig's 8 angles
        8
        >>> try:
        ...     Scenario.from_specs(part, rig, views=1)
        ... except UsageError as exc:
        ...     print(exc)
        views must be at least 2, got 1
        """
        check_fits(component, rig)
        if views is not None and views < 2:
            raise UsageError(f"views must be at least 2, got {views}")
        commanded = tuple(rig.shooting.angles_deg) if views is None else tuple(360.0 * k / views for k in range(views))
        for name, value in (("angle error", angle_error_deg), ("noise", noise_um), ("resolution", quantisation_px)):
            if value is not None and not value >= 0:
                raise UsageError(f"{name} must be >= 0, got {value}")
        return cls(
            component,
            rig,
            commanded,
            rig.shaft.amplitude_deg if angle_error_deg is None else angle_error_deg,
            rig.image.noise_um if noise_um is None else noise_um,
            rig.image.quantisation_px if quantisation_px is None else quantisation_px,
        )

    @property
    def commanded_rad(self) -> np.ndarray:
        """(K,) commanded shaft angles, rad."""
        return np.deg2rad(np.asarray(self.commanded_deg))

    @property
    def camera(self) -> Camera:
        """The rig's true camera."""
        return Camera.from_spec(self.rig)

    def image_sigma_px(self) -> float:
        """Standard deviation of one image coordinate from image noise and quantisation, px
        (the model of :func:`image_errors`)."""
        pitch_um = self.camera.pixel_pitch_mm * 1e3
        q = self.quantisation_px
        q_var = (q / 3) ** 2 if self.rig.image.model == "paper" else q**2 / 12
        return float(np.sqrt(max((self.noise_um / 3 / pitch_um) ** 2 + q_var, 1e-12)))

    def runout_sigma_mm(self) -> float:
        """Per-coordinate standard deviation of the runout: a shift U[0, A] in a uniform direction
        has E[d^2] = A^2 / 3, split equally between x and z (:func:`rig.sim.draw_runout`)."""
        return self.rig.runout.amplitude_um * 1e-3 / np.sqrt(6)

    def observation_sigma_px(self) -> float:
        """Standard deviation of one image coordinate from image errors and runout taken as
        independent noise, px."""
        cam = self.camera
        runout_px = self.runout_sigma_mm() * cam.focal_length_mm / cam.pixel_pitch_mm / cam.distance_to_axis_mm
        return float(np.hypot(self.image_sigma_px(), runout_px))

    def angle_prior(self, obs_sigma_px: float | None = None) -> AnglePrior:
        """The MAP prior from the rig's angle-error model, weighed against ``obs_sigma_px``
        (default :meth:`observation_sigma_px`)."""
        mean, sigma = angle_error_prior(self.rig.shaft, self.commanded_rad, self.angle_error_deg)
        floor = np.deg2rad(1e-4)  # a zero-width prior would pin the angle exactly
        return AnglePrior(
            mean, np.maximum(sigma, floor), self.observation_sigma_px() if obs_sigma_px is None else obs_sigma_px
        )


@dataclass(frozen=True)
class AnalyticTrial:
    """One simulated trial: what the pipeline sees and what it must not."""

    commanded_rad: np.ndarray  # (K,) what the machine commanded
    observations_uv: np.ndarray  # (K, N, 2) tip image coordinates with image errors, px
    true_view_angles_rad: np.ndarray  # (K,) true shaft angle of each view from the first
    runout_mm: np.ndarray  # (K, 2)
    grip: GripPose
    tips_mm: np.ndarray  # (N, 3) true tips in frame R at the first view's pose
    exact_uv: np.ndarray = field(repr=False, default=None)  # (K, N, 2) before image errors


def image_errors(scenario: Scenario, exact_uv: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Observed coordinates: the paper's image noise and edge quantisation added to exact ones.

    ``paper``: noise amplitude x N(0, 1/3) (converted to px) plus resolution x N(0, 1/3), both per
    coordinate (paper 000, Table 1); ``round``: the noise, then rounding to the resolution grid.
    The model is the rig's ``image.model``; the amplitudes are the scenario's.

    Parameters
    ----------
    scenario : Scenario
        Gives ``noise_um`` (µm at the sensor, converted with the pixel pitch), ``quantisation_px``
        and the model.
    exact_uv : (..., 2) ndarray
        Exact image coordinates (u, v), px.
    rng : numpy.random.Generator
        Draws the noise (the trial's generator, after :func:`draw_trial`'s draws).

    Returns
    -------
    (..., 2) ndarray
        The observed coordinates, px.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import Scenario, image_errors
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> exact = np.array([[[640.0, 480.0], [700.0, 600.0]]])
    >>> quiet = Scenario.from_specs(part, rig, noise_um=0.0, quantisation_px=0.0)
    >>> np.array_equal(image_errors(quiet, exact, np.random.default_rng(0)), exact)
    True
    >>> observed = image_errors(Scenario.from_specs(part, rig), exact, np.random.default_rng(0))
    >>> observed.shape, bool(np.abs(observed - exact).max() < 1.0)
    ((1, 2, 2), True)
    """
    pitch_um = scenario.camera.pixel_pitch_mm * 1e3
    noisy = exact_uv + scenario.noise_um / pitch_um * rng.normal(0.0, 1.0 / 3.0, exact_uv.shape)
    q = scenario.quantisation_px
    if scenario.rig.image.model == "paper":
        return noisy + q * rng.normal(0.0, 1.0 / 3.0, exact_uv.shape)
    return np.round(noisy / q) * q if q > 0 else noisy


def simulate_trial(scenario: Scenario, rng: np.random.Generator) -> AnalyticTrial:
    """Draw one trial of the analytic model and observe it.

    The mechanical draws come first (:func:`draw_trial`: grip, angle errors, runout), then the
    true tips are projected at each view's true angle and runout and the image errors
    (:func:`image_errors`) are drawn from the same generator.  A lens calibrated other than the
    true one (``sensor.calibrated_distortion``) moves the points the pipeline sees: the true lens
    images them and the pipeline undistorts them with its calibration
    (:func:`pipeline.camera.undistort_points`); a calibrated lens equal to the true one undoes it.

    Parameters
    ----------
    scenario : Scenario
    rng : numpy.random.Generator
        The trial's generator, :func:`trial_rng` (seed, trial).

    Returns
    -------
    AnalyticTrial
        ``commanded_rad`` (K,), ``observations_uv`` (K, N, 2) px with image errors,
        ``true_view_angles_rad`` (K,) from the first view, ``runout_mm`` (K, 2), ``grip``,
        ``tips_mm`` (N, 3) in frame R at the first view's true pose, and ``exact_uv``
        (K, N, 2) px before image errors.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.sim import Scenario, draw_trial, simulate_trial, trial_rng
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> s = Scenario.from_specs(part, rig, views=4)
    >>> trial = simulate_trial(s, trial_rng(0, 0))
    >>> trial.observations_uv.shape, float(trial.true_view_angles_rad[0])
    ((4, 2, 2), 0.0)
    >>> np.array_equal(trial.tips_mm, draw_trial(part, rig, s.commanded_rad, trial_rng(0, 0)).tips_mm)
    True
    """
    d = draw_trial(scenario.component, scenario.rig, scenario.commanded_rad, rng, scenario.angle_error_deg)
    tips, true_angles = d.tips_mm, d.true_angles_rad
    exact = scenario.camera.project(points_at_views(tips, true_angles, d.runout_mm))
    sensor, seen = scenario.rig.sensor, exact
    if sensor.calibrated_distortion != sensor.distortion:
        calibrated = replace(rig_calibration(scenario.rig), distortion=sensor.calibrated_distortion)
        seen = undistort_points(calibrated, distort_points(scenario.camera, sensor.distortion, exact))
    observed = image_errors(scenario, seen, rng)
    return AnalyticTrial(d.commanded_rad, observed, true_angles, d.runout_mm, d.grip, tips, exact)
