"""EMVA 1288's linear camera model: photon transfer, fixed patterns, saturation, the old specs' images.

The measurements are EMVA 1288 release 4.0's: the mean and the temporal variance of a flat field
from two frames (half the variance of their difference), the spatial variances of the average of
L frames less the temporal part sigma_y^2 / L, DSNU1288 = s_y.dark / K and
PRNU1288 = sqrt(s_y^2 - s_y.dark^2) / (mu_y - mu_y.dark).  They are compared with the spec's
figures (the standard's model: mu_y = K mu_e + offset, sigma_y^2 = K^2 (sigma_d^2 + mu_e) + 1/12).
"""

import math
import textwrap

import numpy as np
import pytest

from rig.core import EmvaSpec, SensorSpec, SpecError, load_component, load_rig, round_trip
from rig.data import truth_payload
from rig.render import MitsubaRenderer, RenderSettings, render_view
from rig.sim import Camera, background_dn, describe_scene, fixed_patterns, sensor_model, to_digital

CAMERA = EmvaSpec(
    quantum_efficiency=0.5,
    system_gain_dn_per_e=0.35,
    dark_noise_e=9.0,
    saturation_capacity_e=11000.0,
    dsnu_e=2.5,
    prnu_percent=1.0,
    serial="DFK-0001",
)
BLACK_DN = 64.0  # keeps the dark frames' noise clear of code 0
FLAT = (256, 256)
WINDOW = (300, 200, FLAT[1], FLAT[0])
FRAMES = 16  # L, the frames averaged for the spatial non-uniformities


def _sensor(camera=CAMERA, exposure=0.5, **update) -> SensorSpec:
    return SensorSpec(exposure=exposure, black_level_dn=BLACK_DN, emva=camera.model_copy(update=update))


def _frames(sensor: SensorSpec, count: int, seed: int, linear: float = 1.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    flat = np.full(FLAT, linear)
    return np.stack([to_digital(flat, sensor, rng, WINDOW) for _ in range(count)]).astype(np.float64)


def _mean_and_temporal_variance(frames: np.ndarray) -> tuple[float, float]:
    a, b = frames[0], frames[1]
    return 0.5 * (a.mean() + b.mean()), 0.5 * np.var(a - b)


def _spatial_variance(frames: np.ndarray, temporal: float) -> float:
    return float(np.var(frames.mean(axis=0), ddof=1) - temporal / frames.shape[0])


def test_photon_transfer_mean_and_temporal_variance_follow_the_spec():
    k, sat = CAMERA.system_gain_dn_per_e, CAMERA.saturation_capacity_e
    means, variances = [], []
    for level in (0.0, 0.05, 0.2, 0.5, 0.8):  # fractions of saturation; 0 is the dark frame
        mu_y, var_y = _mean_and_temporal_variance(_frames(_sensor(exposure=1.0), 2, seed=7, linear=level))
        mu_e = level * sat
        assert mu_y == pytest.approx(k * mu_e + BLACK_DN, rel=0.05)
        assert var_y == pytest.approx(k**2 * (CAMERA.dark_noise_e**2 + mu_e) + 1 / 12, rel=0.05)
        means.append(mu_y)
        variances.append(var_y)
    # the photon-transfer method: the slope of variance against mean, both above dark, is K
    slope = np.polyfit(np.subtract(means, means[0]), np.subtract(variances, variances[0]), 1)[0]
    assert slope == pytest.approx(k, rel=0.05)


def test_dsnu_and_prnu_measured_as_emva_1288_does_equal_the_spec():
    k = CAMERA.system_gain_dn_per_e
    dark = _frames(_sensor(), FRAMES, seed=1, linear=0.0)
    bright = _frames(_sensor(exposure=0.5), FRAMES, seed=2)  # 50 % of saturation, as the standard asks
    var_dark, var_bright = _mean_and_temporal_variance(dark)[1], _mean_and_temporal_variance(bright)[1]
    s2_dark, s2_bright = _spatial_variance(dark, var_dark), _spatial_variance(bright, var_bright)
    assert math.sqrt(s2_dark) / k == pytest.approx(CAMERA.dsnu_e, rel=0.05)
    prnu = math.sqrt(s2_bright - s2_dark) / (bright.mean() - dark.mean())
    assert 100 * prnu == pytest.approx(CAMERA.prnu_percent, rel=0.05)


def test_without_fixed_patterns_a_flat_field_is_flat_but_for_the_temporal_noise():
    frames = _frames(_sensor(dsnu_e=0.0, prnu_percent=0.0), FRAMES, seed=3)
    temporal = _mean_and_temporal_variance(frames)[1]
    assert abs(_spatial_variance(frames, temporal)) < 0.05 * temporal / FRAMES


def test_the_output_saturates_at_the_saturation_capacity():
    k, sat = CAMERA.system_gain_dn_per_e, CAMERA.saturation_capacity_e
    frames = _frames(_sensor(exposure=0.8), 2, seed=4, linear=1.5)  # 1.2 x saturation
    assert np.all(frames == round(k * sat + BLACK_DN))
    top = _frames(_sensor(exposure=0.8, system_gain_dn_per_e=0.5), 1, seed=4, linear=1.5)  # the ADC clips first
    assert np.all(top == 4095)


def test_patterns_repeat_across_trials_and_views_and_differ_between_cameras():
    sensor = _sensor(exposure=0.5, dsnu_e=10.0, prnu_percent=3.0, hot_pixel_fraction=1e-3, hot_pixel_dark_e=2000.0)
    other = sensor.model_copy(update={"emva": sensor.emva.model_copy(update={"serial": "DFK-0002"})})
    trial_a, trial_b = _frames(sensor, FRAMES, seed=10).mean(axis=0), _frames(sensor, FRAMES, seed=11).mean(axis=0)
    camera_2 = _frames(other, FRAMES, seed=10).mean(axis=0)
    assert np.corrcoef(trial_a.ravel(), trial_b.ravel())[0, 1] > 0.9  # the pattern dominates
    assert abs(np.corrcoef(trial_a.ravel(), camera_2.ravel())[0, 1]) < 0.05
    hot_a = _frames(sensor, 1, seed=10)[0] > background_dn(sensor) + 300
    hot_b = _frames(sensor, 1, seed=12)[0] > background_dn(sensor) + 300
    expected = 1e-3 * hot_a.size
    assert abs(hot_a.sum() - expected) < 4 * math.sqrt(expected)  # binomial count of hot pixels
    assert np.array_equal(hot_a, hot_b)


def test_a_window_holds_the_pixels_of_the_full_frame_pattern():
    model = CAMERA.model_copy(update={"hot_pixel_fraction": 0.01, "hot_pixel_dark_e": 500.0})
    gain, dark = fixed_patterns(model, (0, 0, 400, 300))
    sub_gain, sub_dark = fixed_patterns(model, (123, 45, 67, 89))
    np.testing.assert_array_equal(sub_gain, gain[45:134, 123:190])
    np.testing.assert_array_equal(sub_dark, dark[45:134, 123:190])


def _old_to_digital(linear, sensor, rng):
    """The sensor model before EMVA 1288 (shot noise, read noise, bit depth), as it was written."""
    electrons = np.clip(np.asarray(linear, np.float64), 0.0, None) * sensor.exposure * sensor.full_well_e
    if sensor.shot_noise:
        electrons = rng.poisson(electrons).astype(np.float64)
    if sensor.read_noise_e > 0:
        electrons = electrons + rng.normal(0.0, sensor.read_noise_e, electrons.shape)
    dn = np.rint(electrons * ((2**sensor.bit_depth - 1) / sensor.full_well_e) + sensor.black_level_dn)
    return np.clip(dn, 0, 2**sensor.bit_depth - 1).astype(np.uint16)


@pytest.mark.parametrize(
    "update",
    [
        {},
        {"exposure": 1.0},
        {"black_level_dn": 100.0, "bit_depth": 16, "full_well_e": 30000.0},
        {"bit_depth": 8, "read_noise_e": 0.0},
        {"shot_noise": False, "exposure": 0.95, "black_level_dn": 7.5},
    ],
)
def test_specs_without_emva_give_the_images_they_always_gave(update):
    sensor = load_rig("default").sensor.model_copy(update=update)
    linear = np.random.default_rng(5).uniform(-0.1, 1.4, (96, 128))
    new = to_digital(linear, sensor, np.random.default_rng(6), (10, 20, 128, 96))
    np.testing.assert_array_equal(new, _old_to_digital(linear, sensor, np.random.default_rng(6)))
    assert sensor_model(sensor).prnu_percent == 0.0 and sensor_model(sensor).dsnu_e == 0.0


def _rig_file(tmp_path, sensor_lines: str):
    text = load_rig("default")._path.read_text()
    head = text[: text.index("[sensor]")]
    path = tmp_path / "lab.toml"
    path.write_text(head + textwrap.dedent(sensor_lines))
    return path


def test_a_rig_file_takes_the_emva_table(tmp_path):
    rig = load_rig(
        _rig_file(
            tmp_path,
            """
            [sensor]
            exposure = 0.7
            bit_depth = 12
            [sensor.emva]
            quantum_efficiency = 0.5
            system_gain_dn_per_e = 0.35
            dark_noise_e = 9.0
            saturation_capacity_e = 11000.0
            dsnu_e = 2.5
            prnu_percent = 1.0
            serial = "DFK-0001"
            """,
        )
    )
    assert rig.sensor.emva == CAMERA and rig.sensor.gain_dn_per_e == 0.35
    assert background_dn(rig.sensor) == pytest.approx(0.7 * 11000 * 0.35)


@pytest.mark.parametrize(
    ("lines", "field", "reason"),
    [
        ("full_well_e = 12000.0\n", "sensor.full_well_e", "its saturation_capacity_e replaces full_well_e"),
        ("read_noise_e = 9.0\n", "sensor.read_noise_e", "its dark_noise_e replaces read_noise_e"),
    ],
)
def test_the_emva_table_refuses_the_fields_it_replaces(tmp_path, lines, field, reason):
    emva = "[sensor.emva]\nquantum_efficiency = 0.5\nsystem_gain_dn_per_e = 0.35\ndark_noise_e = 9.0\n"
    path = _rig_file(tmp_path, f"[sensor]\n{lines}{emva}saturation_capacity_e = 11000.0\n")
    with pytest.raises(SpecError) as caught:
        load_rig(path)
    assert caught.value.field == field and reason in caught.value.reason


def test_a_rig_with_emva_survives_its_own_dump_and_a_copied_default_sensor(tmp_path):
    rig = load_rig("emva-ccd")
    assert type(rig).model_validate(rig.model_dump(mode="json")) == rig
    emva = "[sensor.emva]\nquantum_efficiency = 0.5\nsystem_gain_dn_per_e = 0.35\ndark_noise_e = 9.0\n"
    path = _rig_file(
        tmp_path, f"[sensor]\nfull_well_e = 10000.0\nread_noise_e = 5.0\n{emva}saturation_capacity_e = 1e4\n"
    )
    assert sensor_model(load_rig(path).sensor).dark_noise_e == 9.0


def test_an_emva_figure_out_of_range_names_the_field(tmp_path):
    path = _rig_file(
        tmp_path,
        "[sensor.emva]\nquantum_efficiency = 50.0\nsystem_gain_dn_per_e = 0.35\ndark_noise_e = 9.0\n"
        "saturation_capacity_e = 11000.0\n",
    )
    with pytest.raises(SpecError) as caught:
        load_rig(path)
    assert caught.value.field == "sensor.emva.quantum_efficiency" and "<= 1" in caught.value.reason


@pytest.mark.render
def test_rendered_views_carry_the_cameras_fixed_patterns():
    component = load_component("table1-2pin")
    base = load_rig("default")
    camera = CAMERA.model_copy(update={"dsnu_e": 20.0, "prnu_percent": 3.0})
    rig = base.model_copy(update={"sensor": _sensor(camera, exposure=0.8)})
    window = (0, 0, 256, 128)  # a corner of the frame: only the backlight
    renderer = MitsubaRenderer(describe_scene(component, rig, sections=16), RenderSettings(spp=4), verbose=False)
    truth = round_trip(truth_payload(component, rig, np.deg2rad([0.0, 90.0]), 0, 2))
    views = [(0, 0), (0, 1), (1, 0)]  # (trial, view)
    frames = np.stack(
        [render_view(renderer, rig, Camera.from_spec(rig), truth["trials"][t], window, 0, t, k)[0] for t, k in views]
    ).astype(np.float64)
    gain, dark = fixed_patterns(camera, window)
    k, mu_e = camera.system_gain_dn_per_e, 0.8 * camera.saturation_capacity_e
    expected = k * (mu_e * gain + dark) + BLACK_DN  # each pixel's mean signal
    for frame in frames:
        assert np.corrcoef(frame.ravel(), expected.ravel())[0, 1] > 0.9
    mu_y, var_y = _mean_and_temporal_variance(frames - expected)  # the temporal part alone
    assert var_y == pytest.approx(k**2 * (camera.dark_noise_e**2 + mu_e) + 1 / 12, rel=0.05)
