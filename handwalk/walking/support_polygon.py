"""Support polygons: convex hulls of contact points and distances inside them."""

from __future__ import annotations

import numpy as np


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of 2-D points (Andrew's monotone chain).

    Returns the hull vertices ``(k, 2)``; fewer than three distinct points give
    a degenerate hull (a point or a segment).
    """
    P = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)
    if len(P) <= 2:
        return P

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in P:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in P[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def signed_distance_inside(p: np.ndarray, hull: np.ndarray) -> float:
    """Distance (m) from ``p`` to the boundary of a counter-clockwise convex
    polygon: positive inside, negative outside. A degenerate hull (point or
    segment) has no inside, so the result is minus the distance to it."""
    p = np.asarray(p, dtype=float)
    if len(hull) == 1:
        return -float(np.linalg.norm(p - hull[0]))
    if len(hull) == 2:
        a, b = hull
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        return -float(np.linalg.norm(p - (a + t * (b - a))))
    a = hull
    b = np.roll(hull, -1, axis=0)
    edge = b - a
    length = np.linalg.norm(edge, axis=1)
    # Signed distance to each edge's supporting line, positive on the left.
    side = (edge[:, 0] * (p[1] - a[:, 1]) - edge[:, 1] * (p[0] - a[:, 0])) / length
    if np.all(side >= 0.0):
        return float(side.min())
    # Outside: the distance to the nearest edge segment.
    t = np.clip(np.einsum("ij,ij->i", p - a, edge) / length**2, 0.0, 1.0)
    nearest = a + t[:, None] * edge
    return -float(np.linalg.norm(nearest - p, axis=1).min())
