"""Arcs of SO(2) that a heading reachable from two ends must lie on.

A heading that turns by at most Δ per step lies, k steps after a known heading θ_a, on the
arc [θ_a − kΔ, θ_a + kΔ]; if it must reach θ_b in at most j more steps, also on
[θ_b − jΔ, θ_b + jΔ] — modulo 2π, so the second arc meets the first in its copies
θ_b + 2πm as well (a long way round is a way too). On the unit circle an arc
[lo, hi] of half-width w < π is the set of (c, s) = (cos θ, sin θ) in the half-plane
c cos m + s sin m ≥ cos w, m = (lo + hi) / 2: a linear row that tightens a relaxation
of c² + s² = 1 and changes no feasible point.
"""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def arc_intersection(first: tuple[float, float], second: tuple[float, float]) -> list[tuple[float, float]]:
    """The angles of the arc ``first`` = (lo, hi) that lie on the arc ``second`` modulo 2π,
    as disjoint intervals inside ``first``'s range in increasing order ([] where the arcs
    do not meet). An arc at least 2π wide is the whole circle: ``second`` is then returned
    whole, shifted by a multiple of 2π to lie nearest ``first``'s middle."""
    (a_lo, a_hi), (b_lo, b_hi) = first, second
    if a_lo > a_hi or b_lo > b_hi:
        raise ValueError(f"arcs must have lo <= hi; got {first} and {second}")
    if b_hi - b_lo >= TWO_PI:
        return [(a_lo, a_hi)]
    if a_hi - a_lo >= TWO_PI:
        shift = TWO_PI * round((0.5 * (a_lo + a_hi) - 0.5 * (b_lo + b_hi)) / TWO_PI)
        return [(b_lo + shift, b_hi + shift)]
    pieces = []
    for m in range(math.floor((a_lo - b_hi) / TWO_PI), math.ceil((a_hi - b_lo) / TWO_PI) + 1):
        lo, hi = max(a_lo, b_lo + TWO_PI * m), min(a_hi, b_hi + TWO_PI * m)
        if lo <= hi:
            pieces.append((lo, hi))
    return sorted(pieces)


def two_end_arcs(start: float, steps_from_start: int, goal: float | None, steps_to_goal: int, step: float) -> list[tuple[float, float]]:
    """The headings reachable ``steps_from_start`` steps of at most ``step`` rad after
    ``start`` from which ``goal`` (None: any heading) is reachable in ``steps_to_goal`` steps:
    the intervals of :func:`arc_intersection` of the two arcs of the module docstring,
    in the start's frame ([] where no heading is both)."""
    forward = (start - steps_from_start * step, start + steps_from_start * step)
    if goal is None:
        return [forward]
    return arc_intersection(forward, (goal - steps_to_goal * step, goal + steps_to_goal * step))


def split_arcs(pieces: list[tuple[float, float]], count: int) -> list[tuple[float, float]]:
    """At least ``count`` arcs covering ``pieces``: with ``count`` = 1 their hull; otherwise
    each piece split into arcs of equal width, at least one per piece and the rest of the
    ``count`` shared out in proportion to the pieces' widths (the widest first)."""
    if not pieces:
        return []
    if count <= 1:
        return [(min(lo for lo, _ in pieces), max(hi for _, hi in pieces))]
    widths = [hi - lo for lo, hi in pieces]
    shares = [1] * len(pieces)
    for _ in range(count - len(pieces)):
        shares[max(range(len(pieces)), key=lambda i: widths[i] / shares[i])] += 1
    out = []
    for (lo, hi), n in zip(pieces, shares):
        width = (hi - lo) / n
        out += [(lo + j * width, lo + (j + 1) * width) for j in range(n)]
    return out
