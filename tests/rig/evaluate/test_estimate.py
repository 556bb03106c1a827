"""rig estimate / rig score on a tiny rendered set: images in, pins out, scored against truth."""

import json
import shutil

import numpy as np
import pytest

from rig.cli import main
from rig.core import DatasetError, load_component
from rig.evaluate import estimate_dataset, score_dataset
from rig.render import render_dataset

ANGLES = [0.0, 45.0, 135.0, 225.0, 315.0]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from rig.core import load_rig

    out = tmp_path_factory.mktemp("est") / "set"
    render_dataset(
        load_component("table1-2pin"),
        load_rig("default"),
        out,
        trials=2,
        commanded_deg=ANGLES,
        seed=3,
        spp=16,
        progress=False,
    )
    return out


@pytest.mark.render
def test_estimate_reads_no_truth_and_recovers_the_pins(dataset, tmp_path):
    blind = tmp_path / "blind"
    shutil.copytree(dataset, blind)
    (blind / "truth.json").unlink()  # the pipeline must not need it
    est = estimate_dataset(blind, "joint")
    truth = json.loads((dataset / "truth.json").read_text())
    assert est["failures"] == 0
    for t, tt in zip(est["trials"], truth["trials"]):
        assert np.asarray(t["valid"]).all()  # these angles keep the 2-pin part's silhouettes apart
        err = np.asarray(t["tips_mm"]) - np.asarray(tt["tips_mm"])
        # features are good to about 0.03 px (~1 um at the pins); with 0.5 deg angle errors, 5 um
        # runout and 5 views the joint fit's error stays under a few um: 10 um is twice the rig's
        # runout and a fifth of the +-0.05 mm requirement, while a wrong assignment or a missed
        # radius correction (0.34 px ~ 12 um in y) would exceed it
        assert np.abs(err).max() < 0.010


@pytest.mark.render
def test_cli_estimate_and_score_write_beside_the_dataset(dataset, capsys):
    images = sorted(p.name for p in (dataset / "images").rglob("*.png"))
    truth = (dataset / "truth.json").read_bytes()
    assert main(["estimate", str(dataset), "--method", "iterative"]) == 0
    assert main(["score", str(dataset)]) == 0
    out = capsys.readouterr().out
    assert "iterative" in out and "max_error_mm" in out
    score = json.loads((dataset / "score.json").read_text())
    s = score["methods"]["iterative"]
    assert s["failures"] == 0 and s["max_error_mm"] < 0.05
    assert sorted(p.name for p in (dataset / "images").rglob("*.png")) == images
    assert (dataset / "truth.json").read_bytes() == truth


def test_score_without_truth_or_estimates_is_a_one_line_error(tmp_path, capsys):
    assert main(["score", str(tmp_path)]) == 2
    assert main(["estimate", str(tmp_path), "--method", "joint"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("rig: error:") for line in err)
    with pytest.raises(DatasetError, match="truth.json: not found: nothing to score against"):
        score_dataset(tmp_path)


@pytest.mark.render
def test_features_from_the_rows_of_interest_equal_the_whole_frames(dataset):
    # rig.evaluate.view_features normalises only the rows pipeline.features reads; nothing outside them matters
    from pipeline.edges import normalise
    from pipeline.features import extract_view
    from rig.data import read_png
    from rig.evaluate import load_manifest, manifest_calibration, manifest_specs, part_model, view_features

    manifest = load_manifest(dataset)
    calibration = manifest_calibration(manifest)
    model = part_model(*manifest_specs(manifest))
    image = manifest["image"]
    images = [read_png(dataset / name) for name in manifest["views"][0]["files"]]
    commanded = np.deg2rad(manifest["commanded_deg"])
    whole = [
        extract_view(
            normalise(img, image["black_level_dn"], image["background_dn"]),
            calibration,
            model,
            commanded[k],
            tuple(image["window_px"][:2]),
        )
        for k, img in enumerate(images)
    ]
    for a, b in zip(whole, view_features(images, manifest, calibration, model)):
        assert np.array_equal(a.valid, b.valid)
        assert np.allclose(a.tips_uv, b.tips_uv, atol=1e-9, equal_nan=True)
        assert np.allclose(a.edges_L_uv, b.edges_L_uv, atol=1e-9)
