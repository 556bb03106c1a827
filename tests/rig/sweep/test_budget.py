"""rig budget: the source registry, the analytic budget against run_cell, resume and refusal, the
report, and a tiny rendered budget whose single-source rows are those of rig validate."""

import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rig.cli import main
from rig.core import ComponentSpec, RigSpec, SweepError, UsageError, load_component, load_rig
from rig.evaluate import ESTIMATORS
from rig.harness import run_cell
from rig.sim import Scenario
from rig.sweep import SOURCES, ideal_specs, load_sweep, run_budget, source_specs, toml_text

RIGS = Path(__file__).resolve().parents[3] / "scenes" / "rigs"


def _every_source_on() -> RigSpec:
    """The default rig with every source of the registry away from its ideal."""
    data = load_rig("default").model_dump()
    data["axis"] = {"tilt_deg": (0.2, -0.1), "calibration_error_deg": (0.01, 0.02)}
    data["camera"]["f_number"] = 8.0
    data["optics"].update(diffraction=True, vignetting_cos4=True)
    data["backlight"].update(falloff_at_corner=0.1, texture_amplitude=0.01, veiling_glare_fraction=0.02)
    data["sensor"]["distortion"] = (-0.05, 0.01, 0.0, 0.0, 0.0)
    data["sensor"]["calibration_distortion"] = (-0.049, 0.01, 0.0, 0.0, 0.0)
    data["sensor"]["emva"] = {
        "quantum_efficiency": 0.6,
        "system_gain_dn_per_e": 0.4,
        "dark_noise_e": 6.0,
        "saturation_capacity_e": 10000.0,
        "prnu_percent": 0.5,
        "dsnu_e": 2.0,
    }
    return RigSpec.model_validate(data)


def _every_pin_deviation_on() -> ComponentSpec:
    """The 2-pin part with bent, toleranced, oval, tin-plated leads."""
    data = load_component("table1-2pin").model_dump()
    for pin in data["pins"]:
        pin.update(
            tilt_bound_deg=1.0, diameter_tolerance_mm=0.05, out_of_round_ratio=1.1, finish="tin", roughness_alpha=0.2
        )
    return ComponentSpec.model_validate(data)


def test_every_source_is_live_alone_and_off_is_its_own():
    part, rig = _every_pin_deviation_on(), _every_source_on()
    ideal = ideal_specs(part, rig)
    assert len({s.name for s in SOURCES}) == len(SOURCES)
    for s in SOURCES:
        alone = source_specs(s.name, part, rig)
        assert alone != ideal, f"{s.name} changes nothing at this rig's level"
        assert s.off(*alone) == ideal, f"{s.name}: turning it off in its cell does not give the ideal"
        for other in SOURCES:
            if other is not s:  # disjoint fields: another source's off leaves this cell as it is
                assert other.off(*alone) == alone, f"{other.name} touches {s.name}'s fields"
    # every source at once off is the ideal, and every source on is the rig itself
    assert ideal_specs(*ideal) == ideal


def test_source_specs_by_hand():
    """The shaft's cell on the default rig, written out field by field."""
    rig = load_rig("default")
    data = rig.model_dump()
    data["runout"].update(amplitude_um=0.0, tolerance_um=5.0)  # the checks keep the rig's stated tolerances
    data["grip"].update(offset_mm=0.0, rotation_deg=0.0, placement_tolerance_mm=1.0, placement_tolerance_deg=1.0)
    data["shaft"]["tolerance_deg"] = 0.5
    data["image"].update(noise_um=0.0, quantisation_px=0.0)
    data["sensor"].update(shot_noise=False, read_noise_e=0.0)
    assert source_specs("shaft", load_component("dp15"), rig)[1] == RigSpec.model_validate(data)
    # a rendered budget leaves the analytic image errors as they are (the MAP prior reads them)
    data["image"].update(noise_um=1.2, quantisation_px=0.2)
    assert source_specs("shaft", load_component("dp15"), rig, "rendered")[1] == RigSpec.model_validate(data)
    with pytest.raises(UsageError, match="no error source 'belt'"):
        source_specs("belt", load_component("dp15"), rig)


def test_every_cell_is_checked_by_the_rigs_limits():
    """Every source's cell, the ideal one and the rig itself give the same limits to the fits'
    plausibility checks: the same tip allowances, and the same verdict on the same fitted angles."""
    from rig.evaluate import angle_check, volume_limits_mm

    part, rig = _every_pin_deviation_on(), _every_source_on()
    commanded = np.asarray(rig.shooting.angles_deg)
    across, along = volume_limits_mm(part, rig)
    # the bent lead's lean, 8 sin(1 deg), and the grip's 2 (sqrt(2) + r pi/180) mm, with 5 um of runout
    radius = np.hypot(*np.asarray(part.layout_xz_mm).T)
    assert across == pytest.approx(2 * (math.sqrt(2) + radius * math.pi / 180) + 8 * math.sin(math.pi / 180) + 0.055)
    fitted = np.deg2rad(commanded - commanded[0] + np.r_[0.0, 2.0, [0.0] * (len(commanded) - 2)])
    verdict = angle_check(fitted, commanded, part, rig)
    assert verdict is not None and "allow 1.5" in verdict[1]  # the uniform 0.5 deg model's 1.49 deg and the runout's
    for label, (c, r) in [("ideal", ideal_specs(part, rig))] + [
        (s.name, source_specs(s.name, part, rig)) for s in SOURCES
    ]:
        a, b = volume_limits_mm(c, r)
        assert np.array_equal(a, across) and np.array_equal(b, along), label
        assert angle_check(fitted, commanded, c, r) == verdict, label


def test_toml_text_loads_back(tmp_path):
    for spec, loader in ((load_component("dp15"), load_component), (_every_source_on(), load_rig)):
        path = tmp_path / f"{spec.name}.toml"
        path.write_text(toml_text(spec))
        tomllib.loads(path.read_text())
        assert loader(str(path)) == spec


@pytest.fixture(scope="module")
def analytic(tmp_path_factory):
    out = tmp_path_factory.mktemp("budget") / "analytic"
    argv = ["budget", "--component", "table1-3pin", "--trials", "5", "--seed", "4", "--mode", "analytic"]
    assert main([*argv, "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return out, argv


def test_analytic_rows_are_run_cells_on_the_same_trials(analytic):
    out, _ = analytic
    budget = json.loads((out / "budget.json").read_text())
    part, rig = load_component("table1-3pin"), load_rig("default")
    status = {r["source"]: r["status"] for r in budget["sources"]}
    assert status == {
        "shaft": "run",
        "runout": "run",
        "grip": "run",
        "axis_tilt": "at_ideal",
        "axis_calibration": "at_ideal",
        "image_noise": "run",
        "sensor_noise": "other_mode",
        "sensor_pattern": "other_mode",
        "distortion": "at_ideal",
        "aperture": "other_mode",
        "vignetting": "other_mode",
        "backlight_texture": "other_mode",
        "glare": "other_mode",
        "bent_pins": "at_ideal",
        "pin_sections": "other_mode",
        "shiny_leads": "other_mode",
    }
    run = [r["source"] for r in budget["sources"] if r["status"] == "run"]
    cells = {name: source_specs(name, part, rig, "analytic") for name in run}
    cells["ideal"], cells["all"] = ideal_specs(part, rig, "analytic"), (part, rig)
    rows = {r["source"]: r["figures"] for r in budget["sources"] if r["status"] == "run"}
    rows["ideal"], rows["all"] = budget["ideal"]["figures"], budget["all"]["figures"]
    for label, (c, r) in cells.items():
        for m in ESTIMATORS:
            s = run_cell(Scenario.from_specs(c, r), m, 5, 4).summary([p.name for p in c.pins])
            assert rows[label][f"{m}.max_error_mm"] == s["max_error_mm"], (label, m)
    singles = [f for name, f in rows.items() if name not in ("ideal", "all")]
    for m in ESTIMATORS:
        key = f"{m}.max_error_mm"
        assert budget["rss"][key] == pytest.approx(math.sqrt(sum(f[key] ** 2 for f in singles)), rel=1e-12)
    ranked = [rows[n]["joint.max_error_mm"] for n in budget["ranked"]]
    assert ranked == sorted(ranked, reverse=True) and set(budget["ranked"]) == set(rows) - {"ideal", "all"}
    # the ideal analytic rig has nothing left to err: round-off only
    assert max(budget["ideal"]["figures"][f"{m}.max_error_mm"] for m in ESTIMATORS) < 1e-9
    # the budget's sweep file: one cell per run source, ideal and all, every one on the budget's seed
    sweep = load_sweep(out / "sweep.toml")
    assert [c.key for c in sweep.cells] == [f"rig=specs/{n}.toml" for n in ["ideal", *run, "all"]]
    assert {c.seed for c in sweep.cells} == {4}
    csv = (out / "budget.csv").read_text().splitlines()
    assert csv[0].startswith("rank,source,status,noniterative.max_error_mm") and len(csv) == 1 + len(SOURCES) + 3
    assert (out / "budget.png").read_bytes()[1:4] == b"PNG"


def test_budget_resumes_and_refuses_another(analytic, capsys):
    out, argv = analytic
    before = (out / "budget.json").read_text()
    assert main([*argv, "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert "0 computed, 30 already done" in capsys.readouterr().out
    after = json.loads((out / "budget.json").read_text())
    assert {k: v for k, v in after.items() if k != "run"} == {k: v for k, v in json.loads(before).items() if k != "run"}
    argv6 = [a if a != "5" else "6" for a in argv]
    assert main([*argv6, "--out", str(out), "--quiet"]) == 2
    assert "holds a different budget (sweep.toml differ)" in capsys.readouterr().err
    with pytest.raises(SweepError, match="not empty and holds no budget"):
        run_budget("table1-3pin", "default", 5, out / "specs", mode="analytic")
    with pytest.raises(UsageError, match="rank_by: 'envelope.abs_pitch_error_max_mm' is not a figure"):
        run_budget("table1-3pin", "default", 5, out, mode="analytic", rank_by="envelope.abs_pitch_error_max_mm")


def test_budget_report(analytic, capsys):
    out, _ = analytic
    assert main(["report", str(out)]) == 0
    html = (out / "report.html").read_text()
    budget = json.loads((out / "budget.json").read_text())
    top = budget["ranked"][0]
    cell = re.search(rf'data-key="budget\.{top}\.joint\.max_error_mm">([^<]+)<', html)
    assert cell and float(cell.group(1)) == pytest.approx(
        next(r for r in budget["sources"] if r["source"] == top)["figures"]["joint.max_error_mm"], abs=1e-5
    )
    assert "Error sources" in html and "Failures by reason" in html  # the sweep's page follows


@pytest.mark.render
def test_rendered_single_sources_are_rig_validate(tmp_path):
    """Two sources alone on a 2-pin part, 2 trials at 4 spp: each source's row is rig validate's with
    that source's rig, written here by hand from the default rig's TOML."""
    from distributed import Client

    text = (RIGS / "default.toml").read_text()
    base = re.sub(r"amplitude_um = 5.0", "amplitude_um = 0.0", text)
    base = re.sub(r"offset_mm = 1.0", "offset_mm = 0.0", base)
    base = re.sub(r"rotation_deg = 1.0", "rotation_deg = 0.0", base).replace("spp = 64", "spp = 4")
    # the fits' checks keep the default rig's stated tolerances
    base = base.replace("[runout]", "[runout]\ntolerance_um = 5.0").replace("[shaft]", "[shaft]\ntolerance_deg = 0.5")
    base = base.replace("[grip]", "[grip]\nplacement_tolerance_mm = 1.0\nplacement_tolerance_deg = 1.0")
    (tmp_path / "base.toml").write_text(base)
    shaft_only = base.replace("shot_noise = true", "shot_noise = false").replace(
        "read_noise_e = 5.0", "read_noise_e = 0.0"
    )
    noise_only = base.replace("amplitude_deg = 0.5", "amplitude_deg = 0.0")
    (tmp_path / "shaft.toml").write_text(shaft_only)
    (tmp_path / "noise.toml").write_text(noise_only)
    out = tmp_path / "budget"
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0") as client:
        budget = run_budget("table1-2pin", str(tmp_path / "base.toml"), 2, out, seed=5, client=client, progress=False)
    assert budget["ranked"] and {r["source"] for r in budget["sources"] if r["status"] == "run"} == {
        "shaft",
        "sensor_noise",
    }
    rows = {r["source"]: r["figures"] for r in budget["sources"] if r["status"] == "run"}
    for source, rig_file in (("shaft", "shaft.toml"), ("sensor_noise", "noise.toml")):
        ds, js = tmp_path / f"validate-{source}", tmp_path / f"{source}.json"
        rig_path = str(tmp_path / rig_file)
        argv = ["validate", "--component", "table1-2pin", "--rig", rig_path, "--trials", "2", "--seed", "5"]
        assert main([*argv, "--out", str(ds), "--json", str(js)]) == 0
        v = json.loads(js.read_text())["methods"]
        for m in ESTIMATORS:
            assert rows[source][f"{m}.max_error_mm"] == v[m]["max_error_mm"], (source, m)
        for k in ("mean", "std", "max"):
            assert rows[source][f"envelope.abs_pitch_error_{k}_mm"] == v["envelope"]["abs_pitch_error_mm"][k]
        # the budget's cell rig is the hand-written one (its name aside)
        cell_rig = load_rig(str(out / "specs" / f"{source}.toml"))
        assert cell_rig.model_copy(update={"name": "x"}) == load_rig(rig_path).model_copy(update={"name": "x"})
    assert np.isfinite(budget["rss"]["joint.max_error_mm"]) and budget["all"]["figures"]["failures"] == 0
