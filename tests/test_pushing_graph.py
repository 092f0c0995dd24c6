"""Wiring of the mode graph: the tree layout, its size rule and its bound."""

from collections import Counter

import pytest

from contactplan.gcs.shortest_path import restrict, sample_paths, solve_relaxation
from contactplan.pushing.config import PushingConfig
from contactplan.pushing.geometry import standard_slider
from contactplan.pushing.graph import SOURCE, TARGET, build_mode_graph, contact_budget, face_histories
from contactplan.pushing.problem import PushingProblem
from contactplan.relax import SolverChoice

START = [-0.15, 0.05, 1.2]


def test_face_histories_and_automatic_contact_budget():
    assert face_histories(4, 3) == 4 + 12 + 36
    assert face_histories(8, 2) == 8 + 56
    tree = PushingConfig()
    assert contact_budget(tree, 4) == 3  # box: 52 histories
    assert contact_budget(tree, 8) == 2  # T: 456 histories with 3 contacts
    assert contact_budget(PushingConfig(max_contacts=3), 8) == 3
    assert contact_budget(PushingConfig(graph_layout="layered"), 8) == 3


def test_tree_never_merges_flows():
    mg = build_mode_graph(PushingProblem(standard_slider("box"), START, [0, 0, 0]))
    indegree = Counter(v for _, v in mg.graph.edges)
    faces = [name for name in mg.modes if name.startswith("face_")]
    assert len(faces) == 2 * (4 + 12) + 36  # a final variant per history, a going one below K
    assert all(indegree[name] == 1 for name in mg.modes if name.startswith("free_"))
    # A face is entered once per route around the slider to it: at most two on a box.
    assert max(indegree[name] for name in faces) == 2
    assert mg.size["max_contacts"] == 3


def test_tree_bound_is_tighter_than_layered_and_still_a_bound():
    bounds, best = {}, {}
    for layout in ("layered", "tree"):
        problem = PushingProblem(standard_slider("box"), START, [0, 0, 0], config=PushingConfig(graph_layout=layout))
        mg = build_mode_graph(problem)
        relaxed = solve_relaxation(mg.graph, SOURCE, TARGET, SolverChoice(), preprocessing=layout != "tree")
        bounds[layout] = relaxed.lower_bound
        paths = sample_paths(mg.graph, SOURCE, TARGET, relaxed, 3)
        best[layout] = min(restrict(mg.graph, p, SolverChoice()).cost for p in paths)
    # Both graphs hold the same paths (≤ 3 contacts), so both bound the same optimum.
    assert bounds["tree"] >= bounds["layered"] * 1.02
    for layout in bounds:
        assert bounds[layout] <= min(best.values()) + 1e-4
    assert best["tree"] <= bounds["tree"] * 1.15


@pytest.mark.parametrize("value", [0, -1, 2.5])
def test_bad_contact_budget_is_rejected(value):
    from contactplan.errors import InputError

    with pytest.raises(InputError, match="max_contacts"):
        PushingConfig(max_contacts=value)


def test_start_at_the_goal_needs_no_contact():
    from contactplan.pushing.checker import check_plan
    from contactplan.pushing.planner import PushingPlanner

    plan = PushingPlanner().plan(PushingProblem(standard_slider("box"), [0.05, 0, 0], [0.05, 0, 0]))
    assert not any(m.startswith("face_") for m in plan.modes)
    assert plan.cost == pytest.approx(plan.lower_bound, rel=1e-4)
    assert check_plan(plan.document) == []
