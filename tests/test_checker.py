"""Tests of the independent plan checker on hand-built plans.

The slider is a 0.2 m square centred on its centroid; the pusher pushes on face 3, the
left face x = −0.1 (outward normal −x). Pushing knots are integrated forward from the
model of PLAN_FORMAT.md: w_k = κ g_k with g_k on the limit surface.
"""

from __future__ import annotations

import json
import math

import pytest

from contactplan.pushing.checker import CheckTolerances, Violation, check_plan, check_plan_file

from handmade_plans import F_MAX, HALF, LEFT_FACE, RADIUS, RHO, SQUARE, WEIGHTS, knot, plan_document, push_knots, with_claims


def _translation_plan(approach_from=(-0.3, 0.0)) -> dict:
    """Free approach to the centre of the left face, then four pushes of 0.01 m along +x."""
    approach = knot(0.0, [0.0, 0.0, 0.0], approach_from)
    return plan_document([approach, *push_knots(0.0, 0.0, 0.01 / RHO, steps=4, t0=1.0)])


def _rotation_plan(**kwargs) -> dict:
    return plan_document(push_knots(contact_y=0.05, force_angle=0.05, kappa=0.02, steps=10, **kwargs))


def _checks(violations: list[Violation]) -> set[str]:
    return {violation.check for violation in violations}


def test_translation_plan_is_valid():
    plan = _translation_plan()
    assert plan["knots"][1]["force"] == pytest.approx([F_MAX, 0.0])
    assert plan["knots"][2]["slider"] == pytest.approx([0.01, 0.0, 0.0])
    assert check_plan(plan) == []


def test_rotating_plan_is_valid():
    plan = _rotation_plan()
    assert abs(plan["goal"][2]) > 0.05
    assert check_plan(plan) == []


def test_goal_angle_is_compared_modulo_two_pi():
    plan = _rotation_plan()
    plan["goal"][2] += 2 * math.pi
    assert check_plan(plan) == []


def test_wrong_boundary_condition():
    plan = _translation_plan()
    plan["goal"][0] += 0.01
    violations = check_plan(plan)
    assert _checks(violations) == {"boundary"}
    assert violations[0].knot == len(plan["knots"]) - 1
    assert violations[0].value == pytest.approx(0.01)


def test_decreasing_time():
    plan = _translation_plan()
    plan["knots"][3]["t"] = 0.5
    assert _checks(check_plan(plan)) == {"time"}


def test_pusher_penetrating_at_a_knot():
    violations = check_plan(_translation_plan(approach_from=(-0.05, 0.0)))
    assert _checks(violations) == {"penetration"}
    assert {violation.knot for violation in violations} == {0}


def test_free_segment_through_the_slider():
    violations = check_plan(_translation_plan(approach_from=(0.3, 0.0)))
    assert _checks(violations) == {"penetration"}
    assert "segment" in violations[0].message


def test_union_of_parts_with_pusher_in_the_notch():
    parts = [[[0, 0], [2, 0], [2, 1], [0, 1]], [[0, 1], [1, 1], [1, 2], [0, 2]]]
    outline = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]
    notch = 1.0 + RADIUS / math.sqrt(2)
    inside = 1.0 + RADIUS / 2

    def single_knot(pusher):
        return plan_document([knot(0.0, [0.0, 0.0, 0.0], pusher)], vertices=outline, parts=parts)

    assert check_plan(single_knot([1.0 + RADIUS, 1.0 + RADIUS])) == []
    assert _checks(check_plan(single_knot([notch, notch]))) == {"penetration"}
    assert _checks(check_plan(single_knot([inside, inside]))) == {"penetration"}


def test_force_outside_friction_cone():
    plan = plan_document(push_knots(contact_y=0.05, force_angle=0.3, kappa=0.02, steps=5))
    violations = check_plan(plan)
    assert _checks(violations) == {"friction"}
    assert len(violations) == 5


def test_force_without_contact_face():
    plan = _translation_plan()
    plan["knots"][2]["contact_face"] = None
    assert _checks(check_plan(plan)) == {"contact"}


def test_pusher_not_touching_its_face():
    plan = _translation_plan()
    plan["knots"][0]["contact_face"] = LEFT_FACE
    violations = check_plan(plan)
    assert _checks(violations) == {"contact"}
    assert violations[0].value == pytest.approx(0.3 - HALF - RADIUS)


def test_slider_moving_without_force():
    plan = _translation_plan()
    plan["knots"][2]["force"] = [0.0, 0.0]
    violations = check_plan(plan)
    assert _checks(violations) == {"unforced_motion"}
    assert violations[0].knot == 2


def test_force_off_the_limit_surface():
    violations = check_plan(_rotation_plan(force_scale=2.0))
    assert _checks(violations) == {"limit_surface"}
    assert violations[0].value == pytest.approx(1.0)


def test_trapezoidal_plans_are_checked_with_their_own_rule():
    knots = push_knots(contact_y=0.05, force_angle=0.0, kappa=0.3, steps=4, integration="trapezoidal")
    assert check_plan(plan_document(knots, integration="trapezoidal")) == []
    assert "dynamics" in _checks(check_plan(plan_document(knots, integration="euler")))
    plan = plan_document(knots, integration="midpoint")
    assert _checks(check_plan(plan)) == {"format"}


def test_twist_not_along_the_limit_surface_normal():
    assert _checks(check_plan(_rotation_plan(rotation_sign=-1.0))) == {"dynamics"}


def test_pusher_sliding_on_the_face():
    plan = _translation_plan()
    for j, entry in enumerate(plan["knots"][2:], start=1):
        entry["pusher"][1] += 0.002 * j
    plan["pusher_goal"] = list(plan["knots"][-1]["pusher"])
    assert "sticking" in _checks(check_plan(plan))


def test_nonzero_force_at_the_last_knot():
    plan = _translation_plan()
    plan["knots"][-1]["force"] = [F_MAX, 0.0]
    assert _checks(check_plan(plan)) == {"final_force"}


def test_nan_in_a_knot():
    plan = _translation_plan()
    plan["knots"][2]["force"][0] = math.nan
    violations = check_plan(plan)
    assert [(v.knot, v.check) for v in violations] == [(2, "format")]
    assert "NaN" in violations[0].message


def test_wrong_format_string():
    plan = _translation_plan()
    plan["format"] = "contactplan.pushing.plan/0"
    assert [(v.knot, v.check) for v in check_plan(plan)] == [(None, "format")]


@pytest.mark.parametrize("key", ["slider", "limit_surface", "knots", "pusher_goal"])
def test_missing_key(key):
    plan = _translation_plan()
    del plan[key]
    violations = check_plan(plan)
    assert _checks(violations) == {"format"}
    assert key in violations[0].message


def test_not_an_object():
    assert _checks(check_plan([])) == {"format"}


def test_clockwise_outline_is_a_format_error():
    plan = _translation_plan()
    plan["slider"]["vertices"] = SQUARE[::-1]
    assert _checks(check_plan(plan)) == {"format"}


def test_tolerances_are_used():
    plan = _translation_plan()
    plan["goal"][0] += 0.01
    assert check_plan(plan, CheckTolerances(position_m=0.02)) == []


def test_check_plan_file(tmp_path):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(_rotation_plan()))
    assert check_plan_file(path) == []
    path.write_text("{not json")
    assert _checks(check_plan_file(path)) == {"format"}
    assert _checks(check_plan_file(tmp_path / "missing.json")) == {"format"}


# ------------------------------------------------------------------ cost, bound, gaps


def _approach_and_push() -> tuple[dict, float]:
    """A free approach along x = −0.3 (three knots, the middle one 0.2 m in front of the left
    face's line), in front of the face, then four pushes of 1 cm; and its cost by hand."""
    free = [knot(t, [0.0, 0.0, 0.0], p) for t, p in ((0.0, (-0.3, 0.1)), (1.0, (-0.3, 0.0)), (2.0, (-HALF - RADIUS, 0.0)))]
    for k in free:
        k["mode"] = "free_r3"
    plan = plan_document([*free, *push_knots(0.0, 0.0, 0.01 / RHO, steps=4, t0=3.0)])
    pusher = (0.1**2 + (0.3 - HALF - RADIUS) ** 2) / RHO**2  # the two free steps
    pushes = 4 * (WEIGHTS["w_vertex"] + WEIGHTS["w_force"]) * (0.01 / RHO) ** 2  # every vertex moves 1 cm, ‖λ‖ = 1 cm / ρ
    distance = WEIGHTS["w_distance"] * RHO / 0.2
    return plan, pusher + pushes + distance + WEIGHTS["contact_cost"]


def test_a_stated_cost_is_recomputed_from_the_knots_and_the_weights():
    plan, cost = _approach_and_push()
    assert check_plan(with_claims(plan, cost, 0.9 * cost, {"free_r3": LEFT_FACE})) == []
    assert check_plan(with_claims(plan, cost, None, {"free_r3": LEFT_FACE})) == []  # a cost without a bound
    assert check_plan(plan) == []  # no claims at all
    violations = check_plan(with_claims(plan, cost + 1e-3, None, {"free_r3": LEFT_FACE}))
    assert _checks(violations) == {"cost"} and violations[0].value == pytest.approx(1e-3, rel=1e-3)


@pytest.mark.parametrize(
    "edit, checks",
    [
        (lambda p: p.update(cost=1.01 * p["cost"]), {"cost", "gap"}),
        (lambda p: p.update(lower_bound=1.01 * p["lower_bound"]), {"gap"}),
        (lambda p: p.update(lower_bound=1.5 * p["cost"], gap=(p["cost"] - 1.5 * p["cost"]) / (1.5 * p["cost"])), {"bound", "gap"}),
        (lambda p: p.update(gap=0.5 * p["gap"]), {"gap"}),
        (lambda p: p["certificate"].update(gap_variable=2 * p["certificate"]["gap_variable"]), {"gap"}),
        (lambda p: p["certificate"].update(contacts=2), {"gap"}),
        (lambda p: p["certificate"]["problem_class"]["cost_weights"].update(contact_cost=0.0), {"cost", "gap"}),
        (lambda p: p.update(cost=None), {"bound"}),
    ],
)
def test_a_plan_whose_cost_bound_or_gap_was_edited_is_rejected(edit, checks):
    plan, cost = _approach_and_push()
    plan = with_claims(plan, cost, 0.9 * cost, {"free_r3": LEFT_FACE})
    edit(plan)
    assert _checks(check_plan(plan)) == checks


def test_a_cost_needs_its_weights_and_distance_faces():
    plan, cost = _approach_and_push()
    assert _checks(check_plan(with_claims(plan, cost, None, {}))) == {"format"}
    claimed = with_claims(plan, cost, None, {"free_r3": LEFT_FACE})
    del claimed["certificate"]
    assert _checks(check_plan(claimed)) == {"format"}
