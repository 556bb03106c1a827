"""Analytic mode: the paper's Monte-Carlo study with closed-form projection (no rendering).

A :class:`Scenario` is a component on a rig with the study's overrides; :func:`simulate_trial`
draws one trial (grip pose, true view angles, runout, :func:`rig.sim.draw_trial`) and projects the
true tips with the rig's camera, adding the paper's image errors (:func:`image_errors`);
:func:`rig.harness.run_cell` repeats that over many trials and runs an estimator on each.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.pose import AnglePrior
from rig.core import ComponentSpec, RigSpec, UsageError, check_fits

from ._camera import Camera
from ._motion import GripPose, angle_error_prior, points_at_views
from ._trial import draw_trial

__all__ = ["Scenario", "AnalyticTrial", "image_errors", "simulate_trial"]


@dataclass(frozen=True)
class Scenario:
    """A component on a rig, with the Monte-Carlo study's overrides applied."""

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

        Raises
        ------
        UsageError : fewer than 2 views, or a negative angle error, noise or resolution.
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
        return np.deg2rad(np.asarray(self.commanded_deg))

    @property
    def camera(self) -> Camera:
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
    """
    pitch_um = scenario.camera.pixel_pitch_mm * 1e3
    noisy = exact_uv + scenario.noise_um / pitch_um * rng.normal(0.0, 1.0 / 3.0, exact_uv.shape)
    q = scenario.quantisation_px
    if scenario.rig.image.model == "paper":
        return noisy + q * rng.normal(0.0, 1.0 / 3.0, exact_uv.shape)
    return np.round(noisy / q) * q if q > 0 else noisy


def simulate_trial(scenario: Scenario, rng: np.random.Generator) -> AnalyticTrial:
    """Draw one trial of the analytic model and observe it."""
    d = draw_trial(scenario.component, scenario.rig, scenario.commanded_rad, rng, scenario.angle_error_deg)
    tips, true_angles = d.tips_mm, d.true_angles_rad
    exact = scenario.camera.project(points_at_views(tips, true_angles, d.runout_mm))
    observed = image_errors(scenario, exact, rng)
    return AnalyticTrial(d.commanded_rad, observed, true_angles, d.runout_mm, d.grip, tips, exact)
