"""Free pusher motion between the contacts of a solved-again mode sequence.

When the contact points of a plan's contacts change, the free motion between two contacts
keeps the plan's pusher path in the (resting) slider's frame, its ends moved to the new
contact points with the shift fading linearly along the path, as long as it keeps
``pusher_clearance_m`` from the slider; else the pusher goes out to the slider's convex hull
grown by ``route_clearance_m``, along it the shorter way round, and in to the next contact.
"""

from __future__ import annotations

import math

import numpy as np

from contactplan.pushing.problem import rotation


def clear_of(parts, p_S: np.ndarray, distance_m: float) -> np.ndarray:
    """``p_S`` (slider frame) if it lies at least ``distance_m`` from the union of ``parts``,
    else the nearest point at that distance."""
    from shapely.geometry import Point, Polygon
    from shapely.ops import unary_union

    shape = unary_union([Polygon(np.asarray(part, dtype=float)) for part in parts])
    point = Point(float(p_S[0]), float(p_S[1]))
    if shape.distance(point) >= distance_m:
        return np.asarray(p_S, dtype=float)
    ring = shape.buffer(distance_m).exterior
    nearest = ring.interpolate(ring.project(point))
    return np.array([nearest.x, nearest.y])


def route_around(parts, a: np.ndarray, b: np.ndarray, gap: float) -> np.ndarray:
    """A pusher path from ``a`` to ``b`` (slider frame) that keeps ``gap`` from the slider's
    convex hull except at its ends: straight if that is clear, else out to the hull grown by
    ``gap``, along it the shorter way round, and in to ``b``."""
    from shapely.geometry import LineString, MultiPoint, Point

    hull = MultiPoint([tuple(v) for part in parts for v in np.asarray(part, dtype=float)]).convex_hull
    grown = hull.buffer(gap, quad_segs=4)
    if not LineString([tuple(a), tuple(b)]).intersects(hull.buffer(gap - 1e-6)):
        return np.array([a, b], dtype=float)
    ring = grown.exterior
    total = ring.length
    s_a, s_b = ring.project(Point(*a)), ring.project(Point(*b))
    forward = (s_b - s_a) % total
    step = 0.01
    if forward <= total - forward:
        arc = s_a + np.linspace(0.0, forward, max(2, int(math.ceil(forward / step)) + 1))
    else:
        arc = s_a - np.linspace(0.0, total - forward, max(2, int(math.ceil((total - forward) / step)) + 1))
    points = [np.array(ring.interpolate(float(x % total)).coords[0]) for x in arc]
    return np.array([a, *points, b], dtype=float)


def _clear_path(parts, path: np.ndarray, gap: float, samples: int = 10) -> bool:
    """Whether the polyline ``path`` keeps at least ``gap`` from the slider between its ends."""
    from shapely.geometry import Point, Polygon
    from shapely.ops import unary_union

    shape = unary_union([Polygon(np.asarray(part, dtype=float)) for part in parts])
    for k in range(len(path) - 1):
        for s in np.linspace(0.0, 1.0, samples):
            if (k == 0 and s == 0.0) or (k == len(path) - 2 and s == 1.0):
                continue
            if shape.distance(Point(*((1 - s) * path[k] + s * path[k + 1]))) < gap - 1e-9:
                return False
    return True


def free_path(problem, document: dict, config, knots: list[int], first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """The pusher path (slider frame, m) from ``first`` to ``last`` that replaces the plan's free
    knots ``knots`` (see module docstring)."""
    old = np.array([rotation(document["knots"][k]["slider"][2]).T @ (np.asarray(document["knots"][k]["pusher"]) - document["knots"][k]["slider"][:2]) for k in knots])
    if len(old) < 2:
        old = np.array([first, last])
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(old, axis=0), axis=1))])
    s = length / length[-1] if length[-1] > 1e-12 else np.linspace(0.0, 1.0, len(old))
    path = old + (1 - s)[:, None] * (first - old[0]) + s[:, None] * (last - old[-1])
    radius, parts = float(document["pusher_radius"]), document["slider"]["parts"]
    if not _clear_path(parts, path, radius + config.pusher_clearance_m):
        path = route_around(parts, first, last, radius + config.route_clearance_m)
    return path
