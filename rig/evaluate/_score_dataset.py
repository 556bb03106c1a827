"""``rig score``: every method's estimates of a dataset scored against its truth.json."""

from __future__ import annotations

from pathlib import Path

from rig.core import EstimateError
from rig.data import check_estimates, check_truth

from ._envelope import score_envelope
from ._estimate import estimates_path, load_manifest, manifest_specs, score_estimates
from ._estimators import ESTIMATORS
from ._model import layout_of

__all__ = ["score_dataset"]


def score_dataset(folder: str | Path, methods=None) -> dict:
    """Score every ``estimates-METHOD.json`` beside a dataset (or the given methods) against its truth;
    the pose methods' by :func:`rig.evaluate.score_estimates`, the envelope's by
    :func:`rig.evaluate.score_envelope`.

    Parameters
    ----------
    folder : str or os.PathLike
        Dataset folder: ``truth.json``, ``estimates-METHOD.json`` and (for the envelope's layout)
        ``manifest.json``; images are not read.
    methods : iterable of str, optional
        The methods to score (pose methods of :data:`rig.evaluate.ESTIMATORS` or ``envelope``);
        default every one with an estimates file.

    Returns
    -------
    dict
        The JSON of ``rig score`` (``DIR/score.json``): ``dataset`` and ``methods``, method ->
        :func:`rig.evaluate.score_estimates` or :func:`rig.evaluate.score_envelope` (``max_error_mm``,
        ``failures``, ``failed``, ``per_pin``, ...).

    Raises
    ------
    rig.core.DatasetError
        The manifest, truth.json or an estimates file cannot be used (one line: the file and the
        problem).
    rig.core.EstimateError
        No estimates to score, or a method asked for has no estimates file.

    Examples
    --------
    Needs a dataset with estimates (``rig validate``, or ``rig render`` then ``rig estimate``);
    ``rig score DIR`` runs it and writes ``DIR/score.json``::

        from rig.evaluate import score_dataset

        scores = score_dataset("outputs/demo-dp15")
        {m: s["max_error_mm"] for m, s in scores["methods"].items()}  # mm per method
    """

    folder = Path(folder)
    manifest = load_manifest(folder, verify_images=False) if (folder / "manifest.json").exists() else None
    truth = check_truth(folder, manifest)
    known = (*ESTIMATORS, "envelope")
    methods = list(methods) if methods else [m for m in known if estimates_path(folder, m).is_file()]
    if not methods:
        raise EstimateError(f"no estimates-METHOD.json in {folder}; run rig estimate first")
    scores = {}
    for m in methods:
        path = estimates_path(folder, m)
        if not path.is_file():
            raise EstimateError(f"{path}: not found: the dataset has no {m} estimates to score")
        estimates = check_estimates(path, truth)
        if m == "envelope":
            component, _ = manifest_specs(manifest or load_manifest(folder, verify_images=False))
            scores[m] = score_envelope(estimates, truth, layout_of(component))
        else:
            scores[m] = score_estimates(estimates, truth)
    return {"dataset": str(folder), "methods": scores}
