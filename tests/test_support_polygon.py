"""Support polygons: hull and signed distance."""

import numpy as np
import pytest

from handwalk.walking.support_polygon import convex_hull, signed_distance_inside


def test_hull_of_a_square_with_interior_points_is_the_square():
    """Interior points are dropped and the hull runs counter-clockwise."""
    rng = np.random.default_rng(3)
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    pts = np.vstack([corners, rng.uniform(0.1, 0.9, (20, 2))])
    hull = convex_hull(pts)
    assert len(hull) == 4
    assert {tuple(p) for p in hull} == {tuple(p) for p in corners}
    x, y = hull[:, 0], hull[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area == pytest.approx(1.0)  # positive: counter-clockwise


def test_signed_distance_inside_and_outside_a_square():
    hull = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
    assert signed_distance_inside(np.array([0.5, 0.5]), hull) == pytest.approx(0.5)
    assert signed_distance_inside(np.array([0.9, 0.5]), hull) == pytest.approx(0.1)
    assert signed_distance_inside(np.array([1.3, 0.5]), hull) == pytest.approx(-0.3)
    assert signed_distance_inside(np.array([2.0, 2.0]), hull) == pytest.approx(-np.sqrt(2))


def test_degenerate_hulls_have_no_inside():
    seg = convex_hull(np.array([[0, 0], [1, 0]], dtype=float))
    assert signed_distance_inside(np.array([0.5, 0.2]), seg) == pytest.approx(-0.2)
    pt = convex_hull(np.array([[0, 0], [0, 0]], dtype=float))
    assert signed_distance_inside(np.array([0.3, 0.4]), pt) == pytest.approx(-0.5)
