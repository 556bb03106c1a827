"""``rig validate``: the whole chain on rendered trials, scored, beside analytic mode and paper 001.

:func:`validate_payload` renders (or resumes) a dataset at the chosen commanded angles, runs every
pose estimator and the envelope of paper 001 on its images (never its truth), scores them against
truth.json (writing ``estimates-METHOD.json`` and ``score.json`` into the folder, as ``rig estimate``
and ``rig score`` would, so ``rig report`` opens it), and runs analytic mode on the same seed.  The
envelope runs twice: exact polygons with the joint fit's angles (the headline, ``methods`` ->
``envelope``) and exact polygons with the commanded angles (``methods`` -> ``envelope_commanded``).
:func:`format_tables` prints paper 001's Table 2 (pitch error) and Table 3 (time per stage) beside
ours.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from rig.core import (
    PAPER_TABLE2_MM,
    PAPER_TABLE3_MS,
    UsageError,
    check_fits,
    load_component,
    load_rig,
    software_versions,
    write_json_atomic,
)
from rig.evaluate import (
    ESTIMATORS,
    HEADLINE_ENVELOPE,
    abs_stats,
    estimate_dataset,
    estimate_envelope_dataset,
    estimates_path,
    layout_of,
    pitch_errors,
    score_dataset,
    score_envelope,
    score_estimates,
)
from rig.render import render_dataset
from rig.sim import Scenario, commanded_angles

from ._analytic import run_cell

__all__ = [
    "ENVELOPE_RUNS",
    "feature_noise_px",
    "stage_times_ms",
    "abs_pitch_error_mm",
    "validate_payload",
    "format_tables",
]

# (key in methods, envelope, angle source); the first is the headline
ENVELOPE_RUNS = (
    ("envelope", HEADLINE_ENVELOPE["envelope"], HEADLINE_ENVELOPE["angles"]),
    ("envelope_commanded", HEADLINE_ENVELOPE["envelope"], "commanded"),
)

# what a method's entry carries of its score (rig.cli's format_failures reads the last three)
_SCORE_KEYS = (
    "max_error_mm",
    "max_error_y_mm",
    "failures",
    "failed",
    "per_pin",
    "trials",
    "failure_reasons",
    "degraded",
)


def feature_noise_px(folder: Path, estimates: dict) -> np.ndarray:
    """(2,) std of the measured tip features minus their truth (u, v), px, over valid observations."""
    truth = json.loads((folder / "truth.json").read_text())
    diffs = []
    for t, tt in zip(estimates["trials"], truth["trials"]):
        obs = np.asarray(t["tips_uv"], float)
        exact = np.array([[p["tip_center_uv"] for p in v["pins"]] for v in tt["views"]])
        diffs.append((obs - exact)[np.asarray(t["valid"], bool)])
    d = np.concatenate(diffs)
    return d.std(axis=0, ddof=1)


def _mean_or_none(values) -> float | None:
    v = np.asarray([x for x in values if x is not None], float)
    return float(v.mean()) if len(v) else None


def stage_times_ms(estimates: dict) -> dict:
    """Paper 001's Table 3 for envelope estimates: means over trials, ms.

    ``edges_ms_per_image`` (normalising and line-L edges; with fitted angles the whole feature
    extraction), ``fit_ms`` (the joint fit; None with commanded angles), ``envelope_ms`` (regions,
    inscribed circles and corrections: the paper's envelope and pin-centre columns together) and
    ``total_ms`` (all images' edges + fit + envelope, image reading excluded)."""
    trials = estimates["trials"]
    return {
        "edges_ms_per_image": _mean_or_none(t["edges_ms_per_image"] for t in trials),
        "fit_ms": _mean_or_none(t["fit_ms"] for t in trials),
        "envelope_ms": _mean_or_none(t["envelope_ms"] for t in trials if t["centres_xz_mm"] is not None),
        "total_ms": _mean_or_none(t["total_ms"] for t in trials),
    }


def abs_pitch_error_mm(estimates: dict, layout, pitch_mm: float | None) -> dict:
    """|e| = |k - pitch| over every trial's adjacent pairs, mm: mean, std, max, min, n ({"n": 0} when
    the part has no two pins in a row or no centres)."""

    e = (
        [
            pitch_errors(layout, np.asarray(t["centres_xz_mm"], float), pitch_mm)
            for t in estimates["trials"]
            if t["centres_xz_mm"] is not None
        ]
        if pitch_mm is not None
        else []
    )
    return abs_stats(np.abs(np.concatenate(e))) if e else {"n": 0}


def validate_payload(
    component_name, rig_name, trials, out, seed=0, spp=None, angles=None, progress=True, pin_sections="round"
) -> dict:
    """Render, estimate with every pose method and the envelope, score; and the analytic figures of the same trials.

    Parameters
    ----------
    component_name : str
        A component name in scenes/components (``table1-4pin``, ``dp15``) or a path to its TOML.
    rig_name : str
        A rig name in scenes/rigs (``default``) or a path.
    trials : int
        Trials to render and estimate, at least 2.
    out : str or os.PathLike
        The dataset folder (new, or one holding the same dataset, which is resumed); the
        estimates of every method and ``score.json`` (:func:`rig.evaluate.score_dataset`) are
        written into it.
    seed : int, optional
        The run's seed (the analytic figures use the same trials).
    spp : int, optional
        Samples per pixel (default: the rig's ``[render]`` spp).
    angles : str, optional
        The commanded angles: ``paper``, ``auto``, ``auto-crb`` or a comma list, deg, or None
        for the rig's ``[shooting] angles_deg`` (:func:`rig.sim.commanded_angles`).
    progress : bool, optional
        Show the render's progress bar on stderr (default true).
    pin_sections : {"round", "spec"}, optional
        What the pipeline is told of the pins' sections (:func:`rig.evaluate.part_model`,
        :func:`rig.evaluate.layout_of`; default ``round``, the round model).

    Returns
    -------
    dict
        The JSON of ``rig validate``: the run (``component``, ``rig``, ``trials``, ``seed``,
        ``dataset``, ``commanded_deg``, ``angle_error_deg``, ``pin_sections``), ``feature_noise_px`` (u, v) and
        ``matched_noise_um``, ``methods`` per pose method (max_error_mm, max_error_y_mm, failures,
        failed, per_pin; mm) and ``envelope`` / ``envelope_commanded`` (those, plus settings,
        pitch_mm, pitch_error_mm and abs_pitch_error_mm, correction_error and
        correction_error_rigid, stage_ms), ``analytic`` and ``analytic_rig_noise`` for the pose
        methods, ``ms_per_part`` (median) and ``software``.

    Raises
    ------
    rig.core.UsageError
        Fewer than 2 trials, or angles :func:`rig.sim.commanded_angles` refuses.
    rig.core.SpecError
        A spec that cannot be loaded, or a part that does not fit the image.
    rig.core.DatasetError
        A folder that holds something else (:class:`rig.core.FolderOccupiedError`), or a stored
        image that fails its checksum.
    ValueError
        No usable Mitsuba variant.

    Examples
    --------
    Renders with Mitsuba and runs every method (minutes);
    ``rig validate --component table1-4pin --trials 30 --out outputs/demo-4pin --json outputs/demo.json``
    runs it and prints :func:`format_tables`::

        from rig.harness import format_tables, validate_payload

        payload = validate_payload("table1-4pin", "default", 30, "outputs/demo-4pin")
        {m: s["max_error_mm"] for m, s in payload["methods"].items()}  # mm
        print(format_tables(payload["methods"]))
    """

    if trials < 2:
        raise UsageError(f"trials must be at least 2, got {trials}")
    component, rig = load_component(component_name), load_rig(rig_name)
    check_fits(component, rig)
    out = Path(out)
    commanded = commanded_angles(angles, component, rig)
    layout = layout_of(component)
    render_dataset(
        component,
        rig,
        out,
        trials=trials,
        commanded_deg=commanded,
        seed=seed,
        spp=spp,
        progress=progress,
        software=software_versions(),
    )
    truth = json.loads((out / "truth.json").read_text())
    methods, timing = {}, {}
    for m in ESTIMATORS:
        # a killed run resumes from its checkpoint
        est = estimate_dataset(out, m, pin_sections=pin_sections, out=estimates_path(out, m))
        s = score_estimates(est, truth)
        methods[m] = {k: s[k] for k in _SCORE_KEYS}
        timing[m] = est["median_ms_per_part"]
    noise_source = est
    for key, envelope, source in ENVELOPE_RUNS:
        # the headline run is what `rig score` reads
        est = estimate_envelope_dataset(
            out,
            envelope,
            source,
            pin_sections=pin_sections,
            out=estimates_path(out, "envelope") if key == "envelope" else None,
        )
        s = score_envelope(est, truth, layout)
        methods[key] = {
            k: s[k]
            for k in (
                "settings",
                *_SCORE_KEYS,
                "pitch_mm",
                "pitch_error_mm",
                "correction_error",
                "correction_error_rigid",
            )
        }
        methods[key]["abs_pitch_error_mm"] = abs_pitch_error_mm(est, layout, s["pitch_mm"])
        methods[key]["stage_ms"] = stage_times_ms(est)
        timing[key] = est["median_ms_per_part"]
    # the folder as rig score leaves it, so that rig report opens it
    write_json_atomic(out / "score.json", score_dataset(out))
    sigma = feature_noise_px(out, noise_source)
    pitch_um = rig.camera.pixel_pitch_um
    pin_names = [p.name for p in component.pins]
    # analytic mode on the same seed at the rendered commanded angles (not the rig's): trial t has
    # the same grip, angles and runout as rendered trial t
    analytic = {}
    for label, scenario in (
        (
            "analytic",
            Scenario.from_specs(component, rig, noise_um=float(3 * sigma.mean() * pitch_um), quantisation_px=0.0),
        ),
        ("analytic_rig_noise", Scenario.from_specs(component, rig)),
    ):
        scenario = dataclasses.replace(scenario, commanded_deg=tuple(commanded))
        analytic[label] = {}
        for m in ESTIMATORS:
            s = run_cell(scenario, m, trials, seed).summary(pin_names)
            analytic[label][m] = {
                "max_error_mm": s["max_error_mm"],
                "max_error_y_mm": s["max_error_y_mm"],
                "failures": 0,
            }
    return {
        "component": component.name,
        "rig": rig.name,
        "trials": trials,
        "seed": seed,
        "dataset": str(out),
        "commanded_deg": commanded,
        "angle_error_deg": rig.shaft.amplitude_deg,
        "pin_sections": pin_sections,
        "feature_noise_px": sigma.tolist(),
        "matched_noise_um": float(3 * sigma.mean() * pitch_um),
        "methods": methods,
        "analytic": analytic["analytic"],
        "analytic_rig_noise": analytic["analytic_rig_noise"],
        "ms_per_part": timing,
        "software": software_versions(),
    }


def _cell(v, fmt: str, width: int) -> str:
    return f"{'-' if v is None else format(v, fmt):>{width}}"


def format_tables(methods: dict) -> str:
    """Paper 001's Table 2 (pitch error, mm) and Table 3 (time per stage, ms) beside the envelope runs'.

    Parameters
    ----------
    methods : dict
        :func:`validate_payload`'s ``methods``: the envelope runs of :data:`ENVELOPE_RUNS` are read
        (``settings``, ``pitch_mm``, ``pitch_error_mm``, ``abs_pitch_error_mm``, ``stage_ms``,
        ``correction_error``); the pose methods are ignored.

    Returns
    -------
    str
        The tables, one line each, indented by two spaces.

    Examples
    --------
    >>> from rig.harness import format_tables
    >>> run = {"settings": {"envelope": "exact", "angles": "fitted"}, "pitch_mm": 2.77,
    ...        "pitch_error_mm": {"mean": 0.0004, "std": 0.003, "max": 0.008, "min": -0.007, "n": 390},
    ...        "abs_pitch_error_mm": {"mean": 0.0025, "std": 0.002, "max": 0.008, "min": 0.0001, "n": 390},
    ...        "stage_ms": {"edges_ms_per_image": 1.2, "fit_ms": 3.4, "envelope_ms": 9.1, "total_ms": 22.0},
    ...        "correction_error": {"x_mm": {"n": 0}, "z_mm": {"n": 0}, "theta_deg": {"n": 0}}}
    >>> print(format_tables({"envelope": run}))
      Table 2, pitch error e = k - 2.77 mm over adjacent pins in a row, mm (390 pairs; the paper's sign
      convention is not stated, so ours is shown signed and as |e|)
                                               mean      std      max      min
      paper 001: DP15, hardware              0.0091   0.0053   0.0152   0.0015
      exact, fitted angles: e               +0.0004   0.0030  +0.0080  -0.0070
      exact, fitted angles: |e|              0.0025   0.0020   0.0080   0.0001
      Table 3, time per part, ms (means over trials; ours: Python on this machine, image reading excluded;
      our envelope includes the pin centres; with fitted angles edges/img is the whole feature
      extraction, tips included)
                                           edges/img  envelope   centres       fit     total
      paper 001: DP15, C++, i5-5200U           6.834    83.235     5.284         -   143.191
      exact, fitted angles                     1.200     9.100     incl.     3.400    22.000
    """
    runs = [(key, methods[key]) for key, *_ in ENVELOPE_RUNS if key in methods]
    pitch = next((s["pitch_mm"] for _, s in runs if s["pitch_mm"] is not None), None)
    lines = []
    if pitch is None:
        lines.append("  Table 2 (pitch error): not defined, no two pins of this part share a row")
    else:
        n = max(s["pitch_error_mm"].get("n", 0) for _, s in runs)
        lines.append(
            f"  Table 2, pitch error e = k - {pitch:g} mm over adjacent pins in a row, mm "
            f"({n} pairs; the paper's sign convention is not stated, so ours is shown signed and as |e|)"
        )
        lines.append(f"  {'':<36}{'mean':>9}{'std':>9}{'max':>9}{'min':>9}")
        lines.append(
            f"  {'paper 001: DP15, hardware':<36}"
            + "".join(f"{PAPER_TABLE2_MM[k]:9.4f}" for k in ("mean", "std", "max", "min"))
        )
        for _, s in runs:
            label = f"{s['settings']['envelope']}, {s['settings']['angles']} angles"
            for name, stats, fmt in (
                (f"{label}: e", s["pitch_error_mm"], "+9.4f"),
                (f"{label}: |e|", s["abs_pitch_error_mm"], "9.4f"),
            ):
                lines.append(
                    f"  {name:<36}"
                    + "".join(
                        _cell(stats.get(k), fmt if k != "std" else "9.4f", 9) for k in ("mean", "std", "max", "min")
                    )
                )
    lines.append(
        "  Table 3, time per part, ms (means over trials; ours: Python on this machine, image reading excluded; "
        "our envelope includes the pin centres; with fitted angles edges/img is the whole feature "
        "extraction, tips included)"
    )
    lines.append(f"  {'':<36}{'edges/img':>10}{'envelope':>10}{'centres':>10}{'fit':>10}{'total':>10}")
    p = PAPER_TABLE3_MS
    lines.append(
        f"  {'paper 001: DP15, C++, i5-5200U':<36}{p['edges_ms_per_image']:10.3f}{p['envelope_ms']:10.3f}"
        f"{p['centres_ms']:10.3f}{'-':>10}{p['total_ms']:10.3f}"
    )
    for _, s in runs:
        t = s["stage_ms"]
        label = f"{s['settings']['envelope']}, {s['settings']['angles']} angles"
        lines.append(
            f"  {label:<36}{_cell(t['edges_ms_per_image'], '.3f', 10)}{_cell(t['envelope_ms'], '.3f', 10)}"
            f"{'incl.':>10}{_cell(t['fit_ms'], '.3f', 10)}{_cell(t['total_ms'], '.3f', 10)}"
        )
    for _, s in runs:
        c = s["correction_error"]
        if c["x_mm"].get("n"):
            lines.append(
                f"  correction (eq. 18) max |error|, {s['settings']['angles']} angles: "
                f"x {c['x_mm']['max_abs']:.4f} mm, z {c['z_mm']['max_abs']:.4f} mm, "
                f"theta {c['theta_deg']['max_abs']:.4f} deg"
            )
    return "\n".join(lines)
