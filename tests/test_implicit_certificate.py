"""Certified gaps of the mode-free planner: heading arcs, linearized rotations, the reference,
the one-link finger, and configuration-only fingers."""

import dataclasses
import json
import math

import numpy as np
import pytest

from contactplan.errors import InputError
from contactplan.implicit import LinkFinger, PlannerOptions, check_plan, make_task, plan, plan_to_dict
from contactplan.implicit.bounds import HeadingArc, heading_arcs
from contactplan.implicit.reference import reference_search
from contactplan.implicit.task_io import task_from_dict, task_to_dict
from contactplan.implicit.transcription import Tightening
from contactplan.relax import RelaxationOptions


def _with_box(task, **changes):
    return dataclasses.replace(task, bodies=(dataclasses.replace(task.bodies[0], **changes),))


def test_arc_extremes_of_cos_and_sin():
    arc = HeadingArc(-0.5 * math.pi - 0.1, 0.2)
    assert arc.cos_range() == pytest.approx((math.cos(-0.5 * math.pi - 0.1), 1.0))
    assert arc.sin_range() == pytest.approx((-1.0, math.sin(0.2)))
    assert HeadingArc(-4.0, 4.0).cos_range() == (-1.0, 1.0) and not HeadingArc(-4.0, 4.0).restricts


def test_reachable_heading_arcs_of_the_flip():
    task = make_task("flipup", 10)
    arcs = heading_arcs(task, task.bodies[0])
    step = task.max_rotation_step
    assert arcs[0].lower == arcs[0].upper == 0.0
    assert arcs[-1].lower == pytest.approx(-0.5 * math.pi) and arcs[-1].upper == pytest.approx(-0.5 * math.pi)
    assert arcs[3].lower == pytest.approx(-3 * step) and arcs[7].upper == pytest.approx(-0.5 * math.pi + 2 * step)


def test_reachable_heading_arcs_hold_a_turn_the_long_way_round():
    from contactplan.implicit.bounds import reachable_arcs

    # 11 steps of 0.6 rad reach a half-turn either way: both turns stay on every knot's arc.
    arcs = reachable_arcs(0.0, 0.6, 12, math.pi)
    for sign in (1, -1):
        headings = np.clip(sign * 0.3 * np.arange(12), -math.pi, math.pi)
        assert all(np.cos(h - a.middle) >= np.cos(a.half_width) - 1e-12 for h, a in zip(headings, arcs))
    assert (arcs[5].lower, arcs[5].upper) == pytest.approx((-3.0, 3.0))
    # Where only one way round is short enough, the arcs keep to it.
    short = reachable_arcs(0.0, 0.3, 8, 1.5)
    assert (short[3].lower, short[3].upper) == pytest.approx((0.3, 0.9))


def test_heading_range_is_validated_and_checked():
    with pytest.raises(InputError, match=r"heading_range must be \(θ_min, θ_max\) with θ_min ≤ θ_start"):
        _with_box(make_task("push"), heading_range=(0.1, 0.3))
    with pytest.raises(InputError, match="inside the box's heading_range"):
        _with_box(make_task("flipup"), heading_range=(-0.3, 0.3))


def test_translate_push_is_certified_within_one_percent():
    """The planar push with the heading held (x, y free, torque balanced): measured gap 0.35 %
    at N = 6 and 2.5 % at N = 10 (benchmarks/results/implicit_certificate.md)."""
    task = _with_box(make_task("push", 6), motion="translate")
    result = plan(task)
    assert 0.0 <= result.gap < 0.01
    assert check_plan(plan_to_dict(result)) == []
    assert result.trajectory.body_poses["box"][:, 2] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.slow
def test_linearized_rotations_are_exact_on_a_pinned_heading():
    """A planar box whose heading range is one point relaxes exactly as tightly as the
    translating box; without the linearization its bound is far lower."""
    task = make_task("push", 6)
    pinned = _with_box(task, heading_range=(0.0, 0.0))
    translate = plan(_with_box(task, motion="translate")).lower_bound
    assert plan(pinned).lower_bound == pytest.approx(translate, rel=2e-3)
    loose = plan(pinned, PlannerOptions(tightening=Tightening(heading_arcs=True, linear_link=False)))
    assert loose.lower_bound < 0.8 * translate


def test_reference_is_an_upper_bound_above_the_certificate():
    task = make_task("push-1d", 6)
    result = plan(task)
    reference = reference_search(task, starts=3, seed=1)
    assert reference.starts == 3 and 1 <= reference.feasible <= 3
    assert reference.best_cost >= result.lower_bound * (1 - 1e-5)  # the SDP solves to a relative 1e-6
    document = plan_to_dict(result, reference)
    assert document["stats"]["reference_cost"] == pytest.approx(reference.best_cost)
    with pytest.raises(InputError, match="reference starts must be an integer ≥ 1"):
        reference_search(task, starts=0)


def test_link_finger_validation_and_round_trip():
    finger = LinkFinger("arm", base=(0.0, 1.0), length=0.5, angle=-1.0, max_joint_step=0.2)
    assert math.dist(finger.position, finger.base) == pytest.approx(0.5)
    assert finger.max_step == pytest.approx(2 * 0.5 * math.sin(0.1))
    with pytest.raises(InputError, match="max_joint_step must be below π"):
        LinkFinger("arm", base=(0.0, 1.0), length=0.5, angle=-1.0, max_joint_step=4.0)
    task = make_task("push-link")
    again = task_from_dict(json.loads(json.dumps(task_to_dict(task))))
    assert again == task and isinstance(again.fingers[0], LinkFinger)


@pytest.mark.slow
def test_link_finger_push_plans_and_passes_the_checker():
    result = plan(make_task("push-link", 10))
    document = plan_to_dict(result)
    assert check_plan(document) == []
    assert result.lower_bound <= result.cost * (1 + 1e-6)
    finger = make_task("push-link").fingers[0]
    tips = result.trajectory.fingers["finger"]
    assert [math.dist(p, finger.base) for p in tips] == pytest.approx([finger.length] * len(tips), rel=1e-5)
    assert "sliding right" in result.modes["box:bottom_left/table"]
    assert result.trajectory.body_poses["box"][-1][0] == pytest.approx(0.3, abs=1e-6)


def test_checker_rejects_a_tip_off_the_link():
    options = PlannerOptions(relaxation=RelaxationOptions("eq"), tightening=Tightening(False, False))
    result = plan(make_task("push-link", 10), options)
    document = plan_to_dict(result)
    assert check_plan(document) == []
    document["steps"][4]["fingers"]["finger"][1] += 0.01
    assert "link" in {v.check for v in check_plan(document)}
