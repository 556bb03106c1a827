"""Edge operators on synthetic step edges of known sub-pixel position and orientation."""

import numpy as np
import pytest

from pipeline.edges import (
    OPERATORS,
    EdgeOptions,
    estimate_background,
    identify,
    normalise,
    profile_edges,
    sample_line,
)


def box_filtered_step(edge_px: float, length: int = 40, rising: bool = False) -> np.ndarray:
    """A bright-then-dark (or dark-then-bright) step seen by area-integrating pixels."""
    x = np.arange(length)
    dark = np.clip(x + 1 - edge_px, 0.0, 1.0)  # dark part of pixel [x, x + 1)
    return dark if rising else 1.0 - dark


def slanted_edge_image(x0: float, slope: float, shape=(24, 48), y_samples=2000) -> np.ndarray:
    """Bright left of the line x = x0 + slope (y - 12), dark right of it, as area coverage:
    exact across each pixel in x, a fine midpoint sum in y."""
    h, w = shape
    ys = (np.arange(h * y_samples) + 0.5) / y_samples
    x_edge = x0 + slope * (ys - 12.0)
    bright = np.clip(x_edge[:, None] - np.arange(w)[None, :], 0.0, 1.0)  # bright part of [x, x + 1)
    return bright.reshape(h, y_samples, w).mean(axis=1)


@pytest.mark.parametrize("rising", [False, True])
def test_area_operator_exact_at_every_phase(rising):
    edges = np.linspace(15.0, 16.0, 37)
    found = [profile_edges(box_filtered_step(e, rising=rising)[None]).position_px[0] for e in edges]
    assert np.abs(np.array(found) - edges).max() < 1e-12


@pytest.mark.parametrize("operator", OPERATORS)
def test_operators_locate_steps(operator):
    edges = np.linspace(15.0, 16.0, 37)
    opts = EdgeOptions(operator=operator)
    found = np.array([profile_edges(box_filtered_step(e)[None], opts).position_px[0] for e in edges])
    errors = found - edges
    assert np.abs(errors).max() < 0.15  # the moment and crossing operators carry a phase bias
    if operator != "area":
        assert errors.std() > 1e-3  # ... which this test must be able to see


def test_polarity_and_contrast():
    prof = np.concatenate((box_filtered_step(10.3, 20), box_filtered_step(10.3, 20, rising=True)))
    found = profile_edges(prof[None])
    assert found.polarity.tolist() == [-1, 1]
    assert found.position_px == pytest.approx([10.3, 30.3])
    assert found.contrast == pytest.approx([1.0, 1.0])


def test_edges_too_close_are_not_measured():
    prof = np.ones(40)
    prof[20:23] = 0.0  # a 3 px dark gap: both crossings inside each other's window
    assert len(identify(prof[None], EdgeOptions(half_window_px=4))[0]) == 0
    assert len(identify(prof[None], EdgeOptions(half_window_px=1))[0]) == 2


def test_slanted_edges_along_rows():
    for slope in (0.0, 0.05, -0.12):
        img = slanted_edge_image(20.37, slope)
        rows = np.arange(4, 20)
        found = profile_edges(img[rows], EdgeOptions(operator="area", half_window_px=5))
        expected = 20.37 + slope * (rows + 0.5 - 12.0)  # the edge where it crosses each row's centre
        assert found.profile.tolist() == list(range(len(rows)))  # one edge per row
        assert found.position_px == pytest.approx(expected, abs=1e-6)
        assert np.all(found.polarity == -1)


def test_noise_spreads_but_does_not_bias():
    rng = np.random.default_rng(4)
    clean = box_filtered_step(15.4, 40)
    noisy = clean[None, :] + rng.normal(0, 0.02, (4000, 40))
    found = profile_edges(noisy)
    assert len(found.position_px) == 4000
    assert found.position_px.mean() == pytest.approx(15.4, abs=3e-3)
    assert 0.005 < found.position_px.std() < 0.1


def test_normalise_from_background_estimate():
    # a 12-bit image with a vignetted backlight, a black offset and two dark pins
    h, w = 60, 200
    yy, xx = np.mgrid[0:h, 0:w]
    backlight = 3000.0 * (1 - 0.2 * ((xx - 100) / 100) ** 2)
    scene = np.ones((h, w))
    scene[:, 50:58] = 0.0
    scene[:, 130:136] = 0.0
    image = np.round(64 + backlight * scene).astype(np.uint16)
    norm = normalise(image, black_level=64)
    assert np.abs(norm[:, 10:40] - 1).max() < 0.01
    assert np.abs(norm[:, 51:57]).max() < 0.01
    assert estimate_background(image).shape == image.shape


def test_sample_line_matches_rows_on_a_row():
    img = slanted_edge_image(20.37, 0.0)
    profile, points = sample_line(img, (0.0, 10.5), (48.0, 10.5))
    assert profile == pytest.approx(img[10], abs=1e-6)
    assert points[0] == pytest.approx(np.arange(48) + 0.5)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float64])
def test_normalise_with_known_levels(dtype):
    """A scalar background (the manifest's) maps black to 0 and the background to 1, any input type."""
    image = np.array([[16, 100, 250], [40, 16, 200]]).astype(dtype)
    black, background = float(image.min()), float(image.max())
    norm = normalise(image, black, background)
    assert norm.dtype == np.float32 and norm.shape == image.shape
    np.testing.assert_allclose(norm, (image.astype(np.float64) - black) / (background - black), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(normalise(image, black, np.full(image.shape, background)), norm, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("gap_px", [4.3, 5.6, 6.2])
def test_edges_beside_a_close_neighbour_are_unbiased_or_withheld(gap_px):
    # a bright gap of a few pixels between two dark silhouettes: every edge that is reported must
    # be as exact as a lone one (its window's end samples on the plateau), the rest withheld
    right_of_a = 20.37
    left_of_b = right_of_a + gap_px
    x = np.arange(60)
    bright = np.clip(np.minimum(x + 1, left_of_b) - np.maximum(x, right_of_a), 0.0, 1.0)
    found = profile_edges(bright[None], EdgeOptions(operator="area", half_window_px=4))
    truth = np.array([right_of_a, left_of_b])
    for position in found.position_px:
        assert np.abs(truth - position).min() < 1e-9


@pytest.mark.parametrize(
    "start, end", [((3.2, 4.7), (41.9, 19.3)), ((40.0, 2.5), (6.5, 21.0)), ((10.5, 3.0), (10.5, 20.0))]
)
def test_sample_line_interpolates_a_plane_at_continuous_coordinates(start, end):
    # pixel (i, j) holds the plane f(u, v) = 0.3 u - 0.7 v + 2 at its centre (j + 0.5, i + 0.5), where bilinear
    # interpolation is exact; off by half a pixel in u or v the samples are off by 0.15 or 0.35
    v, u = np.mgrid[0:24, 0:48] + 0.5
    profile, points = sample_line(0.3 * u - 0.7 * v + 2.0, start, end)
    direction = np.subtract(end, start) / np.hypot(*np.subtract(end, start))
    steps = np.diff(points, axis=1)
    assert steps == pytest.approx(np.repeat(steps[:, :1], steps.shape[1], axis=1))  # equal steps along the segment
    assert steps[:, 0] / np.hypot(*steps[:, 0]) == pytest.approx(direction)
    assert points[:, 0] - start == pytest.approx(steps[:, 0] / 2)  # sample 0 centred half a step in
    # cv2.remap weights bilinear samples in 1/32 px: within 1/64 px of the point, here < 0.02 in value
    assert profile == pytest.approx(0.3 * points[0] - 0.7 * points[1] + 2.0, abs=0.02)


def test_bad_edge_options_are_refused_saying_why():
    with pytest.raises(ValueError, match=r"^unknown edge operator 'sobel' \(choose from moment, area, crossing\)$"):
        EdgeOptions(operator="sobel")
    with pytest.raises(ValueError, match="^half_window_px must be >= 1$"):
        EdgeOptions(half_window_px=0)
    assert EdgeOptions(half_window_px=1).half_window_px == 1


def _vignetted(h, w):
    v, u = np.mgrid[0:h, 0:w]
    return 200.0 - 0.01 * ((u - w / 2) ** 2 + (v - h / 2) ** 2)


@pytest.mark.parametrize("pin_px", [(30, 40), (24, 44)])
def test_background_behind_wide_pins_is_the_quadratic_backlight(pin_px):
    # the 16 and 20 px pins span 4 and 5 grid pixels of 4 px: the closing's 7-pixel kernel fills them
    backlight = _vignetted(60, 80)
    u = np.arange(80)[None, :]
    image = np.where((u >= pin_px[0]) & (u < pin_px[1]), 20.0, backlight)
    background = estimate_background(image)
    assert background.shape == (60, 80) and background.dtype == np.float32
    assert np.abs(background - backlight).max() < 0.01


def test_background_of_a_small_uniform_image_is_uniform():
    # 3 x 3 grid pixels are too few for a degree-2 fit (36): the closing itself, resized to the image
    background = estimate_background(np.full((12, 10), 100, np.uint16))
    assert background.shape == (12, 10)
    np.testing.assert_allclose(background, 100.0)


def test_background_fit_needs_36_grid_pixels_for_degree_2():
    # a 24 x 24 image has 6 x 6 = 36 grid pixels: just enough for the fit, exact on a quadratic
    backlight = _vignetted(24, 24)
    assert np.abs(estimate_background(backlight) - backlight).max() < 0.01


def test_the_edges_of_a_slice_of_the_stack_are_those_found_on_the_slice_alone():
    rng = np.random.default_rng(3)
    x = np.arange(60)
    stack = np.stack([1.0 - np.clip(x + 1 - rng.uniform(8, 50), 0, 1) for _ in range(7)])
    stack += rng.normal(0, 0.02, stack.shape)
    stack[3] = 1.0  # a profile without an edge
    whole = profile_edges(stack)
    for start, stop in ((0, 1), (1, 7), (2, 5), (3, 4), (7, 7)):
        alone, part = profile_edges(stack[start:stop]), whole.of_profiles(start, stop)
        for name in ("profile", "position_px", "polarity", "contrast"):
            assert np.array_equal(getattr(part, name), getattr(alone, name))
