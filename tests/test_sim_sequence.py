"""The fixed-sequence re-solve and the force–motion models the execution uses.

* the quartic fitted to the exact uniform-pressure limit surface predicts twist directions
  several times closer to the exact ones than the ellipsoid does;
* solving a planned box plan's mode sequence again (ellipsoidal model) gives a denser plan
  the independent checker accepts, with the same contacted faces and every step turning
  less; from a misplaced start or from inside a contact it still reaches the goal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from contactplan.pushing.checker import check_plan
from contactplan.pushing.force_motion import EllipsoidalSurface, _quadrature, exact_wrench, quartic_surface
from contactplan.pushing.geometry import standard_slider
from contactplan.pushing.limit_surface import LimitSurface
from contactplan.pushing.planner import PushingPlanner
from contactplan.pushing.problem import PushingProblem
from contactplan.pushing.sequence import SequenceConfig, SequenceStatus, resolve_sequence, segments
from contactplan.sim.closed_loop import face_model


def _exact_twist(points, rho, w):
    """The twist direction whose exact friction wrench is opposite to ``w`` (least squares)."""
    def residual(v):
        f = exact_wrench(points, v, rho)
        return f / np.linalg.norm(f) - w / np.linalg.norm(w)

    v = least_squares(residual, w).x
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("name", ["box", "tee"])
def test_quartic_limit_surface_predicts_twists_closer_than_the_ellipsoid(name):
    slider = standard_slider(name)
    rho = LimitSurface.for_slider(list(slider.parts), 0.1, 0.5, 9.81).rho
    quartic = quartic_surface(slider.parts, rho)
    points = _quadrature(slider.parts)
    errors = {"quartic": [], "ellipsoid": []}
    for face in range(slider.num_faces):
        v0, v1 = slider.face(face)
        tangent = (v1 - v0) / np.linalg.norm(v1 - v0)
        normal = np.array([-tangent[1], tangent[0]])
        for s in (0.25, 0.5, 0.75):
            r = (v0 + s * (v1 - v0)) / rho
            for ratio in (-0.1, 0.1):
                f = normal + ratio * tangent
                w = np.array([f[0], f[1], r[0] * f[1] - r[1] * f[0]])
                exact = _exact_twist(points, rho, w)
                for label, model in (("quartic", quartic), ("ellipsoid", EllipsoidalSurface())):
                    g = np.asarray(model.gradient(w), dtype=float)
                    errors[label].append(math.degrees(math.acos(min(1.0, g @ exact / np.linalg.norm(g)))))
    assert np.mean(errors["quartic"]) < 2.5
    assert np.mean(errors["quartic"]) < 0.5 * np.mean(errors["ellipsoid"])


def test_sticking_and_sliding_on_the_quartic_model_move_the_contact_consistently():
    slider = standard_slider("box")
    ls = LimitSurface.for_slider(list(slider.parts), 0.1, 0.5, 9.81)
    document = {"slider": slider.to_json(), "friction": {"pusher": 0.1}, "limit_surface": {"f_max": ls.f_max, "tau_max": ls.tau_max}}
    face = face_model(document, 0, model="quartic")
    a = 0.08
    cone = face.motion_cone(a)
    edges = [face._edge_twist(a, beta)[1] for beta in (-face.mu, face.mu)]
    inside = 0.1 * (edges[0] / np.linalg.norm(edges[0]) + edges[1] / np.linalg.norm(edges[1]))
    outside = 0.1 * (2.0 * edges[1] / np.linalg.norm(edges[1]) - edges[0] / np.linalg.norm(edges[0]))
    assert np.all(cone @ inside > 0) and not np.all(cone @ outside >= 0)
    twist = face.sticking_twist(a, inside)
    r = face.contact_point(a)
    v_c = twist[:2] + twist[2] * np.array([-r[1], r[0]])
    assert [v_c @ face.inward_normal, v_c @ face.tangent] == pytest.approx(inside, abs=1e-9)  # the contact point sticks
    for mode, sign in (("slide+", 1.0), ("slide-", -1.0)):
        twist_map, rate = face.twist_map(a, mode)
        u = np.array([0.1, sign * 0.2])
        moved = twist_map @ u
        v_c = moved[:2] + moved[2] * np.array([-r[1], r[0]])
        assert v_c @ face.inward_normal == pytest.approx(u[0])  # the pusher stays on the face
        assert sign * (rate @ u) > 0  # and slides the way of its mode


@pytest.fixture(scope="module")
def box_plan():
    return PushingPlanner().plan(PushingProblem(standard_slider("box"), [-0.12, 0.04, 0.9], [0.0, 0.0, 0.0])).document


def _contacts(document):
    return [s.face for s in segments(document) if s.face is not None]


def test_dense_resolve_of_a_planned_sequence_passes_the_checker(box_plan):
    config = SequenceConfig(model="ellipsoid")
    solution = resolve_sequence(box_plan, config)
    assert solution.status is SequenceStatus.SOLVED
    dense = solution.document
    assert check_plan(dense) == []
    assert _contacts(dense) == _contacts(box_plan)
    assert len(dense["knots"]) > len(box_plan["knots"])
    turns = [abs(b["slider"][2] - a["slider"][2]) for a, b in zip(dense["knots"], dense["knots"][1:])]
    assert max(turns) <= config.max_step_rotation_rad + 1e-6
    assert dense["friction"] == box_plan["friction"]  # the plan states the world's friction; its forces keep the margin
    assert dense["stats"]["sequence"]["goal_reached"]


def test_resolve_from_a_misplaced_start_and_from_inside_a_contact_reaches_the_goal(box_plan):
    config = SequenceConfig(model="ellipsoid")
    start = np.asarray(box_plan["start"]) + [0.004, -0.004, 0.03]
    moved = resolve_sequence(box_plan, config, start_pose=start)
    assert moved.status is SequenceStatus.SOLVED and moved.document["stats"]["sequence"]["goal_reached"]
    assert moved.document["knots"][0]["slider"] == pytest.approx(start.tolist())
    assert moved.document["knots"][-1]["slider"][:2] == pytest.approx(box_plan["goal"][:2], abs=1e-6)
    contact = next(s for s in segments(box_plan) if s.face is not None)
    middle = box_plan["knots"][contact.knots[1]]
    inside = resolve_sequence(box_plan, config, middle["slider"], middle["pusher"], first_contact=0, progress=0.5)
    assert inside.status is SequenceStatus.SOLVED
    assert _contacts(inside.document) == _contacts(box_plan)
    assert inside.document["knots"][-1]["slider"][:2] == pytest.approx(box_plan["goal"][:2], abs=1e-3)


def test_an_impossible_start_is_reported_not_raised(box_plan):
    far = resolve_sequence(box_plan, SequenceConfig(model="ellipsoid"), start_pose=[0.9, 0.9, 0.0])
    assert far.status is SequenceStatus.INVALID_START and far.document is None
    done = resolve_sequence(box_plan, SequenceConfig(model="ellipsoid"), first_contact=len(_contacts(box_plan)))
    assert done.status is SequenceStatus.NO_CONTACT
