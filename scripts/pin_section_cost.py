"""What a square (or rect) pin cross-section costs the envelope and the tip features, on exact edges.

For each part (default ``header-2x5`` and ``header-2x5-square``: the same layout, round and square
0.64 mm pins), trials drawn as ``rig validate`` draws them at the given commanded angles, the
exact line-L edges of the truth (:func:`rig.sim.views_truth`: tangent points of a round pin, the
extreme corners of a prism; overlapping silhouettes merged) go to
:func:`pipeline.envelope.estimate_envelope` with the true view angles and the nominal layout and
diameters (a square's: its inscribed circle).  Reported per part: the largest and the mean
distance of the inscribed-circle centres and of the known-radius fit centres from the true pin
axes' (x, z), mm.  And, of the tip features' model, the largest |u| offset of the silhouette's
mid-line from the end-face centre's image and of the lowest tip point's v from the round model's
(the centre's image moved down by f |y| r / (D (D - r)), r the nominal radius), px.

Run: ``python scripts/pin_section_cost.py --angles 24.2,26.4,153.6,155.8,204.2,206.4,333.6,335.8``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from pipeline.envelope import LineEdges, estimate_envelope
from rig.core import load_component, load_rig
from rig.evaluate import layout_of
from rig.sim import Camera, draw_trial, edge_u_at_row, rig_calibration, trial_rng, views_truth


def _line_edges(view: list[dict]) -> LineEdges:
    spans = sorted((np.asarray(p["edges_L_uv"], float) for p in view), key=lambda s: s[0, 0])
    merged = [spans[0].copy()]
    for s in spans[1:]:
        if s[0, 0] <= merged[-1][1, 0]:
            if s[1, 0] > merged[-1][1, 0]:
                merged[-1][1] = s[1]
        else:
            merged.append(s.copy())
    return LineEdges(np.concatenate(merged).T, np.tile([-1, 1], len(merged)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--components", default="header-2x5,header-2x5-square")
    parser.add_argument("--rig", default="default")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--angles", required=True, help="commanded angles, deg, comma-separated")
    args = parser.parse_args()
    rig = load_rig(args.rig)
    camera, calibration = Camera.from_spec(rig), rig_calibration(rig)
    commanded = np.deg2rad([float(a) for a in args.angles.split(",")])
    f = calibration.focal_length_px
    rows = []
    for name in args.components.split(","):
        part = load_component(name)
        layout, radius = layout_of(part), part.diameters_mm / 2
        centre, fit, du, dv = [], [], [], []
        for t in range(args.trials):
            d = draw_trial(part, rig, commanded, trial_rng(args.seed, t))
            views = views_truth(camera, part, d.grip, rig.grip.tip_y_mm, d.shaft_angles_rad, d.runout_mm, pins=d.pins)
            res = estimate_envelope(
                calibration,
                [_line_edges(v) for v in views],
                d.shaft_angles_rad,
                layout,
                method="exact",
                grip_bound_mm=rig.grip.offset_mm * 1.5,
            )
            axes = d.gripped_tips_mm[:, [0, 2]]
            centre.append(np.linalg.norm(res.centres_xz - axes, axis=1))
            fit.append(np.linalg.norm(res.fit_centres_xz - axes, axis=1))
            for view in views:
                for i, p in enumerate(view):
                    cu, cv = p["tip_center_uv"]
                    mid = np.mean([edge_u_at_row(p["silhouette_lines_uv"][s], cv) for s in range(2)])
                    du.append(mid - cu)
                    depth, y = p["tip_mm"][2] + rig.camera.distance_to_axis_mm, abs(p["tip_mm"][1])
                    dv.append(p["tip_bottom_uv"][1] - (cv + f * y * radius[i] / (depth * (depth - radius[i]))))
        centre, fit = np.concatenate(centre), np.concatenate(fit)
        row = {
            "component": name,
            "inscribed_centre_error_mm": {"max": float(centre.max()), "mean": float(centre.mean())},
            "known_radius_fit_error_mm": {"max": float(fit.max()), "mean": float(fit.mean())},
            "tip_midline_u_offset_px": {"max_abs": float(np.max(np.abs(du))), "std": float(np.std(du))},
            "tip_bottom_v_offset_px": {"max_abs": float(np.max(np.abs(dv))), "mean": float(np.mean(dv))},
        }
        rows.append(row)
        print(
            f"{name}: inscribed centre max {centre.max() * 1e3:6.2f} um mean {centre.mean() * 1e3:5.2f} | "
            f"known-radius fit max {fit.max() * 1e3:6.2f} um mean {fit.mean() * 1e3:5.2f} | tip mid-line u "
            f"max |offset| {np.max(np.abs(du)):.4f} px (std {np.std(du):.4f}) | lowest v against the round model "
            f"max |offset| {np.max(np.abs(dv)):.4f} px (mean {np.mean(dv):+.4f})"
        )
    print(json.dumps({"rig": rig.name, "trials": args.trials, "angles": args.angles, "rows": rows}))


if __name__ == "__main__":
    main()
