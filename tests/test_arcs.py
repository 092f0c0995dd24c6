import math

import numpy as np
import pytest

from contactplan.relax.arcs import arc_intersection, split_arcs, two_end_arcs

GRID = np.linspace(-3 * math.pi, 3 * math.pi, 20001)


def _on(angles, arc):
    lo, hi = arc
    return (hi - lo >= 2 * math.pi) | (np.cos(angles - 0.5 * (lo + hi)) >= math.cos(0.5 * (hi - lo)) - 1e-12)


@pytest.mark.parametrize(
    "first, second",
    [((0.0, 1.0), (0.5, 2.0)), ((-3.0, 3.0), (2.5, 3.8)), ((-1.0, 5.0), (-1.5, -0.5)), ((0.0, 0.5), (2.0, 3.0)), ((-4.0, 4.0), (-0.1, 0.1)), ((0.0, 1.0), (-9.0, 9.0))],
)
def test_the_intersection_holds_exactly_the_angles_on_both_arcs_modulo_two_pi(first, second):
    pieces = arc_intersection(first, second)
    both = _on(GRID, first) & _on(GRID, second)
    inside = np.zeros_like(GRID, dtype=bool)
    for piece in pieces:
        inside |= _on(GRID, piece)
        if first[1] - first[0] < 2 * math.pi:
            assert first[0] - 1e-12 <= piece[0] <= piece[1] <= first[1] + 1e-12
    assert np.array_equal(inside, both)
    assert pieces == sorted(pieces)


def test_a_wide_first_arc_returns_the_second_whole_near_its_middle():
    assert np.allclose(arc_intersection((-4.0, 4.0), (6.0, 6.5)), [(6.0 - 2 * math.pi, 6.5 - 2 * math.pi)])
    with pytest.raises(ValueError, match="lo <= hi"):
        arc_intersection((1.0, 0.0), (0.0, 1.0))


def test_two_end_arcs_take_both_ways_round():
    # 2 + 2 steps of 1 rad from 0 to π: the joint lies within 2 rad of both, either way round.
    pieces = two_end_arcs(0.0, 2, math.pi, 2, 1.0)
    assert np.allclose(pieces, [(-2.0, 2.0 - math.pi), (math.pi - 2.0, 2.0)])
    assert two_end_arcs(0.0, 1, 3.0, 1, 1.0) == []
    assert two_end_arcs(0.3, 2, None, 0, 1.0) == [(0.3 - 2.0, 2.3)]


def test_split_arcs_cover_the_pieces_one_at_least_per_piece():
    pieces = [(0.0, 0.2), (1.0, 2.0)]
    assert split_arcs(pieces, 1) == [(0.0, 2.0)]
    assert split_arcs(pieces, 2) == pieces
    three = split_arcs(pieces, 3)
    assert np.allclose(three, [(0.0, 0.2), (1.0, 1.5), (1.5, 2.0)])
    assert np.allclose(split_arcs(pieces, 4), [(0.0, 0.2), (1.0, 4 / 3), (4 / 3, 5 / 3), (5 / 3, 2.0)])
    assert split_arcs([], 3) == []
