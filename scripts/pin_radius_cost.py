"""What a wrong nominal pin radius costs the envelope's inscribed circles and known-radius fits.

Exact line-L edges (no image noise, true view angles: only the radius is wrong) are projected
from pins whose true diameter is the nominal one plus an offset, for every pin of the part, and
:func:`pipeline.envelope.estimate_envelope` runs with the nominal layout and radii.  Reported per
offset: the largest and the mean distance of the inscribed-circle centres and of the robust
known-radius fit centres from the true tips' (x, z), mm, over the trials.  (The tip-height
correction's cost is measured on renders: ``rig validate`` of a part with ``diameter_tolerance_mm``.)

Run: ``python scripts/pin_radius_cost.py --component dp15 --trials 30``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from pipeline.envelope import estimate_envelope
from rig.core import load_component, load_rig
from rig.evaluate import layout_of
from rig.harness import line_edges_from_truth
from rig.sim import Camera, draw_trial, plan_angles, points_at_views, rig_calibration, trial_rng


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--component", default="dp15")
    parser.add_argument("--rig", default="default")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--offsets-mm", default="-0.05,-0.02,0,0.02,0.05", help="true minus nominal diameter, mm")
    args = parser.parse_args()
    part, rig = load_component(args.component), load_rig(args.rig)
    camera, calibration, layout = Camera.from_spec(rig), rig_calibration(rig), layout_of(part)
    commanded = np.deg2rad(plan_angles(part, rig, 8))
    rows = []
    for offset in [float(x) for x in args.offsets_mm.split(",")]:
        true_part = part.model_copy(
            update={"pins": [p.model_copy(update={"diameter_mm": p.diameter_mm + offset}) for p in part.pins]}
        )
        centre, fit = [], []
        for t in range(args.trials):
            d = draw_trial(part, rig, commanded, trial_rng(args.seed, t))
            angles = commanded + d.angle_errors_rad
            edges = line_edges_from_truth(camera, true_part, points_at_views(d.gripped_tips_mm, angles, d.runout_mm))
            res = estimate_envelope(
                calibration, edges, angles, layout, method="exact", grip_bound_mm=rig.grip.offset_mm * 1.5
            )
            centre.append(np.linalg.norm(res.centres_xz - d.gripped_tips_mm[:, [0, 2]], axis=1))
            fit.append(np.linalg.norm(res.fit_centres_xz - d.gripped_tips_mm[:, [0, 2]], axis=1))
        centre, fit = np.concatenate(centre), np.concatenate(fit)
        rows.append(
            {
                "diameter_offset_mm": offset,
                "inscribed_centre_error_mm": {"max": float(centre.max()), "mean": float(centre.mean())},
                "known_radius_fit_error_mm": {"max": float(fit.max()), "mean": float(fit.mean())},
            }
        )
        r = rows[-1]
        print(
            f"offset {offset:+.3f} mm: inscribed centre max {r['inscribed_centre_error_mm']['max'] * 1e3:7.2f} um "
            f"mean {r['inscribed_centre_error_mm']['mean'] * 1e3:6.2f} | known-radius fit max "
            f"{r['known_radius_fit_error_mm']['max'] * 1e3:7.2f} um "
            f"mean {r['known_radius_fit_error_mm']['mean'] * 1e3:6.2f}"
        )
    print(json.dumps({"component": part.name, "rig": rig.name, "trials": args.trials, "rows": rows}))


if __name__ == "__main__":
    main()
