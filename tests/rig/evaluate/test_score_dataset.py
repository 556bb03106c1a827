"""rig score's dataset walk without a renderer: a set of blank frames (a stand-in renderer that sees
the backlight only), so every trial fails with pin_not_seen, and the scores say so per method."""

import shutil

import numpy as np
import pytest

from rig.core import DatasetError, EstimateError, load_component, load_rig, write_json_atomic
from rig.data import image_path, truth_payload
from rig.evaluate import estimate_dataset, estimate_envelope_dataset, estimates_path, score_dataset
from rig.render import render_dataset


class Backlight:
    """A render of the backlight alone."""

    def set_pose(self, part_to_axis):
        pass

    def render(self, window, seed):
        return np.ones((window[3], window[2]), np.float32)


@pytest.fixture(scope="module")
def blank(tmp_path_factory):
    out = tmp_path_factory.mktemp("blank") / "set"
    render_dataset(
        load_component("table1-2pin"),
        load_rig("default"),
        out,
        trials=2,
        commanded_deg=[0.0, 45.0, 135.0],
        seed=1,
        progress=False,
        renderer_factory=lambda scene, settings, variant: Backlight(),
    )
    for method in ("noniterative", "joint"):
        estimate_dataset(out, method, out=estimates_path(out, method))
    return out


def _copy(blank, tmp_path):
    copy = tmp_path / "set"
    shutil.copytree(blank, copy)
    return copy


def _check_all_failed(scores, methods):
    assert sorted(scores["methods"]) == sorted(methods)
    for method in methods:
        s = scores["methods"][method]
        assert s["method"] == method and s["trials"] == 2 and s["failures"] == 2
        assert [f["trial"] for f in s["failed"]] == [0, 1]
        assert s["failure_reasons"] == {"pin_not_seen": 2}
        assert s["max_error_mm"] is None


def test_every_method_with_estimates_is_scored(blank):
    scores = score_dataset(blank)
    assert scores["dataset"] == str(blank)
    _check_all_failed(scores, ["noniterative", "joint"])


def test_the_methods_asked_for_only(blank):
    _check_all_failed(score_dataset(blank, ["joint"]), ["joint"])
    with pytest.raises(EstimateError, match="has no map estimates"):
        score_dataset(blank, ["map"])


def test_scoring_needs_no_manifest_and_reads_no_image(blank, tmp_path):
    copy = _copy(blank, tmp_path)
    (copy / image_path(0, 1)).write_bytes(b"not a PNG")  # scoring reads the estimates, not the images
    _check_all_failed(score_dataset(copy), ["noniterative", "joint"])
    (copy / "manifest.json").unlink()
    _check_all_failed(score_dataset(copy), ["noniterative", "joint"])


def test_a_truth_of_another_part_is_refused_against_the_manifest(blank, tmp_path):
    copy = _copy(blank, tmp_path)
    other = truth_payload(load_component("table1-4pin"), load_rig("default"), np.deg2rad([0.0, 45.0, 135.0]), 1, 2)
    write_json_atomic(copy / "truth.json", other)
    with pytest.raises(DatasetError, match="does not belong to the manifest"):
        score_dataset(copy)


def test_the_envelope_is_scored_on_the_components_layout(blank, tmp_path):
    copy = _copy(blank, tmp_path)
    estimate_envelope_dataset(copy, out=estimates_path(copy, "envelope"))
    scores = score_dataset(copy, ["envelope"])
    assert list(scores["methods"]) == ["envelope"]
    envelope = scores["methods"]["envelope"]
    # the pitch is the layout's: the 2-pin part's pins sit 6 - (-4.5) = 10.5 mm apart in a row; no
    # envelope pin was measured on blank frames
    assert envelope["trials"] == 2 and envelope["pitch_mm"] == pytest.approx(10.5)
    assert envelope["pitch_error_mm"] == {"n": 0}
    (copy / "manifest.json").unlink()  # the layout then comes from nowhere
    with pytest.raises(DatasetError):
        score_dataset(copy, ["envelope"])


def test_a_dataset_without_estimates_is_refused(blank, tmp_path):
    copy = _copy(blank, tmp_path)
    for method in ("noniterative", "joint"):
        estimates_path(copy, method).unlink()
    with pytest.raises(EstimateError, match="no estimates-METHOD.json"):
        score_dataset(copy)
