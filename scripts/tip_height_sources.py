"""The tip-height (y) error of each pose fit, per error source of a rendered budget or per dataset.

Three commands:

* ``budget BUDGET_DIR``: reads a folder written by ``rig budget`` (``sweep/sweep.json`` names the
  cells, one per source alone plus *ideal* and *all*; ``sweep/results/cell_*/trial_*.json`` hold
  every method's per-pin errors, estimate minus true tip (x, y, z), mm).
* ``dataset DIR [DIR ...]``: reads ``truth.json`` and the pose fits' ``estimates-*.json`` of
  datasets written by ``rig validate`` (or ``rig render`` + ``rig estimate``).
* ``true-tilt SRC DST``: copies dataset SRC (images, truth, manifest) to a new folder DST whose
  manifest tells the pipeline the axis tilt without its calibration error (``calibration.
  axis_tilt_rad`` set to the rig's true ``axis.tilt_deg``): run ``rig estimate DST --method M`` on
  it to see the same renders' errors with the tilt calibrated exactly.

Per cell or dataset and pose method it prints the mean y error over pins and trials (the bias),
its std over trials (ddof 1, pooled over pins), the papers' statistic max over pins of |mean| +
3 std of y (what ``max_error_y_mm`` reports) and the trials that have an estimate, in µm.  The
envelope measures no y and is left out.  The lever of the calibrated tilt alpha (about the
camera's X axis) on the tip height, Lz tan(delta alpha), is printed beside a budget's table.

Run: ``python scripts/tip_height_sources.py budget BUDGET_DIR`` (after ``rig budget --component
table1-4pin-tin --rig realistic --trials 3 --out BUDGET_DIR``); docs/validation.md, "The tip
height on the realistic rig".
"""

from __future__ import annotations

import argparse
import json
import shutil
import tomllib
from pathlib import Path

import numpy as np

POSE_METHODS = ("noniterative", "iterative", "joint", "map")


def _summary(y_um: np.ndarray) -> str:
    """One method's column: mean / pooled std / max |mean| + 3 std over pins (T, N), µm; trials."""
    kept = np.isfinite(y_um).all(axis=1)
    y = y_um[kept]
    if len(y) < 2:  # no spread: the mean alone
        return f"{y.mean() if len(y) else np.nan:>9.1f} /{'-':>5} /{'-':>6} ({len(y)})"
    bound = np.max(np.abs(y.mean(0)) + 3 * y.std(0, ddof=1))
    std = np.sqrt(np.mean(y.var(0, ddof=1)))
    return f"{y.mean():>9.1f} /{std:>5.1f} /{bound:>6.1f} ({len(y)})"


def _header(first: str) -> str:
    return f"{first:<18}" + "".join(f"{m + ' mean/std/bound (T)':>30}" for m in POSE_METHODS) + "   µm"


def _budget(folder: Path) -> None:
    sweep = json.loads((folder / "sweep" / "sweep.json").read_text())
    print(_header("cell"))
    for i, cell in enumerate(sweep["cell_list"]):
        paths = sorted((folder / "sweep" / "results" / f"cell_{i:04d}").glob("trial_*.json"))
        rows = [{r["method"]: r for r in json.loads(p.read_text())["rows"]} for p in paths]
        line = f"{Path(cell['rig']).stem:<18}"  # specs/aperture.toml -> aperture
        for method in POSE_METHODS:
            y = [np.asarray(t[method]["errors_mm"], float)[:, 1] if t[method]["status"] == "ok" else None for t in rows]
            width = max((len(e) for e in y if e is not None), default=1)
            line += _summary(1000.0 * np.array([np.full(width, np.nan) if e is None else e for e in y]))
        print(line)
    rig = tomllib.loads((folder / "specs" / "axis_calibration.toml").read_text())
    lz, alpha = rig["camera"]["distance_to_axis_mm"], rig["axis"]["calibration_error_deg"][0]
    print(f"Lz tan(delta alpha) = {lz:g} mm x tan({alpha:g} deg) = {1000 * lz * np.tan(np.deg2rad(alpha)):.1f} µm")


def _dataset(folder: Path) -> str:
    trials_true = json.loads((folder / "truth.json").read_text())["trials"]
    truth = {t["trial"]: np.asarray(t["tips_mm"], float)[:, 1] for t in trials_true}
    line = f"{folder.name:<18}"
    for method in POSE_METHODS:
        path = folder / f"estimates-{method}.json"
        if not path.exists():
            line += f"{'-':>30}"
            continue
        trials = json.loads(path.read_text())["trials"]
        missing = np.full(len(next(iter(truth.values()))), np.nan)
        y = [np.asarray(t["tips_mm"], float)[:, 1] - truth[t["trial"]] if t.get("tips_mm") else missing for t in trials]
        line += _summary(1000.0 * np.array(y))
    return line


def _true_tilt(src: Path, dst: Path) -> None:
    if dst.exists():
        raise SystemExit(f"{dst} exists: name a new folder")
    manifest = json.loads((src / "manifest.json").read_text())
    tilt_deg = manifest["settings"]["rig"]["axis"]["tilt_deg"]
    manifest["calibration"]["axis_tilt_rad"] = [float(np.deg2rad(a)) for a in tilt_deg]
    manifest["settings"]["rig"]["axis"]["calibration_error_deg"] = [0.0, 0.0]
    dst.mkdir(parents=True)
    shutil.copytree(src / "images", dst / "images")
    shutil.copy2(src / "truth.json", dst / "truth.json")
    (dst / "manifest.json").write_text(json.dumps(manifest, indent=1))
    print(f"wrote {dst}: the pipeline is told the true tilt {tilt_deg} deg")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("budget").add_argument("folder", type=Path)
    sub.add_parser("dataset").add_argument("folders", type=Path, nargs="+")
    tilt = sub.add_parser("true-tilt")
    tilt.add_argument("src", type=Path)
    tilt.add_argument("dst", type=Path)
    args = parser.parse_args()
    if args.command == "budget":
        _budget(args.folder)
    elif args.command == "dataset":
        print(_header("dataset"))
        for folder in args.folders:
            print(_dataset(folder))
    else:
        _true_tilt(args.src, args.dst)


if __name__ == "__main__":
    main()
