"""Edge-module behaviours that mutation testing found unpinned (docs/mutation.md, sample of 80)."""

import numpy as np
import pytest

from pipeline.edges import normalise, sample_line


def test_normalise_by_a_scalar_background_below_one():
    # a float image whose background is 0.5 (e.g. already scaled): 0.25 is half the background
    image = np.array([[0.5, 0.25, 0.1]], np.float32)
    assert normalise(image, black_level=0.0, background=0.5)[0] == pytest.approx([1.0, 0.5, 0.2], abs=1e-6)


def test_normalise_of_an_integer_image_is_float32_as_of_its_float_copy():
    rng = np.random.default_rng(5)
    image = rng.integers(150, 220, (24, 40)).astype(np.uint16)
    image[:, 15:22] = 12  # the pin: dark noise below the black level, as a sensor gives
    got = normalise(image, black_level=20)
    assert got.dtype == np.float32
    assert np.array_equal(got, normalise(image.astype(np.float32), black_level=20))


def test_a_segment_shorter_than_two_steps_gets_two_samples():
    # length 1 px, step 1 px: two samples, at a quarter and three quarters of the segment
    image = np.tile(np.arange(4.0), (3, 1))
    profile, points = sample_line(image, (1.0, 1.5), (2.0, 1.5))
    assert points[0] == pytest.approx([1.25, 1.75])
    assert profile.shape == (2,)
