"""What a square (or rect) pin cross-section costs the envelope and the tip features, on exact edges,
with the pipeline's round model and with the spec's sections (``rig estimate --pin-sections``).

For each part (default ``header-2x5`` and ``header-2x5-square``: the same layout, round and square
0.64 mm pins, tips chamfered by 0.1 mm), trials drawn as ``rig validate`` draws them at the given
commanded angles, the exact line-L edges of the truth (:func:`rig.sim.views_truth`: tangent points
of a round pin, the extreme corners of a prism; overlapping silhouettes, or those closer than
``--merge-gap-px``, merged: the rays of a merged wedge that belong to another pin are the fit's
outliers) go to
:func:`pipeline.envelope.estimate_envelope` with the true view angles and the nominal layout of
each ``--pin-sections`` source (:func:`rig.evaluate.layout_of`: ``round``, the diameters, a
square's its inscribed circle; ``spec``, the spec's sections).  Reported per part and source: the
largest and the mean distance of the inscribed-circle centres and of the known-radius fit centres
from the true pin axes' (x, z), mm.  And, of the tip features' model: the largest |u| offset of
the silhouette's mid-line from the end-face centre's image (the same for both sources: the
mid-line is not corrected), px; and the tip-height correction's error, px: the silhouette's
bottom on the three image columns at the centre's image (the end face's rim there, found here
from the rim's corners, a square, or 720 points, a circle, projected by the true camera) moved up
by f |y| rho / (D (D - rho)), rho the model's rim distance
(:meth:`pipeline.features.PartModel.rim_distances_mm` at the commanded angle), minus the centre's
true image v.

Run: ``python scripts/pin_section_cost.py --angles 24.2,26.4,153.6,155.8,204.2,206.4,333.6,335.8``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from pipeline.camera import shaft_rotation_matrix
from pipeline.envelope import LineEdges, estimate_envelope
from rig.core import load_component, load_rig
from rig.evaluate import SECTION_SOURCES, layout_of, part_model
from rig.sim import Camera, draw_trial, edge_u_at_row, rect_corners, rig_calibration, trial_rng, views_truth

_ROUND_RIM_POINTS = 720


def _line_edges(view: list[dict], gap_px: float) -> LineEdges:
    """The view's exact edges on L, silhouettes closer than ``gap_px`` (or overlapping) merged."""
    spans = sorted((np.asarray(p["edges_L_uv"], float) for p in view), key=lambda s: s[0, 0])
    merged = [spans[0].copy()]
    for s in spans[1:]:
        if s[0, 0] <= merged[-1][1, 0] + gap_px:
            if s[1, 0] > merged[-1][1, 0]:
                merged[-1][1] = s[1]
        else:
            merged.append(s.copy())
    return LineEdges(np.concatenate(merged).T, np.tile([-1, 1], len(merged)))


def _rim_local(part) -> list[np.ndarray]:
    """Per pin the end face's rim (m, 2) in the pin's own (x, z), mm, closed (first point repeated)."""
    legs = np.array([0.0 if p.tip == "flat" else p.tip_size_mm for p in part.pins])
    corners = rect_corners(part.pins, legs)
    out = []
    for i, p in enumerate(part.pins):
        if p.section == "rect":
            rim = corners[i]
        else:
            t = np.linspace(0.0, 2 * np.pi, _ROUND_RIM_POINTS, endpoint=False)
            rim = (p.diameter_mm / 2 - legs[i]) * np.stack((np.cos(t), np.sin(t)), axis=1)
        out.append(np.vstack((rim, rim[:1])))
    return out


def _bottom_v(camera: Camera, tip_mm: np.ndarray, turn: np.ndarray, rim_local: np.ndarray, columns) -> float:
    """Mean over image columns u of the largest v where the rim's projected polygon crosses u, px."""
    rim = tip_mm + rim_local[:, :1] * turn[:, 0] + rim_local[:, 1:] * turn[:, 2]  # (m, 3) in frame R
    uv = camera.project(rim)
    out = []
    for u in columns:
        a, b = uv[:-1], uv[1:]
        cross = (a[:, 0] - u) * (b[:, 0] - u) <= 0
        t = (u - a[cross, 0]) / (b[cross, 0] - a[cross, 0])
        out.append(np.max(a[cross, 1] + t * (b[cross, 1] - a[cross, 1])))
    return float(np.mean(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--components", default="header-2x5,header-2x5-square")
    parser.add_argument("--pin-sections", default=",".join(SECTION_SOURCES), help="sources, comma-separated")
    parser.add_argument("--rig", default="default")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--angles", required=True, help="commanded angles, deg, comma-separated")
    parser.add_argument(
        "--merge-gap-px",
        type=float,
        default=0.0,
        help="silhouettes closer than this on L are one wedge, as blur joins them in an image (default 0)",
    )
    args = parser.parse_args()
    rig = load_rig(args.rig)
    camera, calibration = Camera.from_spec(rig), rig_calibration(rig)
    commanded = np.deg2rad([float(a) for a in args.angles.split(",")])
    f = calibration.focal_length_px
    sources = args.pin_sections.split(",")
    rows = []
    for name in args.components.split(","):
        part = load_component(name)
        rims = _rim_local(part)
        models = {s: part_model(part, rig, s) for s in sources}
        layouts = {s: layout_of(part, s) for s in sources}
        centre, fit, dv = ({s: [] for s in sources} for _ in range(3))
        du = []
        for t in range(args.trials):
            d = draw_trial(part, rig, commanded, trial_rng(args.seed, t))
            views = views_truth(camera, part, d.grip, rig.grip.tip_y_mm, d.shaft_angles_rad, d.runout_mm, pins=d.pins)
            axes = d.gripped_tips_mm[:, [0, 2]]
            for s in sources:
                res = estimate_envelope(
                    calibration,
                    [_line_edges(v, args.merge_gap_px) for v in views],
                    d.shaft_angles_rad,
                    layouts[s],
                    method="exact",
                    grip_bound_mm=rig.grip.offset_mm * 1.5,
                )
                centre[s].append(np.linalg.norm(res.centres_xz - axes, axis=1))
                fit[s].append(np.linalg.norm(res.fit_centres_xz - axes, axis=1))
            for k, view in enumerate(views):
                turn = shaft_rotation_matrix(d.shaft_angles_rad[k]) @ shaft_rotation_matrix(d.grip.rotation_rad)
                rim = {s: models[s].rim_distances_mm(calibration, commanded[k]) for s in sources}
                for i, p in enumerate(view):
                    cu, cv = p["tip_center_uv"]
                    mid = np.mean([edge_u_at_row(p["silhouette_lines_uv"][j], cv) for j in range(2)])
                    du.append(mid - cu)
                    columns = np.floor(cu) + 0.5 + np.arange(-1, 2)  # the pipeline's bottom_columns = 1
                    bottom = _bottom_v(camera, np.asarray(p["tip_mm"], float), turn, rims[i], columns)
                    depth, y = p["tip_mm"][2] + rig.camera.distance_to_axis_mm, abs(p["tip_mm"][1])
                    for s in sources:
                        rho = rim[s][i]
                        dv[s].append(bottom - f * y * rho / (depth * (depth - rho)) - cv)
        midline = {"max_abs": float(np.max(np.abs(du))), "std": float(np.std(du))}
        row = {"component": name, "tip_midline_u_offset_px": midline}
        for s in sources:
            c, e, v = np.concatenate(centre[s]), np.concatenate(fit[s]), np.asarray(dv[s])
            row[s] = {
                "inscribed_centre_error_mm": {"max": float(c.max()), "mean": float(c.mean())},
                "known_radius_fit_error_mm": {"max": float(e.max()), "mean": float(e.mean())},
                "tip_v_error_px": {"max_abs": float(np.max(np.abs(v))), "mean": float(np.mean(v))},
            }
            print(
                f"{name} [{s}]: inscribed centre max {c.max() * 1e3:6.2f} um mean {c.mean() * 1e3:5.2f} | "
                f"known-radius fit max {e.max() * 1e3:6.2f} um mean {e.mean() * 1e3:5.2f} | tip v after the "
                f"height correction max |error| {np.max(np.abs(v)):.4f} px (mean {np.mean(v):+.4f})"
            )
        print(f"{name}: tip mid-line u max |offset| {np.max(np.abs(du)):.4f} px (std {np.std(du):.4f})")
        rows.append(row)
    run = {"rig": rig.name, "trials": args.trials, "angles": args.angles, "merge_gap_px": args.merge_gap_px}
    print(json.dumps({**run, "rows": rows}))


if __name__ == "__main__":
    main()
