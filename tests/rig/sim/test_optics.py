"""The lens's diffraction and the illumination's non-uniformity (rig.sim._optics), checked against
computations made here: numerical integrals of the Airy pattern, the thin lens's geometry, the
chief ray's angle and the texture's statistics."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import j1

from rig.core import BacklightSpec, OpticsSpec, SpecError, load_rig
from rig.sim import (
    Diffraction,
    airy_encircled_energy,
    airy_psf,
    diffraction_of,
    illuminate,
    illumination_field,
    veiling_glare,
    working_f_number,
)

LAMBDA_MM, N = 0.00055, 8.0


def _airy(r_mm):  # [2 J1(x)/x]^2, unnormalised
    x = math.pi * r_mm / (LAMBDA_MM * N)
    return (2 * j1(x) / x) ** 2 if x > 1e-12 else 1.0


def _ring_integral(f, r_mm):
    """int_0^r 2 pi s f(s) ds, piecewise over the rings (quad on an oscillating integrand)."""
    step = LAMBDA_MM * N
    edges = np.append(np.arange(0.0, r_mm, step), r_mm)
    return sum(quad(lambda s: 2 * math.pi * s * f(s), a, b, limit=100)[0] for a, b in zip(edges[:-1], edges[1:]))


def test_the_airy_pattern_is_normalised_and_its_encircled_energy_is_rayleighs():
    norm = _ring_integral(_airy, 2.0) + 8 * (LAMBDA_MM * N / math.pi) ** 3 / 2.0  # + the tail's ring average
    for r_mm in (0.002, 0.0054, 0.01, 0.05):
        numeric = _ring_integral(_airy, r_mm) / norm
        assert float(airy_encircled_energy(r_mm, LAMBDA_MM, N)) == pytest.approx(numeric, abs=2e-5)
        scaled = _ring_integral(lambda s: float(airy_psf(s, LAMBDA_MM, N)), r_mm)
        assert scaled == pytest.approx(numeric, abs=2e-4)
    # the first dark ring
    assert float(airy_psf(1.2197 * LAMBDA_MM * N, LAMBDA_MM, N)) < 1e-6 * float(airy_psf(0.0, LAMBDA_MM, N))


def test_the_truncation_radius_holds_the_stated_energy_and_a_band_spreads_it():
    mono = Diffraction((LAMBDA_MM,), N, 0.0048)
    r_mm = mono.radius_px * 0.0048
    norm = _ring_integral(_airy, 2.0) + 8 * (LAMBDA_MM * N / math.pi) ** 3 / 2.0
    assert _ring_integral(_airy, r_mm) / norm == pytest.approx(0.995, abs=2e-4)
    band = Diffraction((0.00045, 0.00055, 0.00065), N, 0.0048)
    r_px = 3.0
    expected = np.mean([airy_encircled_energy(r_px * 0.0048, w, N) for w in band.wavelengths_mm])
    assert float(band.encircled_energy(r_px)) == pytest.approx(float(expected), abs=1e-12)
    assert float(Diffraction((0.00045,), N, 0.0048).encircled_energy(r_px)) > expected
    assert float(Diffraction((0.00065,), N, 0.0048).encircled_energy(r_px)) < expected


def test_the_pixel_kernel_is_symmetric_and_holds_the_truncated_energy():
    psf = Diffraction((LAMBDA_MM,), N, 0.0048)
    tail, half = psf.pixel_kernel("tail")
    core, core_half = psf.pixel_kernel("core")
    n = tail.shape[0]
    per_px = (n - 1) / (2 * half)  # nodes per pixel
    assert per_px == round(per_px) and round(per_px) % 2 == 0
    assert (core.shape[0] - 1) / (2 * core_half) == per_px
    pad = (n - core.shape[0]) // 2
    table = tail + np.pad(core, pad)  # the two parts on one grid: the whole kernel
    assert np.array_equal(table, table[::-1]) and np.allclose(table, table.T, atol=1e-15)
    assert table.sum() / per_px**2 == pytest.approx(0.995, abs=1e-3)
    # the core is the Airy disc to its first dark ring
    norm = _ring_integral(_airy, 2.0) + 8 * (LAMBDA_MM * N / math.pi) ** 3 / 2.0
    assert core.sum() / per_px**2 == pytest.approx(_ring_integral(_airy, 1.2197 * LAMBDA_MM * N) / norm, abs=1e-3)
    # its x-marginal is the box (width 1 px) convolved with the line-spread function: its variance
    # is 1/12 plus the truncated pattern's (about half its mean squared radius)
    x = (np.arange(n) - (n - 1) / 2) / per_px
    marginal = table.sum(axis=0)
    var = float((marginal * x**2).sum() / marginal.sum())
    r = np.linspace(0.0, psf.radius_px, 200001)
    psf_r = np.array([_airy(s * 0.0048) for s in r[::50]])
    r_coarse = r[::50]
    second = np.trapezoid(psf_r * r_coarse**3, r_coarse) / np.trapezoid(psf_r * r_coarse, r_coarse) / 2
    assert var == pytest.approx(1 / 12 + second, rel=0.01)
    with pytest.raises(ValueError, match="part must be core or tail"):
        psf.pixel_kernel("all")


def test_the_tail_weights_are_the_pattern_beyond_its_first_ring_integrated_over_a_pixel():
    """Weights at whole-pixel offsets against the truncated Airy pattern integrated here over the
    offset pixel's square (2-D quadrature, normalised by the truncated energy)."""
    from scipy.integrate import dblquad

    psf = Diffraction((LAMBDA_MM,), N, 0.0048)
    weights, core_share = psf.tail_weights()
    reach = (weights.shape[0] - 1) // 2
    assert reach == math.floor(psf.radius_px + 0.5)
    assert np.array_equal(weights, weights[::-1]) and np.array_equal(weights, weights.T)
    assert core_share + float(weights.sum()) == 1.0 and weights[reach, reach] == 0.0
    first_ring, outer = 1.2197 * LAMBDA_MM * N / 0.0048, psf.radius_px
    norm = _ring_integral(_airy, outer * 0.0048) * 1e-3  # per mm^2 -> the same per px^2 units below

    def ring_part(x, y):
        r = math.hypot(x, y)
        return _airy(r * 0.0048) * 0.0048**2 * 1e-3 if first_ring < r <= outer else 0.0

    for dy, dx in ((0, 2), (1, 2), (0, 5), (3, 4), (0, 20), (7, 24)):
        pixel, _ = dblquad(ring_part, dy - 0.5, dy + 0.5, dx - 0.5, dx + 0.5, epsabs=1e-12, epsrel=1e-6)
        assert weights[reach + dy, reach + dx] == pytest.approx(pixel / norm, rel=0.01, abs=1e-7)
    assert core_share == pytest.approx(_ring_integral(_airy, first_ring * 0.0048) / (norm * 1e3), abs=2e-3)


def test_the_tail_is_added_exactly_whatever_the_window():
    """apply_tail against the same sum in integer arithmetic (a direct convolution), on a random
    source; a sub-window with its own source gives the same pixels."""
    from scipy.signal import convolve2d

    from rig.sim import TAIL_SOURCE_BITS, TAIL_WEIGHT_BITS

    psf = Diffraction((LAMBDA_MM,), N, 0.0048)
    weights, core_share = psf.tail_weights()
    n = (weights.shape[0] - 1) // 2
    rng = np.random.default_rng(3)
    source = rng.random((30 + 2 * n, 40 + 2 * n)) * np.where(rng.random((30 + 2 * n, 40 + 2 * n)) < 0.5, 1.0, 8.0)
    core = rng.random((30, 40)).astype(np.float32)
    out = psf.apply_tail(core, source)
    units = np.rint(source * 2.0**TAIL_SOURCE_BITS).astype(np.int64)
    exact = convolve2d(units, np.rint(weights * 2.0**TAIL_WEIGHT_BITS).astype(np.int64), mode="valid")
    expected = core_share * core.astype(np.float64) + exact * 2.0 ** -(TAIL_SOURCE_BITS + TAIL_WEIGHT_BITS)
    assert out.dtype == np.float32 and np.array_equal(out, expected.astype(np.float32))
    part = psf.apply_tail(core[5:12, 20:31], source[5 : 12 + 2 * n, 20 : 31 + 2 * n])
    assert np.array_equal(part, out[5:12, 20:31])
    with pytest.raises(ValueError, match="widened by"):
        psf.apply_tail(core, source[1:])
    with pytest.raises(ValueError, match="beyond"):
        psf.apply_tail(core, source * 2)


def test_the_working_f_number_is_the_sensor_distance_over_the_pupil():
    rig = load_rig("default")
    camera = rig.camera.model_copy(update={"f_number": 5.6, "focus_distance_mm": 110.0})
    rig = rig.model_copy(update={"camera": camera, "optics": OpticsSpec(diffraction=True, wavelength_nm=650.0)})
    focal = 1 / (1 / 16.0 + 1 / 110.0)  # the thin lens imaging 110 mm onto the sensor at 16 mm
    pupil = focal / 5.6
    assert working_f_number(rig) == pytest.approx(16.0 / pupil, rel=1e-12)
    psf = diffraction_of(rig)
    assert psf.wavelengths_mm == (0.00065,) and psf.pixel_pitch_mm == 0.0048


def test_specs_refuse_diffraction_without_an_aperture_and_bad_bands(tmp_path):
    default = _default_rig_path().read_text()

    def load(extra):
        path = tmp_path / "rig.toml"
        path.write_text(default + extra)
        return load_rig(path)

    with pytest.raises(SpecError, match="optics.diffraction: needs camera.f_number > 0"):
        load("\n[optics]\ndiffraction = true\n")
    with pytest.raises(SpecError, match="wavelength_band_nm: shortest first"):
        load("\n[optics]\nwavelength_band_nm = [650.0, 450.0]\n")
    with pytest.raises(SpecError, match="wavelength_nm: wavelength_band_nm gives the spectrum"):
        load("\n[optics]\nwavelength_nm = 600.0\nwavelength_band_nm = [450.0, 650.0]\n")
    with pytest.raises(SpecError, match="wavelength_nm"):
        load("\n[optics]\nwavelength_nm = 0.55\n")  # in µm
    with pytest.raises(SpecError, match="veiling_glare_fraction"):
        load("\n[backlight]\nveiling_glare_fraction = 2.0\n")
    with pytest.raises(SpecError, match="texture_seed"):
        load("\n[backlight]\ntexture_seed = 1.5\n")
    rig = load("\n[backlight]\nfalloff_at_corner = 0.05\ntexture_amplitude = 0.01\n")
    assert rig.backlight.texture_amplitude == 0.01 and not rig.backlight.uniform


def _default_rig_path():
    from rig.core import SCENES_DIR

    return SCENES_DIR / "rigs" / "default.toml"


def _with(**backlight):
    return load_rig("default").model_copy(update={"backlight": BacklightSpec(**backlight)})


def test_the_fall_off_is_radial_and_loses_its_fraction_at_the_corner():
    rig = _with(falloff_at_corner=0.08)
    field = illumination_field(rig, (0, 0, 1280, 960))
    # pixel centres: (0.5, 0.5) is half a pixel inside the corner, (639.5, 479.5) half a pixel off the centre
    r2 = lambda u, v: ((u - 640) ** 2 + (v - 480) ** 2) / (640**2 + 480**2)  # noqa: E731
    assert field[0, 0] == pytest.approx(1 - 0.08 * r2(0.5, 0.5), abs=1e-12)
    assert field[479, 639] == pytest.approx(1 - 0.08 * r2(639.5, 479.5), abs=1e-12)
    assert field[100, 1000] == pytest.approx(field[859, 279], abs=1e-12)  # point-symmetric about the centre


def test_the_texture_is_seeded_crop_invariant_and_has_its_amplitude_and_scale():
    rig = _with(texture_amplitude=0.02, texture_scale_mm=1.0, texture_seed=3)
    field = illumination_field(rig, (0, 0, 1280, 960))
    assert np.array_equal(illumination_field(rig, (500, 400, 64, 32)), field[400:432, 500:564])
    assert np.array_equal(
        illumination_field(_with(texture_amplitude=0.02, texture_scale_mm=1.0, texture_seed=3), (0, 0, 64, 64)),
        field[:64, :64],
    )
    other = illumination_field(_with(texture_amplitude=0.02, texture_scale_mm=1.0, texture_seed=4), (0, 0, 64, 64))
    assert not np.allclose(other, field[:64, :64])
    texture = field - 1.0
    assert np.std(texture) == pytest.approx(0.02, rel=0.15)
    assert abs(np.mean(texture)) < 0.004
    # correlation exp(-d^2 / 2 l^2) at d = l: 1 mm on the backlight is (121 + 60) / 16 / 0.0048 mm/px away
    px_per_mm = 16.0 / ((121.0 + 60.0) * 0.0048)
    shift = round(px_per_mm)
    a, b = texture[:, :-shift].ravel(), texture[:, shift:].ravel()
    correlation = np.corrcoef(a, b)[0, 1]
    assert correlation == pytest.approx(math.exp(-0.5 * (shift / px_per_mm) ** 2), abs=0.1)


def test_vignetting_is_cos4_of_the_chief_rays_field_angle():
    rig = load_rig("default").model_copy(update={"optics": OpticsSpec(vignetting_cos4=True)})
    field = illumination_field(rig, (0, 0, 1280, 960))
    for u, v in ((0.5, 0.5), (1279.5, 300.5), (640.5, 480.5)):
        ray = np.array([(u - 640) * 0.0048, (v - 480) * 0.0048, 16.0])  # the chief ray in the camera
        cos = ray[2] / np.linalg.norm(ray)
        assert field[int(v), int(u)] == pytest.approx(cos**4, rel=1e-12)
    assert field.min() == pytest.approx(0.894, abs=0.001)  # the corner (PHYSICS: about 0.89)


def test_the_pins_still_block_the_backlight_and_glare_lifts_them():
    rig = _with(falloff_at_corner=0.1, veiling_glare_fraction=0.03)
    window = (600, 450, 80, 60)
    linear = np.ones((60, 80), np.float32)
    linear[:, 30:50] = 0.0  # a pin
    seen = illuminate(linear, rig, window)
    full = illumination_field(rig, (0, 0, 1280, 960))
    glare = 0.03 * float(full[2::4, 2::4].mean())
    assert veiling_glare(rig) == pytest.approx(glare, rel=1e-12)
    assert np.allclose(seen[:, 30:50], glare, atol=1e-7)
    assert np.allclose(seen[:, :30], full[450:510, 600:630] + glare, atol=1e-6)
    assert seen.dtype == np.float32
    assert illuminate(linear, load_rig("default"), window) is linear


def test_the_sampling_tables_invert_the_kernel_and_are_symmetric():
    """Draws through the tables (inverse-transform sampling, as the renderer does) have the
    kernel's marginals in x and y, to the quantiles' resolution."""
    psf = Diffraction((LAMBDA_MM,), N, 0.0048)
    table, half = psf.pixel_kernel("core")
    x_q, y_q, x_nodes = psf.sampling_tables()
    assert np.array_equal(x_q, -x_q[::-1]) and np.array_equal(y_q, -y_q[:, ::-1])
    assert np.array_equal(y_q, y_q[::-1])
    rng = np.random.default_rng(1)
    u, v = rng.random(2_000_000), rng.random(2_000_000)
    x = np.interp(u * (len(x_q) - 1), np.arange(len(x_q)), x_q)
    j = np.rint(np.interp(x, x_nodes, np.arange(len(x_nodes)))).astype(int)  # the nearest x node
    k = v * (y_q.shape[1] - 1)
    k0 = np.minimum(k.astype(int), y_q.shape[1] - 2)
    y = y_q[j, k0] + (y_q[j, k0 + 1] - y_q[j, k0]) * (k - k0)
    nodes = (np.arange(table.shape[0]) - (table.shape[0] - 1) / 2) * half / ((table.shape[0] - 1) / 2)
    step = nodes[1] - nodes[0]
    for samples, marginal in ((x, table.sum(axis=0)), (y, table.sum(axis=1))):
        cdf = np.cumsum(marginal) / marginal.sum()  # at the cells' right ends
        for t in (-3.0, -1.0, -0.5, 0.25, 0.75, 2.0, 6.0):
            expected = np.interp(t, nodes + step / 2, cdf)
            assert np.mean(samples <= t) == pytest.approx(expected, abs=0.001 + 1 / 256)
    assert abs(np.mean(x)) < 0.01 and abs(np.mean(y)) < 0.01
