"""Each method's error on a rendered set of bent or toleranced pins, against the tips, beside a baseline.

Reads ``truth.json`` and every ``estimates-*.json`` of a dataset written by ``rig validate`` (or
``rig render`` + ``rig estimate``) of a part whose pins deviate, and of the same part with nominal
pins rendered with the same seed (the baseline: the same grips, angles, runout and sensor noise).
Per method: the largest |mean| + 3 std over pins of x and z of estimate minus **tip** (what every
score compares), for both sets; for the envelope also against the pins' plane-A crossings (what
line L sees), and its known-radius circle fits' centres against the tips.  Per pin and trial,
the change in error from the baseline is regressed on the drawn
diameter minus the nominal one (the cost of a wrong nominal radius, per mm of diameter) and on
|y_tip| tan(tilt) (the lean's offset between tip and crossing).

Run: ``python scripts/pin_deviation_scores.py DEVIATING_SET NOMINAL_SET``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def _load(folder: Path):
    truth = json.loads((folder / "truth.json").read_text())
    estimates = {p.stem.removeprefix("estimates-"): json.loads(p.read_text()) for p in folder.glob("estimates-*.json")}
    return truth, estimates


def _errors(truth: dict, est: dict, against: str, key: str | None = None) -> np.ndarray:
    """(T, N, 2) estimate (``key``, default the tips or the envelope's centres) minus truth in (x, z),
    mm, NaN where a trial failed."""
    by_trial = {t["trial"]: t for t in truth["trials"]}
    out = []
    for t in est["trials"]:
        truth_t = by_trial[t["trial"]]  # straight pins' plane-A crossings are their tips (none recorded)
        ref = np.asarray(truth_t.get(against, truth_t["tips_mm"]), float)[:, [0, 2]]
        value = t.get(key) if key else t.get("tips_mm", t.get("centres_xz_mm"))
        if value is None:
            out.append(np.full(ref.shape, np.nan))
            continue
        value = np.asarray(value, float)
        out.append((value[:, [0, 2]] if value.shape[1] == 3 else value) - ref)
    return np.array(out)


def _bound(errors: np.ndarray) -> float:
    """The papers' statistic over trials: max over pins and x, z of |mean| + 3 std, mm."""
    return float(np.nanmax(np.abs(np.nanmean(errors, 0)) + 3 * np.nanstd(errors, 0, ddof=1)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("deviating", type=Path)
    parser.add_argument("baseline", type=Path)
    args = parser.parse_args()
    truth, estimates = _load(args.deviating)
    base_truth, base_estimates = _load(args.baseline)
    nominal = np.array(
        [
            p["diameter_mm"]
            for p in json.loads((args.deviating / "manifest.json").read_text())["settings"]["component"]["pins"]
        ]
    )
    # a part without drawn pins (square pins against round ones) has no pin_draws: nominal, straight
    draws = np.array(
        [
            [(p["diameter_mm"], p["tilt_deg"]) for p in t.get("pin_draws", [])] or [(d, 0.0) for d in nominal]
            for t in truth["trials"]
        ]
    )
    d_diameter = draws[..., 0] - nominal  # (T, N)
    tips = np.array([t["tips_mm"] for t in truth["trials"]])
    lean_mm = np.abs(tips[..., 1]) * np.tan(np.deg2rad(draws[..., 1]))
    rows = {}
    for method in sorted(estimates):
        e = _errors(truth, estimates[method], "tips_mm")
        b = _errors(base_truth, base_estimates[method], "tips_mm")
        row = {"max_error_mm": _bound(e), "baseline_max_error_mm": _bound(b)}
        if "centres_xz_mm" in estimates[method]["trials"][0]:
            row["max_error_vs_plane_a_crossings_mm"] = _bound(_errors(truth, estimates[method], "plane_a_crossings_mm"))
            row["known_radius_fit_max_error_mm"] = _bound(
                _errors(truth, estimates[method], "tips_mm", "fit_centres_xz_mm")
            )
            row["baseline_known_radius_fit_max_error_mm"] = _bound(
                _errors(base_truth, base_estimates[method], "tips_mm", "fit_centres_xz_mm")
            )
        change = np.linalg.norm(e, axis=-1) - np.linalg.norm(b, axis=-1)  # (T, N) mm
        if "tips_mm" in estimates[method]["trials"][0] and estimates[method]["trials"][0]["tips_mm"] is not None:
            ey = np.array([np.asarray(t["tips_mm"], float)[:, 1] for t in estimates[method]["trials"]]) - tips[..., 1]
            by = np.array([np.asarray(t["tips_mm"], float)[:, 1] for t in base_estimates[method]["trials"]])
            by = by - np.array([t["tips_mm"] for t in base_truth["trials"]])[..., 1]
            change_y = ey - by
        else:
            change_y = None
        ok = np.isfinite(change)
        if np.ptp(d_diameter) > 0:
            row["horizontal_error_change_per_mm_of_diameter"] = float(np.polyfit(d_diameter[ok], change[ok], 1)[0])
            if change_y is not None:
                row["y_error_change_per_mm_of_diameter"] = float(np.polyfit(d_diameter[ok], change_y[ok], 1)[0])
        if np.ptp(lean_mm) > 0:
            row["horizontal_error_change_per_mm_of_lean"] = float(np.polyfit(lean_mm[ok], change[ok], 1)[0])
        rows[method] = row
        print(method.ljust(20), " ".join(f"{k} {v:+.4f}" for k, v in row.items()))
    print(json.dumps({"deviating": str(args.deviating), "baseline": str(args.baseline), "methods": rows}))


if __name__ == "__main__":
    main()
