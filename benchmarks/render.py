"""Timing and memory of rendering: an 8-view DP15 trial with crop windows and full frames.

Run: .venv/bin/python benchmarks/render.py [--trials N] [--spp N]
Prints, per mode, the seconds of a trial (scene loaded and kernels compiled beforehand, as in a
multi-trial dataset run), the truth computation time, and the process's peak resident memory.

    .venv/bin/python benchmarks/render.py --compare-sampling [--trials N] [--repeats N]

compares adaptive and full sampling (issue 16) side by side, alternating: per 8-view DP15 trial
(crop windows, poses included) the wall time and rays traced of each; every view's pixels (linear
and the digital numbers of a noise-free 12-bit sensor); a view's adaptive crop against its
adaptive full frame; and ``rig check-render``'s bias and spread of each on the check set.

    .venv/bin/python benchmarks/render.py --launch-cost [--repeats N]

splits an adaptive 8-view DP15 trial (crop windows) into its launches (issue 16): records every
``_trace_pixels`` call of a trial (per view a first pass at the first-pass samples, then the
marked pixels at the full count), then replays them, median of N: as recorded (one launch per
pass and view) and concatenated (one launch per pass for all 8 views, same pixels and samples,
the last view's pose), each view's edge marks, an empty launch, and the cost per ray of the
first pass against the full count on the same number of rays.

    .venv/bin/python benchmarks/render.py --psf [--trials N] [--repeats N]

compares renders with and without diffraction (issue 14) side by side, alternating: the default
rig's lens at f/8 (a thin lens focused at Lz) with and without ``[optics] diffraction`` (550 nm),
or with ``--rig NAME`` that rig with and without its ``[optics] diffraction`` (e.g.
``scenes/rigs/realistic.toml``), per 8-view DP15 trial (crop windows, poses included), with full
and with adaptive sampling (``--sampling`` one of them): wall time (median, and the spread of the
per-trial ratios psf / no psf) and rays.

    .venv/bin/python benchmarks/render.py --backlight

measures the edge bias that the backlight's non-uniformity, vignetting and veiling glare cause
in the pipeline (issue 14): TABLE1-4PIN at 4 angles, 24 rows about line L rendered once per
view (pinhole, 64 spp), then per variant of ``[backlight]`` / ``vignetting_cos4`` the linear image
is illuminated (:func:`rig.sim.illuminate`), digitised by a noise-free 12-bit sensor, normalised
with the scalar background level as the pipeline does (``pipeline.edges.normalise``) and its edges
found with the pipeline's default operator (``area``, 4 px half window) on every row; residuals
against the analytic silhouettes.

    .venv/bin/python benchmarks/render.py --regression-set

renders the committed regression set tests/data/regress-4pin (every trial and view, 64 spp,
adaptive, its noise-free sensor) and counts, per view, the pixels whose digital number differs
from the set's PNGs and the largest difference: round-off of the renderer's geometry shows as
single samples (1/64 of the background's DN) flipping at a silhouette.

    .venv/bin/python benchmarks/render.py --truth-only [--repeats N]

times the analytic truth of one DP15 trial (``rig.data.truth_payload``) alone; it uses only what
main has too, so running it with PYTHONPATH at a worktree of main times the old implementation.
"""

from __future__ import annotations

import argparse
import collections
import resource
import sys
import time

import numpy as np
from compare import add_compare_args, child_argv, compare, pair_stats, write_timings

from rig.core import load_component, load_rig
from rig.data import truth_payload
from rig.render import MitsubaRenderer, RenderSettings
from rig.sim import GripPose, crop_window, describe_scene, draw_trial, part_to_axis, to_digital, trial_rng


def main() -> None:
    parser = argparse.ArgumentParser()
    add_compare_args(parser, repeats=None)  # --compare REV [--repeats N]: this checkout against REV
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--variant", default=None)
    parser.add_argument("--compare-sampling", action="store_true", help="adaptive vs full sampling (issue 16)")
    parser.add_argument("--launch-cost", action="store_true", help="an adaptive trial's launches (issue 16)")
    parser.add_argument("--truth-only", action="store_true", help="time the truth of one DP15 trial only")
    parser.add_argument("--psf", action="store_true", help="renders with vs without diffraction (issue 14)")
    parser.add_argument("--rig", default=None, help="--psf: this rig with and without its diffraction")
    parser.add_argument("--sampling", choices=("full", "adaptive"), default=None, help="--psf: only this sampling")
    parser.add_argument("--backlight", action="store_true", help="edge bias of backlight non-uniformity (issue 14)")
    parser.add_argument("--regression-set", action="store_true", help="re-render regress-4pin, count DN changes")
    parser.add_argument("--repeats", type=int, default=3, help="alternating repeats of --compare-sampling/--truth-only")
    args = parser.parse_args()
    if args.regression_set:
        regression_set()
        return
    if args.psf or args.backlight:
        (compare_psf if args.psf else backlight_bias)(args)
        return
    if args.launch_cost:
        launch_cost(args)
        return
    if args.truth_only or args.compare_sampling:
        (time_truth if args.truth_only else compare_sampling)(args)
        return
    component, rig = load_component("dp15"), load_rig("default")
    commanded = np.deg2rad(rig.shooting.angles_deg)
    if args.compare:  # alternating child runs of this script on both checkouts (benchmarks/compare.py)
        compare(__file__, child_argv(sys.argv[1:]), args.compare, args.repeats, "s", 1.0)
        return
    timings = {}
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
    write_timings(args.timings_out, timings)
    print(f"peak RSS {peak_mb:.0f} MB")


def time_truth(args) -> None:
    """Seconds of the analytic truth of one 8-view DP15 trial, best and median of ``--repeats``."""
    repeats = args.repeats
    component, rig = load_component("dp15"), load_rig("default")
    commanded = np.deg2rad(rig.shooting.angles_deg)
    times = []
    for r in range(repeats):
        start = time.perf_counter()
        truth_payload(component, rig, commanded, r, 1)
        times.append(time.perf_counter() - start)
    print(f"truth of one DP15 trial: best {min(times):.4f} s, median {np.median(times):.4f} s over {repeats}")


def regression_set() -> None:
    """The committed regression set re-rendered against its PNGs: pixels and DN that differ."""
    from pathlib import Path

    from rig.core import ComponentSpec, round_trip
    from rig.data import check_manifest, image_path, read_png
    from rig.render import render_view
    from rig.sim import Camera

    folder = Path(__file__).resolve().parent.parent / "tests/data/regress-4pin"
    settings = check_manifest(folder)["settings"]
    component = ComponentSpec.model_validate(settings["component"])
    rig = load_rig(folder.parent / "regress-4pin.rig.toml")
    renderer = MitsubaRenderer(describe_scene(component, rig), RenderSettings(64))
    commanded = np.deg2rad(settings["commanded_deg"])
    truth = round_trip(truth_payload(component, rig, commanded, settings["seed"], settings["trials"]))
    camera, window, seed = Camera.from_spec(rig), tuple(settings["window_px"]), settings["seed"]
    pixels, differing, worst, partial = 0, 0, 0, 0
    for trial in range(settings["trials"]):
        for view in range(len(commanded)):
            dn, _ = render_view(renderer, rig, camera, truth["trials"][trial], window, seed, trial, view)
            stored = read_png(folder / image_path(trial, view)).astype(np.int64)
            change = np.abs(dn.astype(np.int64) - stored)
            pixels, differing = pixels + change.size, differing + int(np.count_nonzero(change))
            partial += int(np.count_nonzero((stored > 0) & (stored < stored.max())))
            worst = max(worst, int(change.max()))
            print(f"trial {trial} view {view}: {np.count_nonzero(change)} pixels differ, max |DN| {change.max()}")
    print(
        f"regression set: {differing} of {pixels} pixels differ ({partial} partly covered), max |DN| {worst}; "
        f"one sample of 64 at the background is {stored.max() / 64:.0f} DN"
    )


def _quiet(rig):
    """The rig with a noise-free sensor (the quantisation step is the only difference left)."""
    from rig.core import SensorSpec

    sensor = rig.sensor.model_dump()
    sensor.update(shot_noise=False, read_noise_e=0.0)
    return rig.model_copy(update={"sensor": SensorSpec(**sensor)})


def compare_sampling(args) -> None:
    """Adaptive vs full sampling on an 8-view DP15 trial and the check set, side by side."""
    from rig.harness import measure

    component, rig = load_component("dp15"), _quiet(load_rig("default"))
    commanded = np.deg2rad(rig.shooting.angles_deg)
    scene = describe_scene(component, rig)
    window = crop_window(component, rig)
    renderers = {
        mode: MitsubaRenderer(scene, RenderSettings(args.spp, sampling=mode), args.variant, verbose=mode == "full")
        for mode in ("full", "adaptive")
    }
    for renderer in renderers.values():  # compile every kernel first
        renderer.set_pose(part_to_axis(GripPose(0, 0, 0), 0.0))
        renderer.render(window, 0)
    seconds = {mode: [] for mode in renderers}
    posing = {mode: [] for mode in renderers}  # of which in set_pose (the scene's update)
    rays = {mode: 0 for mode in renderers}
    images = {mode: {} for mode in renderers}
    for repeat in range(args.repeats):
        order = ("full", "adaptive") if repeat % 2 == 0 else ("adaptive", "full")
        for t in range(args.trials):
            d = draw_trial(component, rig, commanded, trial_rng(0, t))
            for mode in order:
                renderer = renderers[mode]
                renderer.rays_traced = 0
                start, pose_s = time.perf_counter(), 0.0
                for k, angle in enumerate(d.true_angles_rad):
                    pose_start = time.perf_counter()
                    renderer.set_pose(part_to_axis(d.grip, angle, d.runout_mm[k]))
                    pose_s += time.perf_counter() - pose_start
                    images[mode][t, k] = renderer.render(window, 1000 * t + k)
                seconds[mode].append(time.perf_counter() - start)
                posing[mode].append(pose_s)
                rays[mode] = renderer.rays_traced
    for mode in renderers:
        print(
            f"{mode:>8}: 8-view DP15 trial (crop {window}) median {np.median(seconds[mode]):.3f} s "
            f"(best {min(seconds[mode]):.3f} s, {len(seconds[mode])} runs; set_pose {np.median(posing[mode]):.3f} s "
            f"of it), {rays[mode]:,} rays per trial"
        )
    ratio = np.median(seconds["adaptive"]) / np.median(seconds["full"])
    rendering = [np.median(np.subtract(seconds[m], posing[m])) for m in ("adaptive", "full")]
    print(
        f"adaptive / full: wall {ratio:.3f} (median; renders alone {rendering[0] / rendering[1]:.3f}), "
        f"rays 1/{rays['full'] / rays['adaptive']:.2f}"
    )
    worst_linear, worst_dn, differing = 0.0, 0, 0
    for key, full in images["full"].items():
        adaptive = images["adaptive"][key]
        worst_linear = max(worst_linear, float(np.max(np.abs(adaptive - full))))
        differing += int(np.count_nonzero(adaptive != full))
        dn = [to_digital(im, rig.sensor, np.random.default_rng(0)).astype(np.int64) for im in (full, adaptive)]
        worst_dn = max(worst_dn, int(np.max(np.abs(dn[0] - dn[1]))))
    step = 1.0 / (rig.sensor.exposure * (2**rig.sensor.bit_depth - 1))  # one DN, in linear units
    print(
        f"pixels: {differing} of {sum(im.size for im in images['full'].values())} differ; max |linear| "
        f"{worst_linear:.3g} (one 12-bit step {step:.3g}); max |DN| {worst_dn} (noise-free sensor)"
    )
    d = draw_trial(component, rig, commanded, trial_rng(0, 0))
    adaptive = renderers["adaptive"]
    adaptive.set_pose(part_to_axis(d.grip, d.true_angles_rad[3], d.runout_mm[3]))
    frame = adaptive.render(None, 3)
    x0, y0, w, h = window
    same = np.array_equal(adaptive.render(window, 3), frame[y0 : y0 + h, x0 : x0 + w])
    print(f"adaptive crop == adaptive full frame on the crop: {same}")
    for mode in ("full", "adaptive"):
        result = measure(load_rig("default"), RenderSettings(64, sampling=mode), variant=args.variant)
        print(
            f"check-render {mode:>8}: bias L {result['bias_px'].get('left', float('nan')):+.5f} "
            f"R {result['bias_px'].get('right', float('nan')):+.5f} px, std {result['std_px']:.5f} px, "
            f"{result['rays']:,} rays, {result['render_s']:.2f} s"
        )


def launch_cost(args) -> None:
    """An adaptive 8-view DP15 trial's ray launches: one per pass and view, or one per pass."""
    import drjit as dr  # deferred: the trial's kernel history (drjit comes with mitsuba)

    component, rig = load_component("dp15"), load_rig("default")
    window = crop_window(component, rig)
    renderer = MitsubaRenderer(
        describe_scene(component, rig), RenderSettings(args.spp, sampling="adaptive"), args.variant
    )
    renderer.set_pose(part_to_axis(GripPose(0, 0, 0), 0.0))
    renderer.render(window, 0)  # compile
    calls, trace = [], renderer._trace_pixels
    renderer._trace_pixels = lambda *call: calls.append(call) or trace(*call)  # record, then trace
    d = draw_trial(component, rig, np.deg2rad(rig.shooting.angles_deg), trial_rng(0, 0))
    poses = [part_to_axis(d.grip, angle, d.runout_mm[k]) for k, angle in enumerate(d.true_angles_rad)]
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()  # (empties it)
    start = time.perf_counter()
    for k, pose in enumerate(poses):
        renderer.set_pose(pose)
        renderer.render(window, k)
    seconds = time.perf_counter() - start
    kernels = dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    print(f"adaptive trial (crop {window}): {seconds:.3f} s, {len(calls)} calls of _trace_pixels")
    jit = [k for k in kernels if "hash" in k]  # the traced kernels (the rest: memsets, reductions, uploads)
    compiled = [k for k in jit if not k["cache_hit"]]
    build_ms = sum(k["codegen_time"] + k["backend_time"] for k in compiled)
    types = collections.Counter(str(k["type"]).split(".")[-1] for k in kernels)
    print(
        f"  drjit launches: {dict(types)}, {len({k['hash'] for k in jit})} distinct JIT "
        f"kernels, {len(compiled)} compiled ({build_ms:.1f} ms), codegen of the cached "
        f"{sum(k['codegen_time'] for k in jit if k['cache_hit']):.1f} ms, "
        f"execution {sum(k.get('execution_time', 0.0) for k in kernels):.1f} ms"
    )
    renderer._trace_pixels = trace

    def median_s(run) -> float:
        seconds = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            run()
            seconds.append(time.perf_counter() - start)
        return float(np.median(seconds))

    def separate(group):
        for u, v, samples, seed, *reduce in group:
            trace(u, v, samples, seed, *reduce)

    def together(group):
        u, v = (np.concatenate([call[i] for call in group]) for i in (0, 1))
        trace(u, v, *group[0][2:])

    for name, group in (("first pass", calls[0::2]), ("second pass", calls[1::2])):
        rays = sum(len(call[0]) * len(call[2]) for call in group)
        apart, joined = median_s(lambda g=group: separate(g)), median_s(lambda g=group: together(g))
        print(
            f"{name:>12}: {rays:,} rays; 8 launches {apart:.3f} s, 1 launch {joined:.3f} s "
            f"({joined / apart:.2f}); {apart / rays * 1e9:.0f} ns a ray"
        )

    def mark_all():
        for pose in poses:
            renderer.set_pose(pose)
            renderer._marks(renderer._widened(window, 1))  # as render marks a crop without diffraction

    print(f"edge marks: {median_s(mark_all):.3f} s a trial")
    empty = median_s(lambda: trace(np.array([window[0]]), np.array([window[1]]), np.arange(2), 0))
    print(f"empty launch (1 pixel, 2 samples): {empty * 1e3:.2f} ms")
    u, v, first = calls[0][:3]  # view 0's first pass: its grid and the first-pass samples
    every = slice(None, None, args.spp // len(first))  # as many rays at the full count as in the first pass
    for name, pixels, samples in (
        ("first-pass samples", slice(None), first),
        ("full count", every, np.arange(args.spp)),
    ):
        rays = len(u[pixels]) * len(samples)
        seconds = median_s(lambda p=pixels, s=samples: trace(u[p], v[p], s, 0))
        print(f"{name:>20} on view 0's grid: {seconds / rays * 1e9:.0f} ns a ray ({rays:,} rays)")


def compare_psf(args) -> None:
    """Renders of an 8-view DP15 trial at f/8 with and without diffraction, side by side, alternating."""
    from rig.core import OpticsSpec

    component = load_component("dp15")
    if args.rig is None:
        base = load_rig("default")
        lens = base.camera.model_copy(update={"f_number": 8.0})
        rigs = {
            "no psf": base.model_copy(update={"camera": lens}),
            "psf": base.model_copy(update={"camera": lens, "optics": OpticsSpec(diffraction=True)}),
        }
    else:
        base = load_rig(args.rig)
        rigs = {
            name: base.model_copy(update={"optics": base.optics.model_copy(update={"diffraction": on})})
            for name, on in (("no psf", False), ("psf", True))
        }
    commanded = np.deg2rad(base.shooting.angles_deg)
    window = crop_window(component, base)
    for sampling in [args.sampling] if args.sampling else ("full", "adaptive"):
        renderers = {}
        for name, rig in rigs.items():
            start = time.perf_counter()
            renderers[name] = MitsubaRenderer(
                describe_scene(component, rig), RenderSettings(args.spp, sampling=sampling), args.variant, verbose=False
            )
            renderers[name].set_pose(part_to_axis(GripPose(0, 0, 0), 0.0))
            renderers[name].render(window, 0)  # compile
            print(f"{sampling:>8} {name:>6}: scene load and first render {time.perf_counter() - start:.2f} s")
        seconds = {name: [] for name in renderers}
        rays = dict.fromkeys(renderers, 0)
        for repeat in range(args.repeats):
            order = list(renderers) if repeat % 2 == 0 else list(renderers)[::-1]
            for t in range(args.trials):
                d = draw_trial(component, base, commanded, trial_rng(0, t))
                for name in order:
                    renderer = renderers[name]
                    renderer.rays_traced = 0
                    start = time.perf_counter()
                    for k, angle in enumerate(d.true_angles_rad):
                        renderer.set_pose(part_to_axis(d.grip, angle, d.runout_mm[k]))
                        renderer.render(window, 1000 * t + k)
                    seconds[name].append(time.perf_counter() - start)
                    rays[name] = renderer.rays_traced
        for name in renderers:
            print(
                f"{sampling:>8} {name:>6}: 8-view DP15 trial (crop {window}) median {np.median(seconds[name]):.3f} s "
                f"(best {min(seconds[name]):.3f} s, {len(seconds[name])} runs), {rays[name]:,} rays per trial"
            )
        ratio = pair_stats(seconds["psf"], seconds["no psf"])
        per_ray = ratio["ratio"] * rays["no psf"] / rays["psf"]
        print(
            f"{sampling:>8} psf / no psf: wall {ratio['ratio']:.3f} (ratio of the medians; per-trial ratios "
            f"{ratio['ratio_min']:.3f}-{ratio['ratio_max']:.3f}, IQR {ratio['ratio_q1']:.3f}-{ratio['ratio_q3']:.3f}), "
            f"rays {rays['psf'] / rays['no psf']:.3f}, time per ray {per_ray:.3f}"
        )


BACKLIGHT_VARIANTS = {
    "uniform": {},
    "fall-off 5 %": {"falloff_at_corner": 0.05},
    "fall-off 20 %": {"falloff_at_corner": 0.2},
    "texture 1 %, 2 mm": {"texture_amplitude": 0.01},
    "texture 3 %, 0.5 mm": {"texture_amplitude": 0.03, "texture_scale_mm": 0.5},
    "cos4 vignetting": "cos4",
    "glare 1 %": {"veiling_glare_fraction": 0.01},
    "glare 3 %": {"veiling_glare_fraction": 0.03},
    "all: 5 %, 1 %, cos4, glare 2 %": {
        "falloff_at_corner": 0.05,
        "texture_amplitude": 0.01,
        "veiling_glare_fraction": 0.02,
        "cos4": True,
    },
}


def backlight_bias(args) -> None:
    """The pipeline's edge residuals on rendered rows under each backlight variant."""
    from pipeline.edges import EdgeOptions, normalise, profile_edges
    from rig.core import BacklightSpec, OpticsSpec
    from rig.sim import Camera, background_dn, edge_u_at_row, illuminate, view_truth

    component, rig = load_component("table1-4pin"), _quiet(load_rig("default"))
    camera = Camera.from_spec(rig)
    renderer = MitsubaRenderer(describe_scene(component, rig), RenderSettings(args.spp), args.variant)
    x0, _, w, _ = crop_window(component, rig)
    y0, rows = 468, 24
    views = []
    for angle in (0.0, 40.0, 100.0, 230.0):
        renderer.set_pose(part_to_axis(GripPose(0, 0, 0), np.deg2rad(angle)))
        linear = renderer.render((x0, y0, w, rows), int(angle))
        truth = view_truth(camera, component, GripPose(0, 0, 0), rig.grip.tip_y_mm, np.deg2rad(angle), (0.0, 0.0))
        edges = [
            [edge_u_at_row(t["silhouette_lines_uv"][s], y0 + j + 0.5) for j in range(rows)]
            for t in truth
            for s in range(2)
        ]
        views.append((linear, np.array(edges)))
    background = background_dn(rig.sensor)
    for name, variant in BACKLIGHT_VARIANTS.items():
        fields = dict(variant) if isinstance(variant, dict) else {}
        cos4 = variant == "cos4" or bool(fields.pop("cos4", False))
        lit = rig.model_copy(update={"backlight": BacklightSpec(**fields), "optics": OpticsSpec(vignetting_cos4=cos4)})
        residuals, per_edge = [], []
        for linear, truth_u in views:
            dn = to_digital(illuminate(linear, lit, (x0, y0, w, rows)), lit.sensor, np.random.default_rng(0))
            found = profile_edges(normalise(dn, lit.sensor.black_level_dn, background), EdgeOptions())
            u = found.position_px + x0
            for e in range(len(truth_u)):
                errors = []
                for j in range(rows):
                    near = found.profile == j
                    if not near.any():
                        continue
                    k = np.argmin(np.abs(u[near] - truth_u[e, j]))
                    gap = np.min(np.abs(np.delete(truth_u[:, j], e) - truth_u[e, j]))
                    if abs(u[near][k] - truth_u[e, j]) < 1.0 and gap > 12:  # isolated edges only
                        errors.append(u[near][k] - truth_u[e, j])
                if errors:
                    residuals += errors
                    per_edge.append(np.mean(errors))
        print(
            f"{name:>32}: bias {np.mean(residuals):+.4f} px, max |edge bias| {np.max(np.abs(per_edge)):.4f} px, "
            f"std {np.std(residuals):.4f} px ({len(per_edge)} edges, {len(residuals)} rows)"
        )


if __name__ == "__main__":
    main()
