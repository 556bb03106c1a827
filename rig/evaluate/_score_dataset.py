"""``rig score``: every method's estimates of a dataset scored against its truth.json."""

from __future__ import annotations

from pathlib import Path

from rig.core import DatasetError, EstimateError
from rig.data import check_estimates, check_truth

from ._envelope import score_envelope
from ._estimate import estimates_path, load_manifest, manifest_specs, score_estimates
from ._estimators import ESTIMATORS
from ._model import layout_of


def score_dataset(folder: str | Path, methods=None) -> dict:
    """Score every ``estimates-METHOD.json`` beside a dataset (or the given methods) against its truth;
    the envelope's by :func:`rig.estimate_envelope.score_envelope`."""

    folder = Path(folder)
    manifest = load_manifest(folder, verify_images=False) if (folder / "manifest.json").exists() else None
    try:
        truth = check_truth(folder, manifest)
    except DatasetError as exc:
        raise EstimateError(str(exc)) from None
    known = (*ESTIMATORS, "envelope")
    methods = list(methods) if methods else [m for m in known if estimates_path(folder, m).is_file()]
    if not methods:
        raise EstimateError(f"no estimates-METHOD.json in {folder}; run rig estimate first")
    scores = {}
    for m in methods:
        path = estimates_path(folder, m)
        if not path.is_file():
            raise EstimateError(f"{path} not found; run rig estimate {folder} --method {m}")
        try:
            estimates = check_estimates(path, truth)
        except DatasetError as exc:
            raise EstimateError(str(exc)) from None
        if m == "envelope":
            component, _ = manifest_specs(manifest or load_manifest(folder, verify_images=False))
            scores[m] = score_envelope(estimates, truth, layout_of(component))
        else:
            scores[m] = score_estimates(estimates, truth)
    return {"dataset": str(folder), "methods": scores}
