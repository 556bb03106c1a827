"""The plausibility checks' limits come from the stated tolerances: a budget cell that draws one
source alone (the grip exact) still accepts what the part and rig allow, and still refuses what
no tolerance allows.  Analytic trials of DP15 with tin leads on the realistic rig."""

import numpy as np
import pytest

from pipeline.camera import rotate_about_axis
from rig.core import load_component, load_rig
from rig.evaluate import angle_check, assess_fit, fit_trial, part_model, volume_check, volume_limits_mm
from rig.sim import Scenario, rig_calibration, simulate_trial, trial_rng
from rig.sweep import source_specs

TRIALS = 6


def _cell(source):
    return source_specs(source, load_component("dp15-tin"), load_rig("realistic"), "analytic")


def _fitted(part, rig, trial):
    scenario, model = Scenario.from_specs(part, rig), part_model(part, rig)
    sim = simulate_trial(scenario, trial_rng(0, trial))
    commanded = np.rad2deg(np.asarray(scenario.commanded_rad))
    valid = np.ones(sim.observations_uv.shape[:2], bool)
    calibration = rig_calibration(rig)
    record = fit_trial("joint", scenario, sim.observations_uv, valid, commanded, calibration, model)
    record.update(valid=valid, hidden=~valid, merged=~valid)
    checked = assess_fit(record, "joint", scenario, sim.observations_uv, commanded, calibration, model)
    return sim, record, checked, commanded


def _off_nominal_mm(part, rig, tips, commanded):
    nominal = rotate_about_axis(part_model(part, rig).nominal_tips_mm(), np.deg2rad(commanded[0]))
    return np.hypot(tips[:, 0] - nominal[:, 0], tips[:, 2] - nominal[:, 2])


def test_bent_leads_alone_are_not_refused():
    """The bent-pins cell: the grip exact and no runout drawn, the leads bent up to 0.5 deg. The
    true tips lie up to 8 sin(0.5 deg) = 70 um off nominal, more than the 0.05 mm the drawn grip
    (0) and runout (0) alone would allow; every trial keeps its estimate."""
    part, rig = _cell("bent_pins")
    assert rig.grip.offset_mm == 0.0 and rig.runout.amplitude_um == 0.0 and part.pins[0].tilt_bound_deg == 0.5
    worst = 0.0
    for t in range(TRIALS):
        sim, record, checked, commanded = _fitted(part, rig, t)
        worst = max(worst, _off_nominal_mm(part, rig, sim.tips_mm, commanded).max())
        assert checked["reason"] is None, checked.get("error")
        err = np.abs(np.asarray(record["tips_mm"]) - sim.tips_mm).max()
        assert err < 0.02  # the kept estimate is the part where it is
    assert worst > 0.05, "no trial bent a lead beyond the exact grip's margin: the test shows nothing"
    assert worst <= 8.0 * np.sin(np.deg2rad(0.5)) + 1e-9


def test_runout_alone_is_not_refused():
    """The runout cell: the shaft drawn exact, 10 um of runout. The joint fit's view angles move
    by more than the 0.05 deg margin of an exact shaft in some view; the stated drive and runout
    allow it."""
    part, rig = _cell("runout")
    assert rig.shaft.amplitude_deg == 0.0 and rig.runout.amplitude_um == 10.0
    widest = 0.0
    for t in range(TRIALS):
        sim, record, checked, commanded = _fitted(part, rig, t)
        assert checked["reason"] is None, checked.get("error")
        deviation = np.asarray(record["view_angles_rad"]) - np.deg2rad(commanded - commanded[0])
        widest = max(widest, np.rad2deg(np.abs(deviation)).max())
    assert widest > 0.05, "the runout moved no fitted angle beyond the exact shaft's margin: the test shows nothing"


def test_far_outside_every_tolerance_is_still_refused():
    """Tips 0.1 mm beyond the allowance of the cell, and a view angle 10 deg off (a slipped belt),
    are refused; with a precise fixture stated (placement tolerance 0) a tip 0.2 mm off, beyond a
    0.5 deg lead's 70 um, 10 um of runout and the 0.05 mm margin, is refused too."""
    part, rig = _cell("bent_pins")
    sim, record, checked, commanded = _fitted(part, rig, 0)
    across, _ = volume_limits_mm(part, rig)
    nominal = rotate_about_axis(part_model(part, rig).nominal_tips_mm(), np.deg2rad(commanded[0]))
    moved = nominal + [across.max() + 0.1, 0.0, 0.0]
    assert volume_check(moved, commanded, part, rig)[0] == "outside_calibrated_volume"
    slipped = np.deg2rad(commanded - commanded[0] + np.r_[0.0, 0.0, 10.0, [0.0] * (len(commanded) - 3)])
    assert angle_check(slipped, commanded, part, rig)[0] == "angle_beyond_model"

    fixture = rig.model_copy(
        update={"grip": rig.grip.model_copy(update={"placement_tolerance_mm": 0.0, "placement_tolerance_deg": 0.0})}
    )
    assert volume_check(nominal + [0.12, 0.0, 0.0], commanded, part, fixture) is None  # 0.12 < 0.05 + 0.07 + 0.01
    code, message = volume_check(nominal + [0.2, 0.0, 0.0], commanded, part, fixture)
    assert code == "outside_calibrated_volume" and "bend tolerance (0.5 deg)" in message


@pytest.mark.parametrize("bend_deg", [0.5, 3.0])
def test_bent_lead_allowance_is_the_leans_reach(bend_deg):
    """The allowance a bend tolerance adds is the farthest a lead's tip can lean: checked against
    the simulator's bent tips (drawn over the cone, the farthest near its rim) and their drop."""
    part = load_component("dp15-tin")
    pins = [p.model_copy(update={"tilt_bound_deg": bend_deg}) for p in part.pins]
    part = part.model_copy(update={"pins": pins})
    base = load_rig("realistic")
    rig = base.model_copy(
        update={
            "grip": base.grip.model_copy(
                update={
                    "offset_mm": 0.0,
                    "rotation_deg": 0.0,
                    "placement_tolerance_mm": 0.0,
                    "placement_tolerance_deg": 0.0,
                }
            ),
            "runout": base.runout.model_copy(update={"amplitude_um": 0.0, "tolerance_um": 0.0}),
        }
    )
    across, along = volume_limits_mm(part, rig)
    scenario = Scenario.from_specs(part, rig)
    off, drop = [], []
    for t in range(40):
        sim = simulate_trial(scenario, trial_rng(1, t))
        off.append(_off_nominal_mm(part, rig, sim.tips_mm, np.rad2deg(scenario.commanded_rad)))
        drop.append(np.abs(sim.tips_mm[:, 1] - rig.grip.tip_y_mm))
    off, drop = np.concatenate(off), np.concatenate(drop)
    margin = across[0] - off.max()
    assert 0.05 - 1e-9 <= margin < 0.05 + 0.1 * 8.0 * np.sin(np.deg2rad(bend_deg))  # the reach, nearly attained
    assert drop.max() <= along[0] - 0.5 + 1e-12
