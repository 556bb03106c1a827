"""truth.json's payload: deterministic in the seed, trial t is rig.sim's trial t of the same seed,
every view's truth is that trial's pose at that view, and every truth key is one the manifest check
refuses."""

from pathlib import Path

import numpy as np
import pytest

from rig.core import AxisSpec, ComponentSpec, RigSpec, SensorSpec, json_digest, load_component, load_rig, round_trip
from rig.data import SCHEMA_VERSION, TRUTH_KEYS, check_manifest, check_truth, read_json, truth_payload
from rig.sim import Camera, distort_points, draw_trial, points_at_views, trial_rng

COMMANDED = np.deg2rad([30.0, 150.0, 270.0])  # the first view not at 0: shaft angles differ from true angles


@pytest.fixture(scope="module")
def part():
    return load_component("table1-2pin")


@pytest.fixture(scope="module")
def rig():
    return load_rig("default")


def test_the_same_seed_gives_the_same_truth_and_another_seed_another(part, rig):
    first = round_trip(truth_payload(part, rig, COMMANDED, 3, 2))
    assert round_trip(truth_payload(part, rig, COMMANDED, 3, 2)) == first
    assert json_digest(truth_payload(part, rig, COMMANDED, 4, 2)) != json_digest(first)
    assert round_trip(truth_payload(part, rig, COMMANDED, 3, 1))["trials"] == first["trials"][:1]  # t is t's own


@pytest.mark.parametrize("seed", [0, 11])
def test_trial_t_is_the_simulations_trial_t_of_the_same_seed(part, rig, seed):
    truth = truth_payload(part, rig, COMMANDED, seed, 3)
    assert [t["trial"] for t in truth["trials"]] == [0, 1, 2]
    for t, entry in enumerate(truth["trials"]):
        d = draw_trial(part, rig, COMMANDED, trial_rng(seed, t))
        assert np.array_equal(entry["tips_mm"], d.tips_mm)
        assert entry["grip"] == {
            "offset_x_mm": d.grip.offset_x_mm,
            "offset_z_mm": d.grip.offset_z_mm,
            "rotation_rad": d.grip.rotation_rad,
        }
        assert np.array_equal(entry["true_angles_rad"], d.true_angles_rad)
        assert np.array_equal(entry["shaft_angles_rad"], d.shaft_angles_rad)
        assert np.array_equal(entry["runout_mm"], d.runout_mm)


def test_the_payload_holds_the_format(part, rig):
    truth = truth_payload(part, rig, COMMANDED, 0, 1)
    assert truth["schema_version"] == SCHEMA_VERSION
    assert truth["frame"] == "R at the first view's true pose, mm"
    assert truth["pins"] == ["P1", "P2"]
    trial = truth["trials"][0]
    assert trial["true_angles_rad"][0] == 0.0  # view angles from the first view
    assert trial["shaft_angles_rad"][0] == COMMANDED[0]
    assert np.array_equal(trial["axes"], [[0.0, 1.0, 0.0]] * 2)
    assert [v["view"] for v in trial["views"]] == [0, 1, 2]
    assert all(v["pins"][0]["pin"] == "P1" for v in trial["views"])


def test_each_views_truth_is_the_trials_pose_at_that_view(part, rig):
    trial = truth_payload(part, rig, COMMANDED, 2, 1)["trials"][0]
    camera = Camera.from_spec(rig)
    tips_at_views = points_at_views(trial["tips_mm"], trial["true_angles_rad"], trial["runout_mm"])
    for k, view in enumerate(trial["views"]):
        assert view["true_angle_rad"] == trial["true_angles_rad"][k]
        assert view["shaft_angle_rad"] == trial["shaft_angles_rad"][k]
        assert np.array_equal(view["runout_mm"], trial["runout_mm"][k])
        for i, pin in enumerate(view["pins"]):
            assert np.allclose(pin["tip_mm"], tips_at_views[k, i], atol=1e-9)
            assert np.allclose(pin["tip_center_uv"], camera.project(pin["tip_mm"]), atol=1e-9)
            assert pin["tip_bottom_uv"][1] > pin["tip_center_uv"][1]  # the near rim images lower
            assert np.allclose(pin["edges_L_uv"][:, 1], 480.0)  # line L of the untilted rig


def test_distortion_adds_the_distorted_points_beside_the_ideal_ones(part, rig):
    plain = truth_payload(part, rig, COMMANDED, 0, 1)["trials"][0]["views"][0]["pins"][0]
    assert not [key for key in plain if key.endswith("_distorted")]
    k = (-0.05, 0.01, 0.0, 0.0, 0.0)
    lens = rig.model_copy(update={"sensor": SensorSpec(distortion=k)})
    pin = truth_payload(part, lens, COMMANDED, 0, 1)["trials"][0]["views"][0]["pins"][0]
    for key in ("tip_center_uv", "tip_bottom_uv", "edges_L_uv"):
        assert np.array_equal(pin[key], plain[key])  # the ideal points stay as they were
        assert np.array_equal(pin[f"{key}_distorted"], distort_points(Camera.from_spec(lens), k, pin[key]))


def _keys(obj) -> set[str]:
    if isinstance(obj, dict):
        return set(obj) | {k for v in obj.values() for k in _keys(v)}
    if isinstance(obj, list):
        return {k for v in obj for k in _keys(v)}
    return set()


# the truth's structure: names that a manifest holds too ("views", "pins") or that carry no truth
STRUCTURE = {"schema_version", "frame", "pins", "trials", "trial", "grip", "views", "view", "pin"}


def test_every_truth_key_is_one_the_manifest_check_refuses(part, rig):
    """A new truth field must be added to TRUTH_KEYS, or a manifest could leak it unnoticed."""
    keys = _keys(round_trip(truth_payload(part, rig, COMMANDED, 0, 1)))
    assert keys - STRUCTURE <= TRUTH_KEYS, sorted(keys - STRUCTURE - TRUTH_KEYS)


def test_every_truth_key_of_a_distorted_lens_is_one_the_manifest_check_refuses(part, rig):
    lens = rig.model_copy(update={"sensor": SensorSpec(distortion=(-0.05, 0.0, 0.0, 0.0, 0.0))})
    keys = _keys(round_trip(truth_payload(part, lens, COMMANDED, 0, 1)))
    assert keys - STRUCTURE <= TRUTH_KEYS, sorted(keys - STRUCTURE - TRUTH_KEYS)


def test_the_shipped_rendered_truth_is_the_payload_of_its_settings():
    """tests/data/regress-4pin was rendered by the rig: its truth.json is truth_payload of its manifest."""
    folder = Path(__file__).parents[3] / "tests/data/regress-4pin"
    settings = check_manifest(folder)["settings"]
    payload = truth_payload(
        ComponentSpec.model_validate(settings["component"]),
        RigSpec.model_validate(settings["rig"]),
        np.deg2rad(settings["commanded_deg"]),
        settings["seed"],
        settings["trials"],
    )
    _assert_same(round_trip(payload), check_truth(folder))


def _assert_same(a, b, where="truth"):
    """Equal structure, strings and flags; numbers equal to 1e-9 (another machine's last bits)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            _assert_same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and not isinstance(a, bool):
        assert isinstance(b, (int, float)) and abs(a - b) <= 1e-9 * max(1.0, abs(a)), (where, a, b)
    else:
        assert a == b and type(a) is type(b), (where, a, b)


MAIN_TRUTH = Path(__file__).parents[3] / "tests/data/truth-main"


def _max_differences(new, old, where="", out=None):
    """{path with indices dropped: largest |new - old|} over every number; other leaves must be equal."""
    out = {} if out is None else out
    if isinstance(new, dict):
        assert isinstance(old, dict) and new.keys() == old.keys(), where
        for key in new:
            _max_differences(new[key], old[key], f"{where}.{key}", out)
    elif isinstance(new, list):
        assert isinstance(old, list) and len(new) == len(old), where
        for i, (x, y) in enumerate(zip(new, old)):
            # the u and v of a point are kept apart
            point = len(new) == 2 and all(isinstance(v, float) for v in new)
            _max_differences(x, y, f"{where}[{i}]" if point else where, out)
    elif isinstance(new, float) and not isinstance(new, bool):
        assert isinstance(old, (int, float)), where
        out[where] = max(out.get(where, 0.0), abs(new - old))
    else:
        assert new == old and type(new) is type(old), (where, new, old)
    return out


@pytest.mark.parametrize("case", ["dp15", "table1-4pin-tilted-distorted", "rounded-4pin-tilted"])
def test_the_truth_is_the_stored_truth_of_the_implementation_before_vectorisation(case):
    """tests/data/truth-main holds truth_payload's output on main before views_truth (one
    Nelder-Mead search per pin and view for the tip's lowest point).  Every value agrees to 1e-12
    except the u of that lowest point on a tilted axis (and so its distorted u and v): v is flat
    there, so the old search left u up to 5e-6 px off the true argmax (the next tests pin the new
    one to independent searches)."""
    stored = read_json(MAIN_TRUTH / f"{case}.json")
    component, rig = ComponentSpec.model_validate(stored["component"]), RigSpec.model_validate(stored["rig"])
    commanded = np.deg2rad(stored["commanded_deg"])
    new = round_trip(truth_payload(component, rig, commanded, stored["seed"], stored["trials"]))
    differences = _max_differences(new, stored["truth"])
    loose = {f".trials.views.pins.tip_bottom_uv{k}" for k in ("[0]", "_distorted[0]", "_distorted[1]")}
    assert {k: d for k, d in differences.items() if k not in loose and d > 1e-12} == {}
    tilted = any(rig.axis.tilt_deg)
    assert max(differences.get(k, 0.0) for k in loose) <= (1e-5 if tilted else 1e-12)


def _vertex_u(camera, centre, rho):
    """u of the lowest image point of a horizontal circle, from a quadratic fit of v(phi) near its
    largest sample (independent of the closed form under test)."""

    def point(phi):
        return centre + np.stack([rho * np.sin(phi), 0.0 * phi, rho * np.cos(phi)], axis=-1)

    phis = np.linspace(0.0, 2 * np.pi, 3600, endpoint=False)
    start = phis[np.argmax(camera.project(point(phis))[:, 1])]
    h = np.linspace(-1e-3, 1e-3, 401)
    v = camera.project(point(start + h))[:, 1]
    a, b, _ = np.polyfit(h, v - v.mean(), 2)
    return camera.project(point(np.array(start - b / (2 * a))))[0]


def test_the_lowest_point_of_a_rim_is_the_vertex_of_v_along_the_rim(rig):
    tilted = rig.model_copy(update={"axis": AxisSpec(tilt_deg=(0.3, -0.2))})
    camera = Camera.from_spec(tilted)
    part = load_component("dp15")  # chamfered: the lowest point is on the rim of radius r - c
    trial = truth_payload(part, tilted, np.deg2rad([0.0, 100.0, 220.0]), 1, 1)["trials"][0]
    for view in trial["views"]:
        for spec, pin in zip(part.pins, view["pins"]):
            u = _vertex_u(camera, pin["tip_mm"], spec.diameter_mm / 2 - spec.tip_size_mm)
            assert abs(pin["tip_bottom_uv"][0] - u) < 1e-7


def test_the_lowest_point_of_a_rounded_tip_is_the_lowest_of_its_fillet(rig):
    tilted = rig.model_copy(update={"axis": AxisSpec(tilt_deg=(0.3, -0.2))})
    camera = Camera.from_spec(tilted)
    part = load_component("table1-2pin").model_dump(mode="json")
    for pin in part["pins"]:
        pin["tip"], pin["tip_size_mm"] = "rounded", 0.2
    part = ComponentSpec.model_validate(part)
    trial = truth_payload(part, tilted, np.deg2rad([0.0, 75.0, 160.0, 290.0]), 2, 1)["trials"][0]
    phi, t = np.meshgrid(np.linspace(0.0, 2 * np.pi, 1441), np.linspace(-np.pi / 2, 0.0, 201))
    for view in trial["views"]:
        for spec, pin in zip(part.pins, view["pins"]):
            r, c = spec.diameter_mm / 2, spec.tip_size_mm
            rho, h = r - c + c * np.cos(t), c + c * np.sin(t)
            surface = pin["tip_mm"] + np.stack([rho * np.sin(phi), h, rho * np.cos(phi)], axis=-1)
            v = camera.project(surface)[..., 1]
            # at least as low as every point of a fine grid over the fillet, and no lower than it by
            # more than the grid's spacing allows
            assert v.max() - 1e-9 <= pin["tip_bottom_uv"][1] <= v.max() + 1e-3
