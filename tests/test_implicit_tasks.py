"""Every shipped planar task plans at a small horizon and its plan passes the checker;
the checker rejects corrupted plans."""

import copy
import math

import pytest

from contactplan.implicit import PlannerOptions, check_plan, make_task, plan, plan_to_dict
from contactplan.relax import RelaxationOptions

HORIZON = 5
SHOR = PlannerOptions(relaxation=RelaxationOptions(variant="shor"))


@pytest.fixture(scope="module")
def planned():
    cache = {}

    def get(name):
        if name not in cache:
            result = plan(make_task(name, HORIZON), SHOR)
            cache[name] = (result, plan_to_dict(result))
        return cache[name]

    return get


@pytest.mark.parametrize("name", ["push", "flipup", "flipup-in-place", "two-finger"])
def test_task_plans_and_passes_the_checker(planned, name):
    result, document = planned(name)
    assert check_plan(document) == []
    assert result.lower_bound <= result.cost * (1 + 1e-6)
    assert result.problem_size["psd_blocks"] == HORIZON  # knot-0 forces + one per knot pair
    assert set(result.tightness.violations) >= {"complementarity", "so2", "torque", "rotation"}
    assert len(document["steps"]) == HORIZON


def test_push_mode_sequence(planned):
    result, _ = planned("push")
    finger = result.modes["finger/box:left"]
    assert finger[0] == finger[-1] == "non-contact" and "sticking" in finger[1:-1]
    for corner in ("box:bottom_left/table", "box:bottom_right/table"):
        modes = result.modes[corner]
        assert modes[0] == modes[-1] == "sticking" and "sliding right" in modes
    assert result.trajectory.body_poses["box"][-1][0] == pytest.approx(0.3, abs=1e-6)


@pytest.mark.parametrize("name", ["flipup", "flipup-in-place", "two-finger"])
def test_flips_end_on_the_side(planned, name):
    result, _ = planned(name)
    x, y, theta = result.trajectory.body_poses["box"][-1]
    assert theta == pytest.approx(-0.5 * math.pi, abs=1e-5)
    assert y == pytest.approx(0.1, abs=1e-6)
    assert result.trajectory.contact("box:top_right/table").lambda_n[-1] > 0.1
    assert result.modes["box:bottom_left/table"][-1] == "non-contact"


def test_in_place_pivot_does_not_slide(planned):
    result, _ = planned("flipup-in-place")
    pivot = result.trajectory.contact("box:bottom_right/table")
    assert max(abs(v) for v in pivot.v_rel) < 1e-6
    assert all(m != "non-contact" for m in result.modes["box:bottom_right/table"][:-1])


def test_two_fingers_both_touch(planned):
    result, _ = planned("two-finger")
    for name in ("finger/box:left", "finger2/box:top"):
        assert any(m != "non-contact" for m in result.modes[name])


def _first_contact_knot(document, name):
    return next(s["k"] for s in document["steps"] if s["contacts"][name]["lambda_n"] > 0.1)


def _corrupt(document, edit):
    bad = copy.deepcopy(document)
    edit(bad)
    return {v.check for v in check_plan(bad)}


def test_checker_rejects_corrupted_plans(planned):
    _, document = planned("push")
    finger = "finger/box:left"
    k = _first_contact_knot(document, finger)

    def more_force(d):
        d["steps"][k]["contacts"][finger]["lambda_n"] *= 1.5

    def finger_inside(d):
        d["steps"][k]["fingers"]["finger"][0] += 0.05

    def finger_away(d):
        d["steps"][k]["fingers"]["finger"][0] -= 0.02
        d["steps"][k]["contacts"][finger]["phi"] += 0.02

    def outside_cone(d):
        c = d["steps"][k]["contacts"]["box:bottom_left/table"]
        c["lambda_t"] = c["lambda_f"][0] = 2.0 * c["lambda_n"] + 1.0
        c["lambda_f"][1] = 0.0

    def wrong_speed(d):
        d["steps"][k]["contacts"]["box:bottom_right/table"]["v_rel"] += 0.1

    def missed_target(d):
        d["steps"][-1]["bodies"]["box"]["x"] -= 0.01

    assert "force_balance" in _corrupt(document, more_force)
    assert {"non_penetration", "signed_distance"} <= _corrupt(document, finger_inside)
    assert "complementarity" in _corrupt(document, finger_away)
    assert "friction_cone" in _corrupt(document, outside_cone)
    assert "relative_velocity" in _corrupt(document, wrong_speed)
    assert "target" in _corrupt(document, missed_target)
    assert {v.check for v in check_plan({"format": "contactplan.implicit.plan/1"})} == {"format"}
