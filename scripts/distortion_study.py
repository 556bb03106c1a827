"""Tip error of the rendered pipeline through a distorting lens, with the lens calibrated, omitted or
mis-calibrated (the figure of issue 14's lens-distortion item).

Usage: ``python scripts/distortion_study.py [OUT] [--trials T] [--spp S]`` (default
``outputs/distortion``, 4 trials, 4 samples per pixel).  For each true lens (k1, k2) = (k1, -k1 / 2),
k1 in 0, -0.05, ..., -0.2, it renders one dataset of ``table1-2pin`` on the default rig (8 views,
seed 3; the same poses and noise for every lens) and estimates every trial with the joint fit three
times: with the manifest's calibration (the true lens), with the lens omitted (zeros, what
``sensor.calibration_includes_distortion = false`` tells the pipeline) and with k1 mis-calibrated by
10 % (what ``sensor.calibration_distortion`` tells it).  It writes ``OUT/distortion.json`` (RMS and
largest 3-D tip error per lens and calibration, mm) and ``OUT/distortion.png``.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from rig.core import load_component, load_rig
from rig.data import read_png
from rig.evaluate import estimate_trial, open_dataset
from rig.render import render_dataset
from rig.sim import Scenario

K1 = (0.0, -0.05, -0.1, -0.15, -0.2)
ANGLES_DEG = [45.0 * k for k in range(8)]


def tip_errors_mm(folder: Path, calibrations: dict) -> dict:
    """Per calibration name, the (T, N, 3) joint-fit tip errors of every trial of a dataset, mm."""
    manifest, _, component, rig, model = open_dataset(folder)
    scenario = Scenario.from_specs(component, rig)
    truth = json.loads((folder / "truth.json").read_text())
    out = {name: [] for name in calibrations}
    for entry, true_trial in zip(manifest["views"], truth["trials"]):
        images = [read_png(folder / name) for name in entry["files"]]
        for name, calibration in calibrations.items():
            record = estimate_trial(images, "joint", manifest, calibration, model, scenario)
            if record["tips_mm"] is None:
                raise RuntimeError(f"{folder}, trial {entry['trial']}, {name}: {record['error']}")
            out[name].append(np.asarray(record["tips_mm"]) - np.asarray(true_trial["tips_mm"]))
    return {name: np.array(e) for name, e in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default="outputs/distortion")
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--spp", type=int, default=4)
    args = parser.parse_args()
    out = Path(args.out)
    component, base = load_component("table1-2pin"), load_rig("default")
    rows = []
    for k1 in K1:
        lens = (k1, -k1 / 2, 0.0, 0.0, 0.0)
        rig = base.model_copy(update={"sensor": base.sensor.model_copy(update={"distortion": lens})})
        folder = out / f"k1_{k1:+.2f}"
        render_dataset(
            component, rig, folder, trials=args.trials, commanded_deg=ANGLES_DEG, seed=3, spp=args.spp, progress=False
        )
        _, calibrated, *_ = open_dataset(folder)
        calibrations = {
            "calibrated": calibrated,
            "omitted": replace(calibrated, distortion=(0.0,) * 5),
            "k1 off by 10 %": replace(calibrated, distortion=(0.9 * k1,) + lens[1:]),
        }
        for name, e in tip_errors_mm(folder, calibrations).items():
            norm = np.linalg.norm(e, axis=-1)
            rows.append(
                {
                    "k1": k1,
                    "k2": -k1 / 2,
                    "calibration": name,
                    "rms_mm": float(np.sqrt(np.mean(norm**2))),
                    "max_mm": float(norm.max()),
                }
            )
            rms_um, max_um = rows[-1]["rms_mm"] * 1e3, rows[-1]["max_mm"] * 1e3
            print(f"k1 {k1:+.2f}  {name:15s} rms {rms_um:6.2f} um  max {max_um:6.2f} um")
    (out / "distortion.json").write_text(json.dumps({"trials": args.trials, "spp": args.spp, "rows": rows}, indent=1))

    import matplotlib  # heavy: only for the figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy: only for the figure

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, marker in (("calibrated", "o"), ("omitted", "s"), ("k1 off by 10 %", "^")):
        sel = [r for r in rows if r["calibration"] == name]
        ax.plot([-r["k1"] for r in sel], [r["rms_mm"] * 1e3 for r in sel], marker=marker, label=f"lens {name}")
    ax.set_xlabel("true lens -k1 (k2 = -k1 / 2)")
    ax.set_ylabel("RMS 3-D tip error, um")
    ax.set_title(f"table1-2pin, default rig, joint fit, {args.trials} trials x 8 views, spp {args.spp}")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "distortion.png", dpi=120)
    print(f"wrote {out / 'distortion.json'} and {out / 'distortion.png'}")


if __name__ == "__main__":
    main()
