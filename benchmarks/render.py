"""Timing and memory of rendering: an 8-view DP15 trial with crop windows and full frames.

Run: .venv/bin/python benchmarks/render.py [--trials N] [--spp N] [--compare REV [--repeats N]]
Prints, per mode, the seconds of a trial (scene loaded and kernels compiled beforehand, as in a
multi-trial dataset run), the truth computation time, and the process's peak resident memory.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np
from _compare import add_compare_args, child_argv, compare, write_timings

from rig.core import load_component, load_rig
from rig.data import truth_payload
from rig.render import MitsubaRenderer, RenderSettings
from rig.sim import GripPose, crop_window, describe_scene, draw_trial, part_to_axis, to_digital, trial_rng


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--variant", default=None)
    add_compare_args(parser, repeats=3)
    args = parser.parse_args()
    if args.compare:  # this checkout against REV, alternating (benchmarks/_compare.py)
        compare(__file__, child_argv(sys.argv[1:]), args.compare, args.repeats, "s", 1.0)
        return
    timings = {}
    component, rig = load_component("dp15"), load_rig("default")
    commanded = np.deg2rad(rig.shooting.angles_deg)
    start = time.perf_counter()
    truth_payload(component, rig, commanded, 0, 1)
    timings["truth of one trial"] = time.perf_counter() - start
    print(f"truth of one trial: {timings['truth of one trial']:.2f} s")
    start = time.perf_counter()
    renderer = MitsubaRenderer(describe_scene(component, rig), RenderSettings(args.spp), args.variant)
    print(f"scene load: {time.perf_counter() - start:.2f} s ({renderer.variant})")
    for label, window in (("crop", crop_window(component, rig)), ("full", None)):
        renderer.set_pose(part_to_axis(GripPose(0, 0, 0), 0.0))
        renderer.render(window, 0)  # compile
        for t in range(args.trials):
            d = draw_trial(component, rig, commanded, trial_rng(0, t))
            start = time.perf_counter()
            for k, angle in enumerate(d.true_angles_rad):
                renderer.set_pose(part_to_axis(d.grip, angle, d.runout_mm[k]))
                image = renderer.render(window, 1000 * t + k)
                to_digital(image, rig.sensor, np.random.default_rng(k))
            timings[f"{label} 8-view trial {t}"] = time.perf_counter() - start
            print(f"{label} {window}: 8-view trial {t} in {time.perf_counter() - start:.2f} s")
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {peak_mb:.0f} MB")
    write_timings(args.timings_out, timings)


if __name__ == "__main__":
    main()
