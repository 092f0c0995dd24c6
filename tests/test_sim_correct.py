"""Corrective contacts and the numbering of contacts in the closed loop.

* from a box resting 3 cm short of its goal, the correction pushes the face whose inward
  normal points at the goal, reaches the goal exactly, and the independent checker accepts it;
* a contact without force (a touch that moves nothing) has no phase of its own, yet the
  closed loop numbers the contacts as the plan's segments do;
* in simulation, a slider misplaced at the start ends within the success tolerance with
  corrections and outside it without them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from handmade_plans import HALF, RADIUS, knot, plan_document, push_knots
from contactplan.pushing.checker import check_plan
from contactplan.pushing.sequence import SequenceConfig
from contactplan.sim.closed_loop import phases, simulate_closed_loop
from contactplan.sim.closed_run import _contact_ranks
from contactplan.sim.correct import corrective_plan, inward_normals, off_goal, ranked_faces
from contactplan.sim.mpc import MPCConfig
from contactplan.sim.open_loop import PlanMotion
from contactplan.sim.scene import SimConfig


def _resting_box() -> dict:
    document = plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.3, 0.0)), knot(1.0, [0.0, 0.0, 0.0], (-0.3, 0.0))])
    document["pusher_goal"] = [-0.3, 0.0]
    return document


def test_inward_normals_of_the_square_point_inside():
    vertices = np.array([[-HALF, -HALF], [HALF, -HALF], [HALF, HALF], [-HALF, HALF]])
    normals = inward_normals(vertices)
    middles = 0.5 * (vertices + np.roll(vertices, -1, axis=0))
    assert np.all(np.sum(normals * -middles, axis=1) > 0)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)


def test_a_box_short_of_its_goal_is_pushed_on_its_far_face_to_the_goal():
    document = _resting_box()
    pose, pusher = np.array([-0.03, 0.0, 0.0]), np.array([-0.2, 0.0])
    assert ranked_faces(document, pose)[0] == 3  # the left face x = −0.1: its inward normal is +x
    plan = corrective_plan(document, pose, pusher, SequenceConfig(model="ellipsoid"))
    assert plan is not None and plan["stats"]["sequence"]["goal_reached"]
    assert {k["contact_face"] for k in plan["knots"]} - {None} == {3}
    assert plan["knots"][0]["slider"] == pytest.approx(pose.tolist(), abs=1e-9)
    assert plan["knots"][-1]["slider"] == pytest.approx(document["goal"], abs=1e-6)
    assert check_plan(plan) == []


def test_off_goal_uses_both_tolerances():
    goal = np.zeros(3)
    assert not off_goal(np.array([0.009, 0.0, 0.08]), goal, 0.01, math.radians(5.0))
    assert off_goal(np.array([0.011, 0.0, 0.0]), goal, 0.01, math.radians(5.0))
    assert off_goal(np.array([0.0, 0.0, 0.1]), goal, 0.01, math.radians(5.0))


def test_a_contact_without_force_keeps_its_number():
    touch = [knot(1.0, [0.0, 0.0, 0.0], (-HALF - RADIUS, 0.0), face=3), knot(1.0, [0.0, 0.0, 0.0], (-HALF - RADIUS, 0.0), face=3)]
    for k in touch:
        k["mode"] = "face_3_touch"
    pushing = push_knots(0.0, 0.0, 0.3, steps=3, t0=2.0)
    for k in pushing:
        k["mode"] = "face_3_push"
    between = knot(1.5, [0.0, 0.0, 0.0], (-HALF - RADIUS - 0.01, 0.0))
    document = plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.3, 0.0)), *touch, between, *pushing])
    motion = PlanMotion.from_document(document)
    cut = phases(motion)
    contact_phases = [p for p in cut if p.face is not None]
    assert len(contact_phases) == 1  # the touch has no force, so no phase
    ranks = [r for r in _contact_ranks(document, motion, cut) if r is not None]
    assert ranks == [1]  # the push is the plan's second contact segment


@pytest.mark.slow
def test_corrective_contacts_bring_a_misplaced_slider_to_the_goal():
    knots = push_knots(contact_y=0.05, force_angle=0.0, kappa=0.3, steps=8, t0=2.0)
    document = plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.3, 0.0)), *knots])
    config = SimConfig(robot="finger", start_offset=(0.01, -0.01, 0.05))
    without = simulate_closed_loop(document, config, MPCConfig(max_corrections=0)).metrics
    corrected = simulate_closed_loop(document, config).metrics
    assert without["corrections"] == 0 and not without["success"]
    assert 1 <= corrected["corrections"] <= MPCConfig().max_corrections
    assert corrected["success"]
    assert corrected["final_position_error_m"] < 0.5 * without["final_position_error_m"]
    # before its corrections the run ended where the uncorrected one did
    assert corrected["plan_end_position_error_m"] == pytest.approx(without["final_position_error_m"], abs=2e-3)
