"""``rig budget``: every error source of a rig alone at its level, all off, and all together, on the same trials.

A source is one entry of :data:`SOURCES`: a name, a one-line description, the modes whose trials
it changes, and ``off``, a function of ``(component, rig)`` that returns the pair with that source
at its ideal (its off or zero value) and everything else as given.  :func:`ideal_specs` applies
every source's ``off``; :func:`source_specs` applies every other source's ``off``, so the pair
has that source alone at the rig's level.  Given a mode, both turn off only the sources that act on
that mode's trials: the fields of the others keep the rig's values, since an estimator may read
them (the MAP fit's image-noise prior is ``[image] noise_um`` in rendered mode too).  The sources
own disjoint spec fields; a field no source owns (the geometry, the exposure, the bit depth, the
samples per pixel) stays at the rig's value in every cell.  Adding a source is adding an entry.

The plausibility checks of the fits (:func:`rig.evaluate.angle_check`,
:func:`rig.evaluate.volume_check`) read the machine's stated tolerances, not the drawn levels: the
gripper's placement tolerance, the bearing's runout, the drive's amplitude, the leads' bend
tolerance.  A source's ``off`` zeroes only its drawn fields; :func:`stated_specs` first writes
every stated tolerance out at its value in the pair as given (a field left at None takes the
drawn level's), so every cell, the ideal and all-together ones too, is checked by the same limits
(an exact grip's cell does not refuse a bent lead its tolerance allows).  A source whose effect a
check allows for must keep such a twin apart from its drawn level; the other sources (the axis,
the distortion, the sensor, the optics, the backlight, the lead sections and finish) are read by
no check.

:func:`run_budget` writes the cells' specs as TOML into ``DIR/specs/`` and a sweep file
``DIR/sweep.toml`` (one ``[[cells]]`` per source that is not already ideal in the rig, plus
``ideal`` and ``all``, drawn with ``draws = "sweep"`` so every cell sees trial t of the budget's
seed), runs it with :func:`rig.sweep.run_sweep` into ``DIR/sweep/`` (Dask, per-trial results,
resumable), then reads its ``cells.json`` into the budget: per source the headline figures of
every method (pose: ``max_error_mm``; envelope: |pitch error| mean, std, max), the root-sum-square
of the single sources beside the all-together figure, ranked, as ``DIR/budget.json``,
``DIR/budget.csv`` and the bar chart ``DIR/budget.png``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rig.core import (
    COLOURS,
    ComponentSpec,
    RigSpec,
    SpecError,
    SweepError,
    UsageError,
    check_fits,
    figure_png,
    load_component,
    load_rig,
    pyplot,
    write_bytes_atomic,
    write_json_atomic,
)
from rig.evaluate import ESTIMATORS

from ._run import run_sweep
from ._spec import load_sweep

__all__ = [
    "Source",
    "SOURCES",
    "stated_specs",
    "ideal_specs",
    "source_specs",
    "toml_text",
    "budget_metrics",
    "run_budget",
    "budget_chart_png",
]

Specs = tuple[ComponentSpec, RigSpec]


def _set(rig: RigSpec, table: str, **fields) -> RigSpec:
    """The rig with ``fields`` of one table replaced (validated again)."""
    data = rig.model_dump()
    data[table].update(fields)
    return RigSpec.model_validate(data)


def _pins(component: ComponentSpec, **fields) -> ComponentSpec:
    """The part with ``fields`` of every pin replaced (validated again)."""
    data = component.model_dump()
    for pin in data["pins"]:
        pin.update(fields)
    return ComponentSpec.model_validate(data)


def _sensor_noise_off(component: ComponentSpec, rig: RigSpec) -> Specs:
    emva = rig.sensor.emva
    if emva is None:
        return component, _set(rig, "sensor", shot_noise=False, read_noise_e=0.0)
    return component, _set(rig, "sensor", shot_noise=False, emva={**emva.model_dump(), "dark_noise_e": 0.0})


def _sensor_pattern_off(component: ComponentSpec, rig: RigSpec) -> Specs:
    emva = rig.sensor.emva
    if emva is None:
        return component, rig
    off = {"dsnu_e": 0.0, "prnu_percent": 0.0, "hot_pixel_fraction": 0.0, "hot_pixel_dark_e": 0.0}
    return component, _set(rig, "sensor", emva={**emva.model_dump(), **off})


@dataclass(frozen=True)
class Source:
    """One error source of the budget.

    ``off(component, rig)`` returns the pair with this source at its ideal and everything else as
    given; ``modes`` are the modes whose trials the source changes (``analytic``, ``rendered``).
    """

    name: str
    description: str
    modes: tuple[str, ...]
    off: Callable[[ComponentSpec, RigSpec], Specs]


BOTH = ("analytic", "rendered")


SOURCES: tuple[Source, ...] = (
    Source(
        "shaft",
        "shaft angle errors: [shaft] model and amplitude_deg (the belt's terms scale with it); off: amplitude 0",
        BOTH,
        lambda c, r: (c, _set(r, "shaft", amplitude_deg=0.0)),
    ),
    Source(
        "runout",
        "radial runout of the shaft: [runout] amplitude_um; off: 0",
        BOTH,
        lambda c, r: (c, _set(r, "runout", amplitude_um=0.0)),
    ),
    Source(
        "grip",
        "coarse grip: [grip] offset_mm and rotation_deg of the part on the axis; off: both 0",
        BOTH,
        lambda c, r: (c, _set(r, "grip", offset_mm=0.0, rotation_deg=0.0)),
    ),
    Source(
        "axis_tilt",
        "true tilt of the rotation axis: [axis] tilt_deg (the calibration knows it); off: (0, 0)",
        BOTH,
        lambda c, r: (c, _set(r, "axis", tilt_deg=(0.0, 0.0))),
    ),
    Source(
        "axis_calibration",
        "error of the axis-tilt calibration: [axis] calibration_error_deg; off: (0, 0)",
        BOTH,
        lambda c, r: (c, _set(r, "axis", calibration_error_deg=(0.0, 0.0))),
    ),
    Source(
        "image_noise",
        "analytic image errors: [image] noise_um and quantisation_px; off: both 0",
        ("analytic",),
        lambda c, r: (c, _set(r, "image", noise_um=0.0, quantisation_px=0.0)),
    ),
    Source(
        "sensor_noise",
        "temporal sensor noise: [sensor] shot_noise and read_noise_e (or [sensor.emva] dark_noise_e); off: none",
        ("rendered",),
        _sensor_noise_off,
    ),
    Source(
        "sensor_pattern",
        "fixed sensor patterns: [sensor.emva] dsnu_e, prnu_percent, hot pixels; off: none",
        ("rendered",),
        _sensor_pattern_off,
    ),
    Source(
        "distortion",
        "lens distortion and its calibration: [sensor] distortion, calibration_distortion, "
        "calibration_includes_distortion; off: a distortion-free lens known to be one",
        BOTH,
        lambda c, r: (
            c,
            _set(
                r,
                "sensor",
                distortion=(0.0,) * 5,
                calibration_includes_distortion=True,
                calibration_distortion=None,
            ),
        ),
    ),
    # a diffraction PSF needs the aperture that also defocuses: one source, a pinhole when off
    Source(
        "aperture",
        "the lens's aperture: thin-lens defocus ([camera] f_number, focus_distance_mm) and its diffraction "
        "([optics] diffraction, wavelength); off: a pinhole, f_number 0, no diffraction",
        ("rendered",),
        lambda c, r: (c, _set(_set(r, "optics", diffraction=False), "camera", f_number=0.0)),
    ),
    Source(
        "vignetting",
        "irradiance fall-off: [optics] vignetting_cos4 and [backlight] falloff_at_corner; off: a flat field",
        ("rendered",),
        lambda c, r: (c, _set(_set(r, "optics", vignetting_cos4=False), "backlight", falloff_at_corner=0.0)),
    ),
    Source(
        "backlight_texture",
        "the diffuser's mottle: [backlight] texture_amplitude; off: 0",
        ("rendered",),
        lambda c, r: (c, _set(r, "backlight", texture_amplitude=0.0)),
    ),
    Source(
        "glare",
        "veiling glare: [backlight] veiling_glare_fraction; off: 0",
        ("rendered",),
        lambda c, r: (c, _set(r, "backlight", veiling_glare_fraction=0.0)),
    ),
    Source(
        "bent_pins",
        "leads bent from their roots: the part's tilt_bound_deg; off: straight pins",
        BOTH,
        lambda c, r: (_pins(c, tilt_bound_deg=0.0), r),
    ),
    Source(
        "pin_sections",
        "lead diameter tolerance and out-of-round leads: the part's diameter_tolerance_mm, out_of_round_ratio; "
        "off: nominal round pins",
        ("rendered",),
        lambda c, r: (_pins(c, diameter_tolerance_mm=0.0, out_of_round_ratio=1.0), r),
    ),
    Source(
        "shiny_leads",
        "tin-plated leads reflecting the backlight: the part's finish and roughness_alpha; off: black pins",
        ("rendered",),
        lambda c, r: (_pins(c, finish="black", roughness_alpha=0.0), r),
    ),
)


def _source(name: str) -> Source:
    for s in SOURCES:
        if s.name == name:
            return s
    raise UsageError(f"no error source '{name}' (choose from {', '.join(s.name for s in SOURCES)})")


def _in(mode: str | None) -> list[Source]:
    return [s for s in SOURCES if mode is None or mode in s.modes]


def stated_specs(component: ComponentSpec, rig: RigSpec) -> Specs:
    """The pair with every stated tolerance the plausibility checks read written out (None: the
    drawn level's value), so that turning a source off leaves the checks' limits as they are.

    Parameters
    ----------
    component : rig.core.ComponentSpec
    rig : rig.core.RigSpec

    Returns
    -------
    (ComponentSpec, RigSpec)
        The pins' ``bend_tolerance_deg``; the rig's ``[grip] placement_tolerance_mm``,
        ``placement_tolerance_deg``, ``[runout] tolerance_um`` and ``[shaft] tolerance_deg``.

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.sweep import stated_specs
    >>> part, rig = stated_specs(load_component("table1-2pin"), load_rig("default"))
    >>> rig.grip.placement_tolerance_mm, rig.runout.tolerance_um, rig.shaft.tolerance_deg
    (1.0, 5.0, 0.5)
    >>> part.pins[0].bend_tolerance_deg
    0.0
    """
    offset_mm, rotation_deg = rig.grip.stated_tolerance
    rig = _set(rig, "grip", placement_tolerance_mm=offset_mm, placement_tolerance_deg=rotation_deg)
    rig = _set(_set(rig, "runout", tolerance_um=rig.runout.stated_um), "shaft", tolerance_deg=rig.shaft.stated_deg)
    data = component.model_dump()
    for pin, spec in zip(data["pins"], component.pins):
        pin["bend_tolerance_deg"] = spec.stated_bend_deg
    return ComponentSpec.model_validate(data), rig


def ideal_specs(component: ComponentSpec, rig: RigSpec, mode: str | None = None) -> Specs:
    """The pair with every error source of :data:`SOURCES` at its ideal (off or zero), its
    stated tolerances as in the pair given (:func:`stated_specs`).

    Parameters
    ----------
    component : rig.core.ComponentSpec
    rig : rig.core.RigSpec
    mode : {"analytic", "rendered"}, optional
        Only the sources that act on this mode's trials; the others keep the rig's values (they
        change nothing in the trials, but an estimator may read them: the MAP fit's image-noise
        prior is ``[image] noise_um`` in rendered mode too).  Default: every source.

    Returns
    -------
    (ComponentSpec, RigSpec)

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.sweep import ideal_specs
    >>> part, rig = ideal_specs(load_component("table1-2pin"), load_rig("default"))
    >>> rig.shaft.amplitude_deg, rig.runout.amplitude_um, rig.grip.offset_mm, rig.sensor.shot_noise
    (0.0, 0.0, 0.0, False)
    >>> rig.camera == load_rig("default").camera  # what no source owns stays as it is
    True
    >>> rig.grip.stated_tolerance  # what the checks allow stays the rig's
    (1.0, 1.0)
    """
    component, rig = stated_specs(component, rig)
    for s in _in(mode):
        component, rig = s.off(component, rig)
    return component, rig


def source_specs(name: str, component: ComponentSpec, rig: RigSpec, mode: str | None = None) -> Specs:
    """The pair with source ``name`` alone at its level in ``rig`` and every other source ideal,
    its stated tolerances as in the pair given (:func:`stated_specs`).

    Parameters
    ----------
    name : str
        A source of :data:`SOURCES`.
    component : rig.core.ComponentSpec
    rig : rig.core.RigSpec
    mode : {"analytic", "rendered"}, optional
        As :func:`ideal_specs`: only this mode's other sources are turned off.

    Returns
    -------
    (ComponentSpec, RigSpec)

    Raises
    ------
    rig.core.UsageError
        An unknown source.

    Examples
    --------
    >>> from rig.core import load_component, load_rig
    >>> from rig.sweep import source_specs
    >>> part, rig = source_specs("runout", load_component("table1-2pin"), load_rig("default"))
    >>> rig.runout.amplitude_um, rig.shaft.amplitude_deg, rig.image.noise_um
    (5.0, 0.0, 0.0)
    """
    _source(name)
    component, rig = stated_specs(component, rig)
    for s in _in(mode):
        if s.name != name:
            component, rig = s.off(component, rig)
    return component, rig


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML value for {type(value).__name__}")


def _is_table_list(value) -> bool:
    return isinstance(value, list | tuple) and bool(value) and all(isinstance(v, dict) for v in value)


def _toml_table(data: dict, prefix: str, lines: list[str]) -> None:
    for key, value in data.items():
        if value is not None and not isinstance(value, dict) and not _is_table_list(value):
            lines.append(f"{key} = {_toml_value(value)}")
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            lines.extend(["", f"[{name}]"])
            _toml_table(value, f"{name}.", lines)
        elif _is_table_list(value):
            for item in value:
                lines.extend(["", f"[[{name}]]"])
                _toml_table(item, f"{name}.", lines)


def toml_text(spec: ComponentSpec | RigSpec) -> str:
    """A component or rig spec as TOML that loads back to the same spec (fields at None left out).

    Parameters
    ----------
    spec : rig.core.ComponentSpec or rig.core.RigSpec

    Returns
    -------
    str

    Examples
    --------
    >>> import tomllib
    >>> from rig.core import RigSpec, load_rig
    >>> from rig.sweep import toml_text
    >>> rig = load_rig("default")
    >>> RigSpec.model_validate(tomllib.loads(toml_text(rig))) == rig
    True
    """
    lines: list[str] = []
    _toml_table(spec.model_dump(mode="json"), "", lines)
    return "\n".join(lines) + "\n"


def _write_files(out: Path, files: dict[str, tuple[str, object, object]]) -> None:
    """Write the budget's sweep file and specs into ``out``, or check that the ones there are the same.

    ``files``: relative path -> (text, spec or None, loader); a written spec must load back as itself.

    Raises
    ------
    SweepError : ``out`` holds another budget's files, or is not empty and holds no budget.
    """
    if out.is_dir() and any(out.iterdir()) and not (out / "sweep.toml").is_file():
        raise SweepError(f"{out} is not empty and holds no budget (no sweep.toml); choose another --out")
    differ = [name for name in files if (out / name).is_file() and (out / name).read_text() != files[name][0]]
    if differ:
        raise SweepError(
            f"{out} holds a different budget ({', '.join(differ)} differ); choose another --out or remove it"
        )
    for name, (text, spec, loader) in files.items():
        path = out / name
        if not path.is_file():
            write_bytes_atomic(path, text.encode())
        if spec is not None and loader(str(path)) != spec:
            raise SpecError(path, "", "does not load back as the spec it was written from")


def budget_metrics(methods) -> list[str]:
    """The budget's headline figures for these methods: ``METHOD.max_error_mm`` per pose method and,
    for the envelope, ``envelope.abs_pitch_error_mean_mm``, ``_std_mm`` and ``_max_mm``.

    Examples
    --------
    >>> from rig.sweep import budget_metrics
    >>> budget_metrics(["joint", "envelope"])  # doctest: +NORMALIZE_WHITESPACE
    ['joint.max_error_mm', 'envelope.abs_pitch_error_mean_mm', 'envelope.abs_pitch_error_std_mm',
     'envelope.abs_pitch_error_max_mm']
    """
    out = []
    for m in methods:
        if m == "envelope":
            out += [f"envelope.abs_pitch_error_{k}_mm" for k in ("mean", "std", "max")]
        else:
            out.append(f"{m}.max_error_mm")
    return out


def _figures(summaries: list[dict], cell: int, metrics: list[str]) -> dict:
    """metric -> value (None where undefined) of one sweep cell."""
    by_method = {s["method"]: s for s in summaries if s["cell"] == cell}
    out = {}
    for metric in metrics:
        method, figure = metric.split(".", 1)
        s = by_method[method]
        if method == "envelope" and figure.startswith("abs_pitch_error_"):
            out[metric] = s.get("abs_pitch_error_mm", {}).get(
                figure.removeprefix("abs_pitch_error_").removesuffix("_mm")
            )
        else:
            out[metric] = s[figure]
    out["failures"] = sum(s["failures"] for s in by_method.values())
    return out


def _rss(rows: list[dict], metrics: list[str]) -> dict:
    """Root-sum-square over the single sources per metric (None when a source's figure is undefined)."""
    out = {}
    for metric in metrics:
        values = [r["figures"][metric] for r in rows]
        out[metric] = math.sqrt(sum(v * v for v in values)) if values and None not in values else None
    return out


def _ranked(rows: list[dict], rank_by: str) -> list[str]:
    """The run sources, largest ``rank_by`` first (undefined last)."""
    return [
        r["source"]
        for r in sorted(rows, key=lambda r: (r["figures"][rank_by] is None, -(r["figures"][rank_by] or 0.0)))
    ]


def budget_chart_png(budget: dict) -> bytes:
    """The budget as horizontal bars, a panel per headline figure: each run source (ranked), the
    root-sum-square of the single sources, all together and all ideal.

    Parameters
    ----------
    budget : dict
        ``budget.json`` (:func:`run_budget`).

    Returns
    -------
    bytes
        PNG.

    Examples
    --------
    >>> from rig.sweep import budget_chart_png
    >>> one = {"joint.max_error_mm": 0.01, "failures": 0}
    >>> budget = {"component": "dp15", "rig": "default", "mode": "analytic", "trials": 2,
    ...           "metrics": ["joint.max_error_mm"], "ranked": ["shaft"],
    ...           "sources": [{"source": "shaft", "status": "run", "figures": one}],
    ...           "rss": one, "all": {"figures": one}, "ideal": {"figures": one}}
    >>> budget_chart_png(budget)[1:4]
    b'PNG'
    """
    plt = pyplot()
    metrics = budget["metrics"]
    order = budget["ranked"]
    by_name = {r["source"]: r["figures"] for r in budget["sources"] if r["status"] == "run"}
    labels = [*order, "RSS of singles", "all together", "all ideal"]
    rows = [by_name[n] for n in order] + [budget["rss"], budget["all"]["figures"], budget["ideal"]["figures"]]
    colours = [COLOURS[0]] * len(order) + [COLOURS[7], COLOURS[3], COLOURS[2]]
    fig, axes = plt.subplots(
        1, len(metrics), figsize=(2.6 * len(metrics) + 1.5, 0.32 * len(labels) + 1.2), sharey=True, squeeze=False
    )
    for ax, metric in zip(axes[0], metrics):
        values = [r[metric] if r[metric] is not None else 0.0 for r in rows]
        y = list(range(len(labels)))[::-1]
        ax.barh(y, [v * 1e3 for v in values], color=colours)
        ax.set_title(metric.replace(".", "\n", 1), fontsize=8)
        ax.set_xlabel("µm", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_yticks(y, labels)
    fig.suptitle(
        f"error budget: {budget['component']} on {budget['rig']}, {budget['mode']}, {budget['trials']} trials",
        fontsize=9,
        y=1.04,
    )
    return figure_png(fig)


def _csv_text(budget: dict) -> str:
    metrics = budget["metrics"]
    lines = [",".join(["rank", "source", "status", *metrics, "failures"])]
    rank = {name: i + 1 for i, name in enumerate(budget["ranked"])}

    def cell(v):
        return "" if v is None else repr(float(v))

    for r in sorted(budget["sources"], key=lambda r: rank.get(r["source"], len(rank) + 1)):
        f = r.get("figures") or {}
        lines.append(
            ",".join(
                [str(rank.get(r["source"], "")), r["source"], r["status"]]
                + [cell(f.get(m)) for m in metrics]
                + [str(f.get("failures", ""))]
            )
        )
    for label, f in (("rss_of_singles", budget["rss"]), ("all", budget["all"]["figures"])):
        lines.append(",".join(["", label, "run"] + [cell(f.get(m)) for m in metrics] + [str(f.get("failures", ""))]))
    f = budget["ideal"]["figures"]
    lines.append(",".join(["", "ideal", "run"] + [cell(f.get(m)) for m in metrics] + [str(f["failures"])]))
    return "\n".join(lines) + "\n"


def run_budget(
    component_name: str,
    rig_name: str,
    trials: int,
    out,
    *,
    mode: str = "rendered",
    seed: int = 0,
    spp: int | None = None,
    rank_by: str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    client=None,
    progress: bool = True,
    software: dict | None = None,
) -> dict:
    """Run the error budget of a component on a rig and write its tables and chart.

    Parameters
    ----------
    component_name, rig_name : str
        A component and a rig: names in scenes/ or paths to their TOML.
    trials : int
        Trials per cell, at least 2; every cell runs trials 0 .. T-1 of ``seed``.
    out : str or os.PathLike
        The budget folder (new, or one to resume: the same arguments continue the sweep there).
    mode : {"rendered", "analytic"}, optional
        Rendered (Mitsuba; the pose methods and the envelope) or analytic trials (default rendered).
    seed : int, optional
        The trials' seed (default 0): a source's cell is ``rig validate --seed SEED`` (rendered)
        or ``rig simulate`` (analytic) with that cell's specs.
    spp : int, optional
        Samples per pixel of the renders (default the rig's ``[render] spp``).
    rank_by : str, optional
        The figure that ranks the sources (:func:`budget_metrics`; default ``joint.max_error_mm``).
    scheduler, workers, client : optional
        As :func:`rig.sweep.run_sweep` (a scheduler's address, a LocalCluster's size, or a
        ``distributed.Client`` to use).
    progress : bool, optional
        The sweep's progress bar on stderr.
    software : dict, optional
        Software versions to record.

    Returns
    -------
    dict
        ``budget.json``: the run (``component``, ``rig``, ``mode``, ``trials``, ``seed``,
        ``methods``, ``metrics``, ``rank_by``), ``sources`` (per source of :data:`SOURCES`:
        ``source``, ``description``, ``status`` ``run`` / ``at_ideal`` (the rig has it off; its
        figures are the ideal's) / ``other_mode``, ``cell_key`` and ``figures``), ``ideal`` and
        ``all`` (``cell_key``, ``figures``), ``rss`` (per metric the root-sum-square of the run
        sources' figures), ``ranked`` (the run sources, largest ``rank_by`` first), ``sweep``
        (the sweep's folder) and ``run`` (its timings: ``wall_s``, ``tasks``, ``tasks_computed``,
        ``complete``, ...).

    Raises
    ------
    rig.core.UsageError
        Fewer than 2 trials, an unknown mode or ``rank_by``.
    rig.core.SpecError
        A spec that cannot be loaded, or a part that does not fit the image.
    rig.core.SweepError
        As :func:`rig.sweep.run_sweep` (a folder holding another budget's sweep, ...).

    Examples
    --------
    Runs a sweep on a Dask LocalCluster (minutes for rendered trials);
    ``rig budget --component dp15 --rig default --trials 30 --out outputs/budget-dp15`` runs it::

        from rig.sweep import run_budget

        budget = run_budget("dp15", "default", 30, "outputs/budget-dp15")
        budget["ranked"], budget["rss"], budget["all"]["figures"]
    """
    if trials < 2:
        raise UsageError(f"trials must be at least 2, got {trials}")
    if mode not in BOTH:
        raise UsageError(f"mode must be analytic or rendered, got {mode!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError(f"{out} is a file, not a folder")
    component, rig = load_component(component_name), load_rig(rig_name)
    if spp is not None:
        if mode != "rendered":
            raise UsageError("spp: only rendered budgets render")
        rig = _set(rig, "render", spp=spp)
    check_fits(component, rig)
    component, rig = stated_specs(component, rig)  # the all-together cell is checked as the others
    methods = [*ESTIMATORS, "envelope"] if mode == "rendered" else list(ESTIMATORS)
    metrics = budget_metrics(methods)
    rank_by = rank_by or "joint.max_error_mm"
    if rank_by not in metrics:
        raise UsageError(f"rank_by: '{rank_by}' is not a figure of this budget (choose from {', '.join(metrics)})")

    ideal = ideal_specs(component, rig, mode)
    cells: list[tuple[str, Specs]] = [("ideal", ideal)]
    status = {}
    for s in SOURCES:
        if mode not in s.modes:
            status[s.name] = "other_mode"
            continue
        pair = source_specs(s.name, component, rig, mode)
        status[s.name] = "at_ideal" if pair == ideal else "run"
        if status[s.name] == "run":
            cells.append((s.name, pair))
    cells.append(("all", (component, rig)))

    files = {"specs/component.toml": (toml_text(component), component, load_component)}
    lines = [
        f"name = {_toml_value(f'budget-{component.name}-{rig.name}')}",
        f"description = {_toml_value('rig budget: each error source alone, all ideal, all together')}",
        'component = "specs/component.toml"',
        'rig = "specs/all.toml"',
        f"seed = {seed}",
        f"trials = {trials}",
        f'mode = "{mode}"',
        'draws = "sweep"  # every cell sees the same trials',
    ]
    for label, (c, r) in cells:
        r = r.model_copy(update={"name": f"{rig.name}-{label}"})
        files[f"specs/{label}.toml"] = (toml_text(r), r, load_rig)
        lines += ["", "[[cells]]", f'rig = "specs/{label}.toml"']
        if c != component:
            files[f"specs/{label}.component.toml"] = (toml_text(c), c, load_component)
            lines.append(f'component = "specs/{label}.component.toml"')
    files["sweep.toml"] = ("\n".join(lines) + "\n", None, None)
    _write_files(out, files)

    sweep = load_sweep(out / "sweep.toml")
    run = run_sweep(
        sweep, out / "sweep", scheduler=scheduler, workers=workers, client=client, progress=progress, software=software
    )
    summaries = run.pop("cells")
    index = {label: i for i, (label, _) in enumerate(cells)}
    keys = {c.index: c.key for c in sweep.cells}

    def entry(label):
        return {"cell_key": keys[index[label]], "figures": _figures(summaries, index[label], metrics)}

    rows = []
    for s in SOURCES:
        row = {"source": s.name, "description": s.description, "status": status[s.name]}
        if status[s.name] == "run":
            row.update(entry(s.name))
        rows.append(row)
    run_rows = [r for r in rows if r["status"] == "run"]
    budget = {
        "component": component.name,
        "rig": rig.name,
        "mode": mode,
        "trials": trials,
        "seed": seed,
        "spp": rig.render.spp if mode == "rendered" else None,
        "methods": methods,
        "metrics": metrics,
        "rank_by": rank_by,
        "sources": rows,
        "ideal": entry("ideal"),
        "all": entry("all"),
        "rss": _rss(run_rows, metrics),
        "ranked": _ranked(run_rows, rank_by),
        "sweep": "sweep",
        "run": {k: v for k, v in run.items() if k != "software"},
        "software": software or {},
    }
    write_json_atomic(out / "budget.json", budget)
    write_bytes_atomic(out / "budget.csv", _csv_text(budget).encode())
    write_bytes_atomic(out / "budget.png", budget_chart_png(budget))
    return budget
