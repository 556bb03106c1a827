"""truth.json of a dataset: everything the pipeline must not see, for every trial and view (docs/dataset-format.md)."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from rig.core import ComponentSpec, RigSpec
from rig.sim import Camera, distort_points, draw_trial, has_distortion, trial_rng, view_truth

from ._format import SCHEMA_VERSION

__all__ = ["truth_payload"]


def truth_payload(component: ComponentSpec, rig: RigSpec, commanded_rad: np.ndarray, seed: int, trials: int) -> dict:
    """Everything the pipeline must not see, for every trial and view."""
    camera = Camera.from_spec(rig)
    distorted = has_distortion(rig.sensor)
    out = []
    for t in range(trials):
        d = draw_trial(component, rig, commanded_rad, trial_rng(seed, t))
        views = []
        for k, (angle, runout) in enumerate(zip(d.shaft_angles_rad, d.runout_mm)):
            pins = view_truth(camera, component, d.grip, rig.grip.tip_y_mm, angle, runout)
            if distorted:  # the image shows the distorted points; the ideal ones stay beside them
                for pin in pins:
                    for key in ("tip_center_uv", "tip_bottom_uv", "edges_L_uv"):
                        pin[f"{key}_distorted"] = distort_points(camera, rig.sensor.distortion, pin[key])
            views.append(
                {
                    "view": k,
                    "true_angle_rad": float(d.true_angles_rad[k]),
                    "shaft_angle_rad": float(angle),
                    "runout_mm": runout,
                    "pins": pins,
                }
            )
        out.append(
            {
                "trial": t,
                "grip": asdict(d.grip),
                "true_angles_rad": d.true_angles_rad,
                "shaft_angles_rad": d.shaft_angles_rad,
                "runout_mm": d.runout_mm,
                "tips_mm": d.tips_mm,
                "axes": np.tile([0.0, 1.0, 0.0], (len(component.pins), 1)),
                "views": views,
            }
        )
    return {
        "schema_version": SCHEMA_VERSION,
        "frame": "R at the first view's true pose, mm",
        "pins": [p.name for p in component.pins],
        "trials": out,
    }
