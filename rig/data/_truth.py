"""truth.json of a dataset: everything the pipeline must not see, for every trial and view (docs/dataset-format.md)."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from rig.core import ComponentSpec, RigSpec
from rig.sim import Camera, distort_points, draw_trial, has_distortion, trial_rng, views_truth

from ._format import SCHEMA_VERSION

__all__ = ["truth_payload"]


def truth_payload(component: ComponentSpec, rig: RigSpec, commanded_rad: np.ndarray, seed: int, trials: int) -> dict:
    """Everything the pipeline must not see, for every trial and view.

    Trial t draws its grip, angle errors and runout from ``trial_rng(seed, t)`` through
    :func:`rig.sim.draw_trial` (so it is analytic mode's trial t of the same seed), and each view's
    image truth is :func:`rig.sim.view_truth` at the view's absolute true shaft angle and runout
    (all of a trial's views at once, :func:`rig.sim.views_truth`).
    With lens distortion, ``*_distorted`` copies of the image points are added beside the ideal
    ones.  The format is docs/dataset-format.md.

    Parameters
    ----------
    component : ComponentSpec
    rig : RigSpec
        Its camera, sensor distortion and motion models.
    commanded_rad : (K,) array_like
        Commanded shaft angles, rad.
    seed : int
        The run's seed.
    trials : int
        Number of trials.

    Returns
    -------
    dict
        ``schema_version``, ``frame``, ``pins`` (names) and ``trials``: per trial ``trial``,
        ``grip``, ``true_angles_rad`` (K,), ``shaft_angles_rad`` (K,), ``runout_mm`` (K, 2),
        ``tips_mm`` (N, 3) in frame R at the first view's true pose, ``axes`` (N, 3) and ``views``
        (per view its angles, runout and per-pin image truth); a part whose pins deviate adds
        ``plane_a_crossings_mm`` (N, 3) and ``pin_draws`` (per pin its tilt, azimuth, diameter and
        ellipse).  Holds numpy arrays: write it
        with :func:`rig.core.write_json_atomic`, compare it after :func:`rig.core.round_trip`.

    Examples
    --------
    >>> import numpy as np
    >>> from rig.core import load_component, load_rig
    >>> from rig.data import truth_payload
    >>> from rig.sim import draw_trial, trial_rng
    >>> part, rig, commanded = load_component("table1-2pin"), load_rig("default"), np.deg2rad([0.0, 90.0])
    >>> truth = truth_payload(part, rig, commanded, seed=7, trials=2)
    >>> truth["pins"], [t["trial"] for t in truth["trials"]], len(truth["trials"][1]["views"])
    (['P1', 'P2'], [0, 1], 2)
    >>> np.array_equal(truth["trials"][1]["tips_mm"], draw_trial(part, rig, commanded, trial_rng(7, 1)).tips_mm)
    True
    """
    camera = Camera.from_spec(rig)
    distorted = has_distortion(rig.sensor)
    out = []
    for t in range(trials):
        d = draw_trial(component, rig, commanded_rad, trial_rng(seed, t))
        views = []
        per_view = views_truth(
            camera, component, d.grip, rig.grip.tip_y_mm, d.shaft_angles_rad, d.runout_mm, pins=d.pins
        )
        for k, (angle, runout, pins) in enumerate(zip(d.shaft_angles_rad, d.runout_mm, per_view)):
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
        record = {
            "trial": t,
            "grip": asdict(d.grip),
            "true_angles_rad": d.true_angles_rad,
            "shaft_angles_rad": d.shaft_angles_rad,
            "runout_mm": d.runout_mm,
            "tips_mm": d.tips_mm,
            "axes": d.axes,
            "views": views,
        }
        if d.pins is not None:  # bent, toleranced or out-of-round pins: the tips are not below plane A's crossings
            record["plane_a_crossings_mm"] = d.plane_a_crossings_mm
            record["pin_draws"] = d.pins.as_json(component)
        out.append(record)
    return {
        "schema_version": SCHEMA_VERSION,
        "frame": "R at the first view's true pose, mm",
        "pins": [p.name for p in component.pins],
        "trials": out,
    }
