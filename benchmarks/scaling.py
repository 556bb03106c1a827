"""How the cost grows with the work: render time against pixels and pins, joint-fit time against pins
and views, envelope time against pins.  Prints Markdown tables (docs/benchmarks.md holds them).

Run: .venv/bin/python benchmarks/scaling.py [--tables render fit envelope] [--repeats 5] [--spp 4]

``render``: one Mitsuba render (``rig.render.MitsubaRenderer.render``, kernels compiled by a
first render of the same window) of the default rig's parts with 2, 4, 8 and 15 pins, in centred
windows of 160 x 120 to 1280 x 960 px at ``--spp`` samples per pixel; seconds per image.

``fit``: :func:`pipeline.pose.fit_joint` on noise-free projections (plus 0.05 px rms noise, seeded)
of N pins on a square grid of 2.54 mm pitch, tips 5 mm below plane A, in K views evenly spread
over a turn, true angles off the commanded ones by up to 0.3 deg; ms per fit.

``envelope``: :func:`pipeline.envelope.estimate_envelope` (exact) on the exact line-L edges of the
same grids of round 0.6 mm pins in 8 views (45 deg apart, the default rig's camera): ms per part,
and how many pins came out ``ok`` (the others' silhouettes merge in some view).

Each figure is the median of ``--repeats`` timings after one warm-up: wall time for the renders
(Mitsuba's LLVM backend runs several threads), the process's CPU time for the fit and the envelope
(single-threaded; on a shared machine the wall time adds the waits for a core).  Run it with
``OPENBLAS_NUM_THREADS=1`` on a shared machine: the fit's normal equations above about 40 pins
are large enough for OpenBLAS to start threads, and on a loaded machine those threads wait on
each other (the 50-pin fit was 10 to 200 times slower with them on the 2-core machine used here).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from pipeline.camera import Calibration, project, rotate_about_axis, rotate_xz
from pipeline.envelope import Correction, Layout, LineEdges, estimate_envelope
from pipeline.pose import fit_joint

FIT_PINS = (2, 5, 10, 20, 50, 100, 200)
FIT_VIEWS = (3, 4, 8, 12, 24, 36)
ENVELOPE_PINS = (2, 4, 8, 16, 32, 64, 128, 200)
RENDER_PARTS = ("table1-2pin", "table1-4pin", "table1-8pin", "dp15")
RENDER_WINDOWS = ((160, 120), (320, 240), (640, 480), (1280, 960))
CALIBRATION = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)  # the default rig's camera, untilted


def _median_time(repeats: int, fn, *args, clock=time.process_time) -> float:
    """Median over ``repeats`` calls of ``fn(*args)`` after one warm-up, s of ``clock``."""
    fn(*args)  # warm-up
    times = []
    for _ in range(repeats):
        start = clock()
        fn(*args)
        times.append(clock() - start)
    return float(np.median(times))


def grid_layout(n_pins: int, pitch_mm: float = 2.54) -> np.ndarray:
    """(N, 2) pin centres (x, z), mm: the first N points of a square grid centred on the axis."""
    side = int(np.ceil(np.sqrt(n_pins)))
    i = np.arange(n_pins)
    xz = np.stack((i % side, i // side), axis=1) * pitch_mm
    return xz - xz.mean(axis=0)


def fit_table(repeats: int) -> str:
    rng = np.random.default_rng(0)
    rows = []
    for n in FIT_PINS:
        xz = grid_layout(n)
        tips = np.stack((xz[:, 0], np.full(n, -5.0), xz[:, 1]), axis=1)
        cells = []
        for k in FIT_VIEWS:
            commanded = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
            true = commanded + np.deg2rad(rng.uniform(-0.3, 0.3, k))
            obs = project(CALIBRATION, rotate_about_axis(tips[None], true[:, None]))
            obs = obs + rng.normal(0.0, 0.05, obs.shape)
            cells.append(_median_time(repeats, fit_joint, CALIBRATION, obs, commanded) * 1e3)
        rows.append(f"| {n} | " + " | ".join(f"{c:.2f}" for c in cells) + " |")
    head = "| pins \\ views | " + " | ".join(str(k) for k in FIT_VIEWS) + " |"
    return "\n".join([head, "|" + "---|" * (len(FIT_VIEWS) + 1), *rows])


def line_edges(centres_xz: np.ndarray, radius_mm: float, angle_rad: float) -> LineEdges:
    """Exact line-L edges of round pins in one view of the untilted camera (their tangents)."""
    q = rotate_xz(centres_xz, angle_rad)
    depth = q[:, 1] + CALIBRATION.axis_distance_mm
    phi = np.arctan2(q[:, 0], depth)
    half = np.arcsin(radius_mm / np.hypot(q[:, 0], depth))
    u = 640.0 + CALIBRATION.focal_length_px * np.tan(np.r_[phi - half, phi + half])
    polarity = np.repeat([-1, 1], len(q))
    order = np.argsort(u)
    # overlapping silhouettes show only the outer edges of their union
    u, polarity = u[order], polarity[order]
    depth_count = np.cumsum(-polarity)
    keep = ((polarity < 0) & (depth_count == 1)) | ((polarity > 0) & (depth_count == 0))
    return LineEdges(np.stack((u[keep], np.full(keep.sum(), 480.0))), polarity[keep])


def envelope_table(repeats: int) -> str:
    angles = np.deg2rad(np.arange(0.0, 360.0, 45.0))
    rows = []
    for n in ENVELOPE_PINS:
        layout = Layout(grid_layout(n), np.full(n, 0.6))
        true_xz = Correction(0.05, -0.03, 0.01).apply(layout.centres_xz)
        edges = [line_edges(true_xz, 0.3, a) for a in angles]
        result = estimate_envelope(CALIBRATION, edges, angles, layout)
        ms = _median_time(repeats, estimate_envelope, CALIBRATION, edges, angles, layout) * 1e3
        ok = int((result.status == "ok").sum())
        rows.append(f"| {n} | {ms:.2f} | {len(result.regions)} | {ok} |")
    return "\n".join(["| pins | CPU ms per part | regions | pins ok |", "|---|---|---|---|", *rows])


def render_table(repeats: int, spp: int) -> str:
    from rig.core import load_component, load_rig  # deferred: only this table needs rig and Mitsuba
    from rig.render import MitsubaRenderer, RenderSettings
    from rig.sim import GripPose, describe_scene, part_to_axis

    rig = load_rig("default")
    rows = []
    for name in RENDER_PARTS:
        component = load_component(name)
        renderer = MitsubaRenderer(describe_scene(component, rig), RenderSettings(spp))
        renderer.set_pose(part_to_axis(GripPose(0, 0, 0), 0.0))
        cells = []
        for w, h in RENDER_WINDOWS:
            window = ((1280 - w) // 2, (960 - h) // 2, w, h)
            cells.append(_median_time(repeats, renderer.render, window, 0, clock=time.perf_counter))
        rows.append(f"| {name} ({len(component.pins)}) | " + " | ".join(f"{c:.3f}" for c in cells) + " |")
    head = "| part (pins) \\ window | " + " | ".join(f"{w}x{h} ({w * h / 1e3:.0f} kpx)" for w, h in RENDER_WINDOWS)
    return "\n".join([head + " |", "|" + "---|" * (len(RENDER_WINDOWS) + 1), *rows])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", nargs="+", choices=("render", "fit", "envelope"), default=["fit", "envelope"])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--spp", type=int, default=4, help="samples per pixel of the render table")
    args = parser.parse_args()
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, {os.cpu_count()} CPUs\n")
    if "render" in args.tables:
        print(f"Render, s per image ({args.spp} spp):\n\n{render_table(args.repeats, args.spp)}\n", flush=True)
    if "fit" in args.tables:
        print(f"Joint fit, CPU ms per fit:\n\n{fit_table(args.repeats)}\n", flush=True)
    if "envelope" in args.tables:
        print(f"Exact envelope, 8 views, CPU ms per part:\n\n{envelope_table(args.repeats)}\n", flush=True)


if __name__ == "__main__":
    main()
