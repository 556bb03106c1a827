"""Regression checks: the current pipeline on a stored image set against a stored baseline.

A *baseline* (:func:`make_baseline`) is the per-method statistics of the pipeline on one dataset,
with the identity of that dataset (:func:`dataset_identity`: digests of its manifest's settings, its
image checksums and its truth), the software versions and the pipeline settings.  :func:`regress`
reruns the pipeline on the dataset (reading it only, as ``rig estimate`` and ``rig score`` do but
without writing beside it), refuses a baseline made for another dataset, and compares every
statistic with :func:`compare`: each is a "lower is better" magnitude (mm, or a failure count).

Methods are the pose estimators of :data:`rig.evaluate.ESTIMATORS` and ``envelope``, the envelope of
paper 001 with exact polygons and the joint fit's view angles (``rig validate``'s headline,
:data:`rig.evaluate.HEADLINE_ENVELOPE`).  The baseline's format is docs/dataset-format.md.  Per
method: ``failures``, ``max_error_mm`` (max over pins of |mean| + 3 std of the x and z errors over
trials), ``max_error_y_mm`` (pose methods), every pin's |mean| + 3 std per coordinate, and for the
envelope the pitch error e = k - pitch over pins adjacent in a row: |mean|, std and max |e|.  Times
per part are recorded and reported, never compared.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import tempfile
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from pipeline.features import FeatureOptions
from rig.core import BaselineError, DatasetError, UsageError, json_digest, round_trip
from rig.data import verify_dataset
from rig.evaluate import (
    ESTIMATORS,
    HEADLINE_ENVELOPE,
    estimate_dataset,
    estimate_envelope_dataset,
    layout_of,
    load_manifest,
    manifest_specs,
    score_envelope,
    score_estimates,
)

__all__ = [
    "SCHEMA_VERSION",
    "KIND",
    "METHODS",
    "SAME_MM",
    "Tolerance",
    "dataset_identity",
    "check_identity",
    "method_statistics",
    "pipeline_settings",
    "read_only_view",
    "run_pipeline",
    "make_baseline",
    "baseline_payload",
    "load_baseline",
    "metrics",
    "verdict",
    "compare",
    "regress",
]

SCHEMA_VERSION = 1


KIND = "rig regress baseline"


METHODS = (*ESTIMATORS, "envelope")


# two figures closer than this are the same: far below anything physical, above the last-digit
# differences a different CPU's floating point may give
SAME_MM = 1e-9


@dataclass(frozen=True)
class Tolerance:
    """How much worse a statistic may get before it is a regression.

    A figure in mm regresses when it grows by more than ``max(relative * |baseline|, absolute_mm)``;
    a failure count regresses when it grows at all.

    Parameters
    ----------
    relative : float, optional
        Growth allowed as a fraction of the baseline's figure (default 0.05: 5 %).
    absolute_mm : float, optional
        Growth always allowed, mm (default 0.0001).

    Examples
    --------
    >>> from rig.harness import Tolerance
    >>> Tolerance().allowed_mm(0.01)  # 5 % of 0.01 mm
    0.0005
    >>> Tolerance().allowed_mm(0.001)  # the absolute floor
    0.0001
    >>> Tolerance(relative=-0.1).check()  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    rig.core.UsageError: tolerance relative must be a finite number >= 0, got -0.1
    """

    relative: float = 0.05
    absolute_mm: float = 0.0001

    def check(self) -> None:
        """Refuse a tolerance that is negative or not finite (:class:`rig.core.UsageError`).

        Raises
        ------
        rig.core.UsageError
            ``relative`` or ``absolute_mm`` is negative, NaN or infinite.
        """
        for name, value in (("relative", self.relative), ("absolute_mm", self.absolute_mm)):
            if not math.isfinite(value) or value < 0:
                raise UsageError(f"tolerance {name} must be a finite number >= 0, got {value}")

    def allowed_mm(self, baseline_mm: float) -> float:
        """How much a figure of ``baseline_mm`` may grow before it regresses, mm."""
        return max(self.relative * abs(baseline_mm), self.absolute_mm)


def dataset_identity(folder: str | Path) -> dict:
    """What makes a dataset the one a baseline belongs to.

    Returns
    -------
    dict with ``component``, ``rig``, ``seed``, ``trials``, ``views`` and ``commanded_deg`` (to name
    a mismatch) and the SHA-256 of the manifest's ``settings`` (``settings_sha256``), of its image
    checksums (``images_sha256``) and of ``truth.json``'s content (``truth_sha256``).

    Raises
    ------
    DatasetError : not a complete dataset, truth.json missing, or an image that is missing or fails
        its checksum.
    """

    folder = Path(folder)
    manifest = load_manifest(folder)
    truth_path = folder / "truth.json"
    if not truth_path.is_file():
        raise DatasetError(f"{truth_path}: not found: nothing to score against")
    problems = verify_dataset(folder)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise DatasetError(f"{folder}: {problems[0]}{more}")
    settings = manifest.get("settings", {})
    return {
        "component": settings.get("component", {}).get("name"),
        "rig": settings.get("rig", {}).get("name"),
        "seed": settings.get("seed"),
        "trials": len(manifest["views"]),
        "views": len(manifest["commanded_deg"]),
        "commanded_deg": manifest["commanded_deg"],
        "settings_sha256": json_digest(settings),
        "images_sha256": json_digest(sorted(manifest["checksums"].items())),
        "truth_sha256": json_digest(json.loads(truth_path.read_text())),
    }


def check_identity(baseline: dict, identity: dict, baseline_name: str = "the baseline") -> None:
    """Refuse a baseline made for another dataset, naming what differs (:class:`BaselineError`)."""
    theirs = baseline["dataset"]
    named = ("component", "rig", "seed", "trials", "views", "commanded_deg")
    diffs = [
        f"{k} {_short(theirs.get(k))} (baseline) vs {_short(identity[k])} (here)"
        for k in named
        if theirs.get(k) != identity[k]
    ]
    if not diffs:  # the same kind of set: say which of its contents differ
        diffs = [
            what
            for key, what in (
                ("settings_sha256", "the render settings differ"),
                ("images_sha256", "the images differ"),
                ("truth_sha256", "truth.json differs"),
            )
            if theirs.get(key) != identity[key]
        ]
    if diffs:
        raise BaselineError(
            f"{baseline_name} was made for a different dataset: {', '.join(diffs)}; "
            f"compare with a baseline made of this dataset"
        )


def _short(value) -> str:
    if isinstance(value, list):
        return ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)
    return str(value)


def _finite_or_none(value):
    """A float for JSON: None for a missing or non-finite figure."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def method_statistics(folder: str | Path, method: str, truth: dict, envelope: dict = HEADLINE_ENVELOPE) -> dict:
    """The pipeline's statistics of one method on a dataset.

    Parameters
    ----------
    method : a pose estimator or ``envelope``
    truth : the dataset's truth.json
    envelope : ``envelope`` and ``angles`` of the envelope run

    Returns
    -------
    dict with ``failures``, ``max_error_mm``, ``max_error_y_mm`` (None for the envelope), ``per_pin``
    (pin, ``bound_mm`` = |mean| + 3 std per coordinate: x, y, z; the envelope's x, z) or None with
    fewer than 2 estimated trials; the envelope's ``pitch_error_mm`` (``abs_mean``, ``std``,
    ``max_abs``, ``n``); and ``median_ms_per_part``.
    """

    if method == "envelope":
        est = estimate_envelope_dataset(folder, envelope["envelope"], envelope["angles"])
        component, _ = manifest_specs(json.loads((Path(folder) / "manifest.json").read_text()))  # checked by the run
        score = score_envelope(est, truth, layout_of(component))
        e = score["pitch_error_mm"]
        pitch = (
            {"abs_mean": abs(e["mean"]), "std": e["std"], "max_abs": max(abs(e["max"]), abs(e["min"])), "n": e["n"]}
            if e["n"]
            else {"abs_mean": None, "std": None, "max_abs": None, "n": 0}
        )
        extra = {"pitch_error_mm": pitch}
    elif method in ESTIMATORS:
        est = estimate_dataset(folder, method)
        score = score_estimates(est, truth)
        extra = {}
    else:
        raise BaselineError(f"unknown method '{method}' (choose from {', '.join(METHODS)})")
    per_pin = (
        None
        if score["per_pin"] is None
        else [{"pin": p["pin"], "bound_mm": [_finite_or_none(b) for b in p["bound_mm"]]} for p in score["per_pin"]]
    )
    return {
        "failures": score["failures"],
        "max_error_mm": _finite_or_none(score["max_error_mm"]),
        "max_error_y_mm": _finite_or_none(score["max_error_y_mm"]),
        "per_pin": per_pin,
        **extra,
        "median_ms_per_part": est["median_ms_per_part"],
    }


def pipeline_settings(envelope: dict = HEADLINE_ENVELOPE) -> dict:
    """The settings the pipeline ran with: feature options, iterations, the envelope run."""

    iterations = inspect.signature(estimate_dataset).parameters["outer_iterations"].default
    return {
        "feature_options": round_trip(asdict(FeatureOptions())),
        "outer_iterations": iterations,
        "envelope": dict(envelope),
    }


@contextmanager
def read_only_view(folder: str | Path):
    """A scratch folder showing a dataset through links (manifest.json, truth.json, images/), for
    the estimate runs, which keep per-trial checkpoints beside the dataset they read: the dataset
    itself is only ever read (it may be on a read-only share, or committed to a repository)."""
    folder = Path(folder).resolve()
    with tempfile.TemporaryDirectory(prefix="rig-regress-") as scratch:
        for name in ("manifest.json", "truth.json", "images"):
            os.symlink(folder / name, Path(scratch) / name)
        yield Path(scratch)


def run_pipeline(folder: str | Path, methods=METHODS, envelope: dict = HEADLINE_ENVELOPE) -> dict:
    """Statistics of every method on a dataset: method -> :func:`method_statistics` (the dataset is
    only read, through :func:`read_only_view`)."""
    truth = json.loads((Path(folder) / "truth.json").read_text())
    with read_only_view(folder) as view:
        return {m: method_statistics(view, m, truth, envelope) for m in methods}


def make_baseline(folder: str | Path, *, software: dict | None = None, methods=METHODS) -> dict:
    """A baseline of the current pipeline on a dataset.

    The dataset is only read (through :func:`read_only_view`).

    Parameters
    ----------
    folder : str or os.PathLike
        A complete dataset folder: manifest.json, truth.json and every image.
    software : dict, optional
        Software versions to record (:func:`rig.core.software_versions`).
    methods : iterable of str, optional
        The methods to run (default :data:`METHODS`: every pose estimator and ``envelope``).

    Returns
    -------
    dict
        The JSON of ``--write-baseline``: ``schema_version``, ``kind``, ``dataset``
        (:func:`dataset_identity`), ``software``, ``pipeline`` (:func:`pipeline_settings`) and
        ``methods`` (:func:`method_statistics` per method: ``failures``, ``max_error_mm``,
        ``max_error_y_mm``, ``per_pin``, mm, ...).

    Raises
    ------
    rig.core.DatasetError
        Not a complete dataset, truth.json missing, or an image that is missing or fails its
        checksum.
    rig.core.EstimateError
        A dataset the pipeline cannot estimate (no specs in the manifest).
    rig.core.BaselineError
        An unknown method.

    Examples
    --------
    Runs every method on a rendered dataset (seconds to minutes);
    ``rig regress DIR --write-baseline PATH`` (or ``rig render ... --baseline PATH``) writes it::

        from rig.core import software_versions, write_json_atomic
        from rig.harness import make_baseline

        baseline = make_baseline("tests/data/regress-4pin", software=software_versions())
        write_json_atomic("outputs/regress-4pin-baseline.json", baseline)
    """
    identity = dataset_identity(folder)
    return baseline_payload(identity, run_pipeline(folder, methods), software)


def baseline_payload(identity: dict, methods: dict, software: dict | None = None) -> dict:
    """A baseline from a dataset's identity and the statistics of the current pipeline on it.

    Parameters
    ----------
    identity : dict
        The dataset's identity (:func:`dataset_identity`).
    methods : dict
        Method -> its statistics (:func:`method_statistics`; :func:`run_pipeline`).
    software : dict, optional
        Software versions to record.

    Returns
    -------
    dict
        ``schema_version``, ``kind``, ``dataset``, ``software``, ``pipeline`` (the settings the
        pipeline runs with now, :func:`pipeline_settings`) and ``methods``: what
        :func:`load_baseline` reads back.

    Examples
    --------
    >>> from rig.harness import baseline_payload
    >>> stats = {"failures": 0, "max_error_mm": 0.012, "max_error_y_mm": 0.02,
    ...          "per_pin": [{"pin": "P1", "bound_mm": [0.012, 0.02, 0.01]}], "median_ms_per_part": 4.2}
    >>> baseline = baseline_payload({"component": "table1-2pin"}, {"map": stats})
    >>> baseline["kind"], baseline["schema_version"], sorted(baseline["pipeline"])
    ('rig regress baseline', 1, ['envelope', 'feature_options', 'outer_iterations'])
    """
    return {
        "schema_version": SCHEMA_VERSION,
        "kind": KIND,
        "dataset": identity,
        "software": software or {},
        "pipeline": pipeline_settings(),
        "methods": methods,
    }


def load_baseline(path: str | Path) -> dict:
    """Read a baseline, refusing anything else (:class:`BaselineError`).

    Parameters
    ----------
    path : str or os.PathLike
        A baseline JSON (``rig regress --write-baseline``; docs/dataset-format.md).

    Returns
    -------
    dict
        The baseline as read (:func:`baseline_payload`'s keys).

    Raises
    ------
    rig.core.BaselineError
        The file is missing or not JSON, not a rig regress baseline, of another schema version,
        without methods or dataset, with an unknown method or statistics :func:`metrics` cannot
        read, or made with other envelope settings than :data:`rig.evaluate.HEADLINE_ENVELOPE`.

    Examples
    --------
    >>> import json
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.harness import baseline_payload, load_baseline
    >>> stats = {"failures": 0, "max_error_mm": 0.012, "max_error_y_mm": 0.02, "per_pin": None}
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "baseline.json"
    ...     _ = path.write_text(json.dumps(baseline_payload({"component": "table1-2pin"}, {"map": stats})))
    ...     print(list(load_baseline(path)["methods"]))
    ['map']
    >>> load_baseline("no-such-folder/baseline.json")  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    rig.core.BaselineError: no-such-folder/baseline.json: not found
    """
    path = Path(path)
    if not path.is_file():
        raise BaselineError(f"{path}: not found")
    try:
        baseline = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BaselineError(f"{path}: not JSON ({exc})") from None
    if not isinstance(baseline, dict) or baseline.get("kind") != KIND:
        raise BaselineError(f"{path}: not a rig regress baseline (no kind '{KIND}')")
    version = baseline.get("schema_version")
    if version != SCHEMA_VERSION:
        raise BaselineError(f"{path}: schema_version {version}, this rig reads {SCHEMA_VERSION}")
    methods = baseline.get("methods")
    if not isinstance(methods, dict) or not methods or not isinstance(baseline.get("dataset"), dict):
        raise BaselineError(f"{path}: no methods or dataset in the baseline")
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise BaselineError(f"{path}: unknown method {unknown[0]} (rig regress knows {', '.join(METHODS)})")
    for method, stats in methods.items():
        try:
            metrics(stats)
        except (KeyError, TypeError, AttributeError):
            raise BaselineError(f"{path}: methods.{method}: not the statistics rig regress writes") from None
    envelope = baseline.get("pipeline", {}).get("envelope", HEADLINE_ENVELOPE)
    if envelope != HEADLINE_ENVELOPE:
        raise BaselineError(f"{path}: envelope settings {envelope}, rig regress runs {HEADLINE_ENVELOPE}")
    return baseline


def metrics(stats: dict) -> dict:
    """One method's statistics as flat figures: name -> (value, unit), unit ``mm`` or ``count``.

    Headline figures first, then each pin's bound per coordinate (``PIN bound_x_mm``).

    Parameters
    ----------
    stats : dict
        One method's statistics (:func:`method_statistics`): ``failures``, ``max_error_mm``,
        ``per_pin`` (pin, ``bound_mm``) or None, and ``max_error_y_mm`` (pose methods) or
        ``pitch_error_mm`` (the envelope: ``abs_mean``, ``std``, ``max_abs``).

    Returns
    -------
    dict
        Name -> (value or None, ``"mm"`` or ``"count"``); a pose method's pins have x, y and z
        bounds, the envelope's x and z.

    Raises
    ------
    KeyError, TypeError
        ``stats`` lacks a figure (:func:`load_baseline` turns these into a BaselineError).

    Examples
    --------
    >>> from rig.harness import metrics
    >>> stats = {"failures": 0, "max_error_mm": 0.012, "max_error_y_mm": 0.02,
    ...          "per_pin": [{"pin": "P1", "bound_mm": [0.012, 0.02, 0.01]}]}
    >>> metrics(stats)
    {'failures': (0, 'count'), 'max_error_mm': (0.012, 'mm'), 'max_error_y_mm': (0.02, 'mm'),
     'P1 bound_x_mm': (0.012, 'mm'), 'P1 bound_y_mm': (0.02, 'mm'), 'P1 bound_z_mm': (0.01, 'mm')}
    """
    out = {"failures": (stats["failures"], "count"), "max_error_mm": (stats["max_error_mm"], "mm")}
    if "pitch_error_mm" in stats:
        p = stats["pitch_error_mm"]
        out.update(
            {
                "pitch_abs_mean_mm": (p["abs_mean"], "mm"),
                "pitch_std_mm": (p["std"], "mm"),
                "pitch_max_abs_mm": (p["max_abs"], "mm"),
            }
        )
        axes = "xz"
    else:
        out["max_error_y_mm"] = (stats["max_error_y_mm"], "mm")
        axes = "xyz"
    for pin in stats["per_pin"] or []:
        for axis, value in zip(axes, pin["bound_mm"]):
            out[f"{pin['pin']} bound_{axis}_mm"] = (value, "mm")
    return out


def verdict(baseline, now, unit: str, tolerance: Tolerance) -> str:
    """``same``, ``better``, ``worse`` (within the tolerance) or ``REGRESSION`` for one figure."""
    if baseline is None or now is None:
        if baseline is None and now is None:
            return "same"
        return "better" if baseline is None else "REGRESSION"  # a figure lost: too few estimates
    change = now - baseline
    if unit == "count":
        return "same" if change == 0 else "better" if change < 0 else "REGRESSION"
    if abs(change) <= SAME_MM:
        return "same"
    if change < 0:
        return "better"
    return "worse" if change <= tolerance.allowed_mm(baseline) else "REGRESSION"


def compare(baseline_methods: dict, now_methods: dict, tolerance: Tolerance) -> list[dict]:
    """Every figure of the baseline's methods against now: rows of method, metric, unit, baseline,
    now, change (None where either is missing), allowed (the tolerance, mm; 0 for counts) and
    verdict.  A pin's bound is marked ``per_pin``."""
    rows = []
    for method, stats in baseline_methods.items():
        then, now = metrics(stats), metrics(now_methods[method])
        for name, (b, unit) in then.items():
            n = now.get(name, (None, unit))[0]
            rows.append(
                {
                    "method": method,
                    "metric": name,
                    "unit": unit,
                    "baseline": b,
                    "now": n,
                    "change": None if b is None or n is None else n - b,
                    "allowed": 0 if unit == "count" or b is None else tolerance.allowed_mm(b),
                    "per_pin": " bound_" in name,
                    "verdict": verdict(b, n, unit, tolerance),
                }
            )
    return rows


def regress(
    folder: str | Path,
    baseline: dict,
    tolerance: Tolerance = Tolerance(),
    *,
    baseline_name: str = "the baseline",
    software: dict | None = None,
) -> dict:
    """The current pipeline on a dataset against a baseline.

    The dataset is only read; every method of the baseline runs again on it.

    Parameters
    ----------
    folder : str or os.PathLike
        A complete dataset folder: manifest.json, truth.json and every image.
    baseline : dict
        The baseline (:func:`load_baseline`).
    tolerance : Tolerance, optional
        How much worse a figure may get before it regresses.
    baseline_name : str, optional
        The baseline in messages (its path).
    software : dict, optional
        Software versions now, recorded beside the baseline's.

    Returns
    -------
    dict
        The JSON of ``rig regress``: ``dataset``, ``identity``, ``tolerance``, ``rows``
        (:func:`compare`: method, metric, unit, baseline, now, change, allowed, per_pin, verdict),
        ``counts`` per verdict (same, better, worse, REGRESSION), ``regressions`` (the rows that
        regressed), ``methods`` (the statistics now), ``timing_ms`` (method -> baseline and now
        median ms per part), ``software`` and ``pipeline`` (baseline and now).

    Raises
    ------
    rig.core.BaselineError
        The baseline belongs to another dataset.
    rig.core.UsageError
        A tolerance that is negative or not finite.
    rig.core.DatasetError
        Not a complete dataset, truth.json missing, or an image that fails its checksum.

    Examples
    --------
    Runs every method of the baseline on the dataset (seconds to minutes);
    ``rig regress tests/data/regress-4pin --baseline tests/data/regress-4pin/baseline.json`` runs
    it and exits 1 on a regression::

        from rig.harness import Tolerance, load_baseline, regress

        baseline = load_baseline("tests/data/regress-4pin/baseline.json")
        payload = regress("tests/data/regress-4pin", baseline, Tolerance(relative=0.05))
        payload["counts"], [(r["method"], r["metric"]) for r in payload["regressions"]]
    """
    tolerance.check()
    identity = dataset_identity(folder)
    check_identity(baseline, identity, baseline_name)
    now = run_pipeline(folder, list(baseline["methods"]))
    rows = compare(baseline["methods"], now, tolerance)
    counts = {v: sum(r["verdict"] == v for r in rows) for v in ("same", "better", "worse", "REGRESSION")}
    return {
        "dataset": str(folder),
        "identity": identity,
        "tolerance": {"relative": tolerance.relative, "absolute_mm": tolerance.absolute_mm},
        "rows": rows,
        "counts": counts,
        "regressions": [r for r in rows if r["verdict"] == "REGRESSION"],
        "methods": now,
        "timing_ms": {
            m: {"baseline": baseline["methods"][m].get("median_ms_per_part"), "now": now[m]["median_ms_per_part"]}
            for m in now
        },
        "software": {"baseline": baseline.get("software", {}), "now": software or {}},
        "pipeline": {"baseline": baseline.get("pipeline"), "now": pipeline_settings()},
    }
