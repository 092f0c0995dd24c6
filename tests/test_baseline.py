"""Tests of the contact-implicit baseline and of the planner-independent plan costs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from contactplan.errors import InputError
from contactplan.baselines.contact_implicit import BaselineOptions, solve_baseline
from contactplan.baselines.guess import straight_line_guess
from contactplan.baselines.metrics import fair_cost
from contactplan.pushing.checker import check_plan
from contactplan.pushing.geometry import standard_slider
from contactplan.pushing.problem import PushingProblem

@pytest.fixture(scope="module")
def easy_problem() -> PushingProblem:
    return PushingProblem(standard_slider("box"), [-0.1, 0.0, 0.0], [0.0, 0.0, 0.0], [-0.3, 0.0])


def test_baseline_solves_easy_box_push_and_passes_checker(easy_problem):
    result = solve_baseline(easy_problem, BaselineOptions(num_knots=20))
    assert result.solver_success, result.attempts
    assert result.success, result.violations
    assert check_plan(result.document) == []
    doc = result.document
    assert doc["lower_bound"] is None and doc["gap"] is None and doc["cost"] is None  # its objective is its own
    assert doc["stats"]["objective"] == pytest.approx(result.cost) and result.attempts[-1][1] == "SolutionFound"
    assert len(doc["knots"]) == 20
    pushed = [k for k in doc["knots"] if np.linalg.norm(k["force"]) > 0]
    assert pushed and all(k["contact_face"] is not None for k in pushed)
    # The slider ends at the goal and the push is along +x.
    assert np.allclose(doc["knots"][-1]["slider"], [0.0, 0.0, 0.0], atol=1e-6)
    assert all(k["force"][0] > 0 for k in pushed)


def test_straight_line_guess_meets_the_boundary(easy_problem):
    guess = straight_line_guess(easy_problem, 13)
    assert np.allclose(guess["slider"][0], easy_problem.start)
    assert np.allclose(guess["slider"][-1], easy_problem.goal)
    assert np.allclose(guess["pusher"][0], easy_problem.pusher_start)
    assert np.allclose(guess["pusher"][-1], easy_problem.pusher_goal)
    # Pushing +x means pushing on the face whose outward normal is −x.
    assert np.allclose(easy_problem.slider.face_normal(guess["face"]), [-1.0, 0.0])


def test_baseline_options_are_validated():
    with pytest.raises(InputError, match="BaselineOptions.num_knots must be an integer ≥ 3"):
        BaselineOptions(num_knots=2)
    with pytest.raises(InputError, match="BaselineOptions.solver must be one of 'snopt', 'ipopt'"):
        BaselineOptions(solver="mosek")


def _plan(knots) -> dict:
    square = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]
    return {
        "slider": {"vertices": square, "parts": [square]},
        "knots": [{"slider": list(s), "pusher": list(p)} for s, p in knots],
    }


def test_fair_cost_of_a_hand_made_plan():
    # Pusher moves 0.1 m; then slider and pusher both translate 0.1 m; then the slider
    # turns by π/2 in place: each vertex (at 0.1·√2 from the centre) moves by the chord
    # 2 · 0.1√2 · sin(π/4) = 0.2 m.
    plan = _plan(
        [
            ((0.0, 0.0, 0.0), (-0.3, 0.0)),
            ((0.0, 0.0, 0.0), (-0.2, 0.0)),
            ((0.1, 0.0, 0.0), (-0.1, 0.0)),
            ((0.1, 0.0, math.pi / 2), (-0.1, 0.0)),
        ]
    )
    cost = fair_cost(plan)
    assert cost["length"] == pytest.approx(0.1 + (0.1 + 0.1) + 0.2)
    assert cost["squared"] == pytest.approx(0.01 + (0.01 + 0.01) + 0.04)
    assert cost["slider_length"] == pytest.approx(0.3)
    assert cost["pusher_squared"] == pytest.approx(0.02)


def test_fair_length_cost_does_not_depend_on_the_knot_count():
    coarse = _plan([((0.0, 0.0, 0.0), (-0.3, 0.0)), ((0.2, 0.0, 0.0), (-0.1, 0.0))])
    fine = _plan([((0.1 * k, 0.0, 0.0), (-0.3 + 0.1 * k, 0.0)) for k in range(3)])
    assert fair_cost(fine)["length"] == pytest.approx(fair_cost(coarse)["length"]) == pytest.approx(0.4)
    assert fair_cost(fine)["squared"] == pytest.approx(0.5 * fair_cost(coarse)["squared"])
