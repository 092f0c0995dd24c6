"""The plan's continuous-time motion between knots (contactplan.pushing.reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from contactplan.pushing.reference import interpolate_knots, se2_geodesic, wrap_angle


def test_geodesic_is_the_arc_of_a_constant_body_twist():
    # Unit body velocity along x while turning a quarter turn: a quarter circle of radius 2/π.
    radius = 2 / math.pi
    q0, q1 = np.zeros(3), np.array([radius, radius, math.pi / 2])
    assert se2_geodesic(q0, q1, 0.0) == pytest.approx(q0)
    assert se2_geodesic(q0, q1, 1.0) == pytest.approx(q1)
    half = se2_geodesic(q0, q1, 0.5)
    assert half == pytest.approx([radius * math.sin(math.pi / 4), radius * (1 - math.cos(math.pi / 4)), math.pi / 4])
    straight = se2_geodesic(q0, np.array([0.3, -0.1, 0.0]), 0.25)
    assert straight == pytest.approx([0.075, -0.025, 0.0])


def test_contact_intervals_follow_the_geodesic_and_free_ones_a_line():
    t = np.array([0.0, 1.0, 2.0])
    q = np.array([[0.0, 0.0, 0.0], [2 / math.pi, 2 / math.pi, math.pi / 2], [2 / math.pi, 2 / math.pi, math.pi / 2]])
    p = np.array([[-0.1, 0.0], [2 / math.pi, 2 / math.pi - 0.1], [0.5, 0.5]])
    contact = np.array([True, False, False])
    pose, pusher, k = interpolate_knots(t, q, p, contact, 0.5)
    assert k == 0 and pose == pytest.approx(se2_geodesic(q[0], q[1], 0.5))
    c, s = math.cos(pose[2]), math.sin(pose[2])
    assert pusher == pytest.approx(pose[:2] + np.array([[c, -s], [s, c]]) @ [-0.1, 0.0])  # sticks in S
    pose, pusher, k = interpolate_knots(t, q, p, contact, 1.5)
    assert k == 1 and pose == pytest.approx(q[1]) and pusher == pytest.approx(0.5 * (p[1] + p[2]))


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(np.array([math.pi, -math.pi])) == pytest.approx([math.pi, math.pi])
