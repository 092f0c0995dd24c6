"""A restriction that Drake's Clarabel fails on is solved another way before its path is dropped."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_convex_4_instance_68_keeps_its_cheapest_two_contact_path():
    """On this instance Drake's Clarabel fails on the restriction of the cheapest path
    (faces 2 → 1) under its retry settings (2026-12-18, Drake 1.58); through the clarabel
    wheel it is restricted, and the plan on it (33.68) is kept instead of a three-contact
    one (40.47). Where Drake's Clarabel succeeds, the same plan results."""
    from contactplan.pushing.checker import check_plan
    from contactplan.pushing.config import PushingConfig
    from contactplan.pushing.instances import load_instances, resolve_slider
    from contactplan.pushing.planner import PushingPlanner
    from contactplan.pushing.problem import PushingProblem

    descriptions, instances = load_instances(REPO / "benchmarks" / "instances" / "pushing_public.json")
    inst = instances[68]
    slider = resolve_slider(inst.slider_name, descriptions.get(inst.slider_name))
    problem = PushingProblem(slider, inst.start, inst.goal, inst.pusher_start, inst.pusher_goal, PushingConfig())
    result = PushingPlanner().plan(problem)
    faces = [m for m in result.modes if m.startswith("face")]
    assert [f.split("_")[1] for f in faces] == ["2", "1"]
    assert result.cost == pytest.approx(33.685, abs=0.01)
    assert result.lower_bound <= result.cost
    assert not check_plan(result.document)
