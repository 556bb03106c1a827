"""Pin cross-sections: a rectangle's support and radial distance against its corners, the circle's."""

import numpy as np
import pytest

from pipeline.sections import PinSection


def _corners(a, b, t):
    """(4, 2) corners of an a x b rectangle, side a turned by t from +X toward +Z, in order round it."""
    side_a = np.array([np.cos(t), np.sin(t)]) * a / 2
    side_b = np.array([-np.sin(t), np.cos(t)]) * b / 2
    return np.array([side_a + side_b, -side_a + side_b, -side_a - side_b, side_a - side_b])


def _ray_to_polygon(corners, d):
    """Distance from the origin along unit d to the closed polygon's boundary (segment intersection)."""
    hits = []
    for p, q in zip(corners, np.roll(corners, -1, axis=0)):
        # origin + s d = p + u (q - p): solve for s, u
        m = np.column_stack((d, p - q))
        if abs(np.linalg.det(m)) < 1e-15:
            continue
        s, u = np.linalg.solve(m, p)
        if s > 0 and -1e-12 <= u <= 1 + 1e-12:
            hits.append(s)
    return min(hits)


@pytest.mark.parametrize("a, b, t", [(0.64, 0.64, 0.0), (0.64, 0.64, 0.3), (2.0, 1.0, -1.2), (0.5, 0.8, np.pi / 2)])
def test_rect_support_is_the_farthest_corner_along_each_direction(a, b, t):
    rng = np.random.default_rng(5)
    phi = rng.uniform(-np.pi, np.pi, 200)
    d = np.stack((np.cos(phi), np.sin(phi)), axis=1)
    expected = (d @ _corners(a, b, t).T).max(axis=1)  # project the four corners, take the largest
    assert np.allclose(PinSection.rect(a, b, t).support_mm(d), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("a, b, t", [(0.64, 0.64, 0.0), (0.44, 0.44, 0.3), (2.0, 1.0, -1.2)])
def test_rect_radial_distance_is_where_a_ray_from_the_axis_leaves_the_rectangle(a, b, t):
    rng = np.random.default_rng(6)
    phi = rng.uniform(-np.pi, np.pi, 100)
    d = np.stack((np.cos(phi), np.sin(phi)), axis=1)
    corners = _corners(a, b, t)
    expected = [_ray_to_polygon(corners, di) for di in d]
    assert np.allclose(PinSection.rect(a, b, t).radial_mm(d), expected, rtol=0, atol=1e-12)


def test_a_square_reaches_from_its_inscribed_radius_to_its_half_diagonal():
    phi = np.linspace(0, 2 * np.pi, 721)
    d = np.stack((np.cos(phi), np.sin(phi)), axis=1)
    square = PinSection.rect(0.64, 0.64)
    for values in (square.support_mm(d), square.radial_mm(d)):
        assert values.min() == pytest.approx(0.32, abs=1e-12)
        assert values.max() == pytest.approx(0.32 * np.sqrt(2), abs=1e-12)


def test_a_circle_has_its_radius_every_way_and_an_inset_shrinks_it_by_the_leg():
    d = np.array([[1.0, 0.0], [0.0, -1.0], [np.sqrt(0.5), np.sqrt(0.5)]])
    circle = PinSection.round(0.6)
    assert circle.support_mm(d).tolist() == [0.3] * 3 and circle.radial_mm(d).tolist() == [0.3] * 3
    assert circle.inset(0.1).support_mm(d) == pytest.approx([0.2] * 3)
    face = PinSection.rect(0.64, 0.5, 0.4).inset(0.1)
    assert face.sides_mm == pytest.approx((0.44, 0.3)) and face.rotation_rad == 0.4


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: PinSection("oval", (0.6, 0.6)), "unknown section shape"),
        (lambda: PinSection("rect", (0.6, 0.0)), "two positive lengths"),
        (lambda: PinSection("rect", (0.6, float("nan"))), "two positive lengths"),
        (lambda: PinSection("round", (0.6, 0.5)), "one diameter and no turn"),
        (lambda: PinSection("round", (0.6, 0.6), 0.2), "one diameter and no turn"),
        (lambda: PinSection.rect(0.64, 0.64).inset(0.32), "leaves nothing"),
    ],
)
def test_bad_sections_are_refused_with_what_is_wrong(make, message):
    with pytest.raises(ValueError, match=message):
        make()
