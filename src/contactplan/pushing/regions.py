"""Where the pusher centre may be, in the slider frame S.

* Collision-free regions R_i: for each face i of the outline, the half-plane at least
  the pusher radius R in front of face i, n_iᵀ(p − v_i) ≥ R, within a square of half
  side B; for a non-convex slider every other convex part is cut away by one of its
  own (offset) face half-planes, chosen to keep the largest area. Regions that come out
  identical are merged. Every R_i is convex and the pusher disk centred in it never
  overlaps the slider, so straight pusher motions inside one region are collision-free.
* Contact ranges: the interval [a_lo, a_hi] ⊂ [0, 1] of face i on which the pusher,
  centred at v_i + a (v_{i+1} − v_i) + R n_i, touches face i without penetrating the
  rest of the slider (it shrinks next to concave corners).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contactplan.pushing.geometry import Slider, face_normals


@dataclass(frozen=True)
class Region:
    """A convex collision-free polygon {p : A p ≤ b} in S (metres).

    Attributes:
        A, b: half-plane description.
        faces: faces whose front this region is.
        distance_normal, distance_offset: φ(p) = nᵀp − c ≥ R, the distance of the
            pusher centre to the line of the region's first face.
    """

    A: np.ndarray
    b: np.ndarray
    faces: tuple[int, ...]
    distance_normal: np.ndarray
    distance_offset: float

    def contains(self, p: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(self.A @ p <= self.b + tol))

    def polygon(self):
        """The region as a shapely polygon (for intersection tests and plots)."""
        from shapely.geometry import box
        from shapely.geometry import Polygon

        big = 1e3
        shape = box(-big, -big, big, big)
        for a, c in zip(self.A, self.b):
            shape = shape.intersection(_half_plane(a, c, big))
            if shape.is_empty:
                return Polygon()
        return shape


def _half_plane(a: np.ndarray, c: float, big: float):
    """{p : aᵀp ≤ c} clipped to a large square, as a shapely polygon."""
    from shapely.geometry import Polygon

    a = a / np.linalg.norm(a)
    t = np.array([-a[1], a[0]])
    base = a * c
    return Polygon([base + big * t, base + big * t - 2 * big * a, base - big * t - 2 * big * a, base - big * t])


def _face_half_plane(vertices: np.ndarray, i: int, offset: float) -> tuple[np.ndarray, float]:
    """(A_row, b) of n_iᵀ p ≥ n_iᵀ v_i + offset written as −n_iᵀ p ≤ −(n_iᵀ v_i + offset)."""
    a, b = vertices[i], vertices[(i + 1) % len(vertices)]
    n = face_normals(np.stack([a, b]))[0]
    return -n, -(float(n @ a) + offset)


def _contact_line(slider: Slider, face: int, radius: float):
    """Segment of pusher-centre positions touching ``face`` (shapely LineString)."""
    from shapely.geometry import LineString

    a, b = slider.face(face)
    n = slider.face_normal(face)
    return LineString([a + radius * n, b + radius * n])


def collision_free_regions(slider: Slider, radius: float, half_side: float) -> list[Region]:
    """The collision-free regions of the pusher centre around ``slider`` (see module doc)."""
    from shapely.geometry import Polygon

    box_rows = [np.array(r) for r in ([1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0])]
    box_rhs = [half_side] * 4
    inflated = [Polygon(p).buffer(radius - 1e-9) for p in slider.parts]
    regions: list[Region] = []
    for i in range(slider.num_faces):
        a_i, c_i = _face_half_plane(slider.outline, i, radius)
        rows, rhs = [a_i] + box_rows, [c_i] + box_rhs
        current = Region(np.array(rows), np.array(rhs), (i,), -a_i, -c_i - radius).polygon()
        contact_line = _contact_line(slider, i, radius)
        for part, fat in zip(slider.parts, inflated):
            if not current.intersection(fat).area > 1e-12:
                continue
            best = None
            for j in range(len(part)):
                a_j, c_j = _face_half_plane(part, j, radius)
                candidate = current.intersection(_half_plane(a_j, c_j, 1e3))
                # Keep as much of face i's contact line as possible, then the most area.
                score = (round(candidate.buffer(1e-9).intersection(contact_line).length, 9), candidate.area)
                if best is None or score > best[0]:
                    best = (score, a_j, c_j, candidate)
            _, a_j, c_j, current = best
            rows.append(a_j)
            rhs.append(c_j)
        if current.is_empty or current.area < 1e-10:
            continue
        region = Region(np.array(rows), np.array(rhs), (i,), -a_i, -c_i - radius)
        duplicate = next((k for k, r in enumerate(regions) if r.polygon().symmetric_difference(current).area < 1e-12), None)
        if duplicate is None:
            regions.append(region)
        else:
            old = regions[duplicate]
            regions[duplicate] = Region(old.A, old.b, old.faces + (i,), old.distance_normal, old.distance_offset)
    return regions


def region_adjacency(regions: list[Region]) -> list[tuple[int, int]]:
    """Unordered pairs (k, l), k < l, of regions that intersect with positive area."""
    shapes = [r.polygon() for r in regions]
    return [
        (k, l)
        for k in range(len(regions))
        for l in range(k + 1, len(regions))
        if shapes[k].intersection(shapes[l]).area > 1e-10
    ]


def contact_range(
    slider: Slider, face: int, radius: float, margin_m: float = 0.0, tol: float = 1e-7
) -> tuple[float, float] | None:
    """[a_lo, a_hi] (fractions of the face from its first vertex) of face positions where the
    pusher touches ``face`` without penetrating, ``margin_m`` in from both ends.

    The margin keeps pushes off the corners, where a slightly displaced pusher slips onto
    the next face; it is capped at a quarter of the range, so every touchable face stays
    touchable. Returns None when no position of the face can be touched by the pusher.
    """
    a, b = slider.face(face)
    n = slider.face_normal(face)

    def clear(s: float) -> bool:
        return slider.distance(a + s * (b - a) + radius * n) >= radius - tol

    samples = np.linspace(0.0, 1.0, 201)
    ok = np.array([clear(s) for s in samples])
    if not ok.any():
        return None
    # Longest run of clear samples, refined by bisection at both ends.
    best, start = (0, 0), None
    for k, flag in enumerate(np.append(ok, False)):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            if k - start > best[1] - best[0]:
                best = (start, k)
            start = None
    lo_i, hi_i = best[0], best[1] - 1

    def refine(good: float, bad: float) -> float:
        for _ in range(40):
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if clear(mid) else (good, mid)
        return good

    lo = samples[lo_i] if lo_i == 0 else refine(samples[lo_i], samples[lo_i - 1])
    hi = samples[hi_i] if hi_i == len(samples) - 1 else refine(samples[hi_i], samples[hi_i + 1])
    if hi - lo <= 1e-6:
        return None
    inset = min(margin_m / float(np.linalg.norm(b - a)), 0.25 * (hi - lo))
    return float(lo + inset), float(hi - inset)
