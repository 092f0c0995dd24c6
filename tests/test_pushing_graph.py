"""Wiring of the mode graph: the tree layout, its size rule and its bound."""

from collections import Counter

import numpy as np
import pytest

from contactplan.gcs.shortest_path import restrict, sample_paths, solve_relaxation
from contactplan.pushing.build import build, build_tree
from contactplan.pushing.config import BuildOptions, ModelOptions, PushingConfig
from contactplan.pushing.geometry import standard_slider
from contactplan.pushing.graph import SOURCE, TARGET, BranchBuilder
from contactplan.pushing.problem import PushingProblem, face_histories
from contactplan.relax import SolverChoice

START = [-0.15, 0.05, 1.2]


def _config(max_contacts=None, **build) -> PushingConfig:
    return PushingConfig(model=ModelOptions(max_contacts=max_contacts), build=BuildOptions(**build))


def test_face_histories_and_automatic_contact_budget():
    assert face_histories(4, 3) == 4 + 12 + 36
    assert face_histories(8, 2) == 8 + 56
    assert PushingProblem(standard_slider("box"), START, [0, 0, 0]).max_contacts == 3  # 52 histories
    tee = PushingProblem(standard_slider("tee"), [0.1, 0.1, 1.0], [0, 0, 0])
    assert len(tee.contact_faces) == 8 and tee.max_contacts == 2  # 456 histories with 3 contacts
    assert PushingProblem(tee.slider, tee.start, tee.goal, config=_config(max_contacts=3)).max_contacts == 3


def test_tree_never_merges_flows():
    built = build_tree(PushingProblem(standard_slider("box"), START, [0, 0, 0]))
    mg = built.graph
    indegree = Counter(v for _, v in mg.graph.edges)
    faces = [name for name in mg.modes if name.startswith("face_")]
    assert len(faces) == 2 * (4 + 12) + 36  # a final variant per history, a going one below K
    assert all(indegree[name] == 1 for name in mg.modes if name.startswith("free_"))
    # A face is entered once per route around the slider to it: at most two on a box.
    assert max(indegree[name] for name in faces) == 2
    assert built.size.max_contacts == 3 and built.size.branches == 0
    assert (built.size.vertices, built.size.edges) == (len(mg.graph.vertices), len(mg.graph.edges))
    # Every face vertex carries its program on its outgoing edges only: one copy per out-edge.
    outdegree = Counter(u for u, _ in mg.graph.edges)
    assert built.size.psd_block_copies == sum(mg.relaxations[f].num_psd_blocks * outdegree[f] for f in faces)


def test_tree_bound_is_a_bound_close_to_the_best_sampled_path():
    problem = PushingProblem(standard_slider("box"), START, [0, 0, 0])
    graph = build_tree(problem).graph.graph
    relaxed = solve_relaxation(graph, SOURCE, TARGET, SolverChoice(), preprocessing=False)
    paths = sample_paths(graph, SOURCE, TARGET, relaxed, 3)
    best = min(restrict(graph, p, SolverChoice()).cost for p in paths)
    assert relaxed.lower_bound <= best + 1e-4 and best <= relaxed.lower_bound * 1.15


@pytest.mark.parametrize("value", [0, -1, 2.5])
def test_bad_contact_budget_is_rejected(value):
    from contactplan.errors import InputError

    with pytest.raises(InputError, match="ModelOptions.max_contacts must be an integer ≥ 1"):
        ModelOptions(max_contacts=value)


def test_start_at_the_goal_needs_no_contact():
    from contactplan.pushing.checker import check_plan
    from contactplan.pushing.planner import PushingPlanner

    plan = PushingPlanner().plan(PushingProblem(standard_slider("box"), [0.05, 0, 0], [0.05, 0, 0]))
    assert not any(m.startswith("face_") for m in plan.modes)
    assert plan.cost == pytest.approx(plan.lower_bound, rel=1e-4)
    assert check_plan(plan.document) == []


def test_pose_moments_are_products_in_a_fixed_order():
    from contactplan.pushing.modes import POSE_MOMENT_PAIRS, pose_moments

    pose = [0.5, -2.0, 0.6, 0.8]
    moments = pose_moments(pose, None)
    assert len(POSE_MOMENT_PAIRS) == 10 and POSE_MOMENT_PAIRS[0] == (0, 0) and POSE_MOMENT_PAIRS[-1] == (3, 3)
    assert [float(m) for m in moments] == [pose[i] * pose[j] for i, j in POSE_MOMENT_PAIRS]


def test_pose_moments_raise_the_bound_and_still_certify_the_plan():
    """Passing the pose's second moments between modes is valid for every path and tighter."""
    from contactplan.pushing.checker import check_plan
    from contactplan.pushing.planner import PushingPlanner

    start, bounds = [0.1, -0.1, 2.5], {}
    for moments in (False, True):
        problem = PushingProblem(standard_slider("triangle"), start, [0, 0, 0], config=_config(max_contacts=2, pose_moments=moments))
        mg = build_tree(problem).graph
        face = next(name for name in mg.modes if name.startswith("face_"))
        assert {M.shape[0] for M, _ in mg.graph._ports[face].values()} == {16 if moments else 6}
        bounds[moments] = solve_relaxation(mg.graph, SOURCE, TARGET, SolverChoice()).lower_bound
    assert bounds[True] >= 1.02 * bounds[False]  # 37.23 -> 39.01 when written
    plan = PushingPlanner().plan(problem)
    assert check_plan(plan.document) == []
    assert plan.lower_bound >= bounds[True] * (1 - 1e-5)  # the planner's branches bound at least as high
    assert plan.lower_bound <= plan.cost * (1 + 1e-5) and plan.stats["restriction_cost"] <= plan.cost + 2e-6


def test_localized_contact_points_raise_the_bound_and_still_certify_the_plan():
    """The localizing matrices of the contact point are valid for every path and tighter."""
    from contactplan.pushing.checker import check_plan
    from contactplan.pushing.planner import PushingPlanner

    start, bounds = [0.1, -0.1, 2.5], {}
    for localize in ("none", "all"):
        problem = PushingProblem(standard_slider("triangle"), start, [0, 0, 0], config=_config(max_contacts=2, localize=localize))
        mg = build_tree(problem).graph
        face = next(name for name in mg.modes if name.startswith("face_"))
        blocks = mg.relaxations[face].num_psd_blocks
        bounds[localize] = solve_relaxation(mg.graph, SOURCE, TARGET, SolverChoice()).lower_bound
    assert blocks == 4  # two knot pairs, each block replaced by two localizing blocks
    assert bounds["all"] >= 1.02 * bounds["none"]  # 39.01 -> 40.22 when written
    problem = PushingProblem(problem.slider, problem.start, problem.goal, config=_config(max_contacts=2))
    plan = PushingPlanner().plan(problem)
    assert check_plan(plan.document) == []
    assert plan.lower_bound >= bounds["all"] * (1 - 1e-5)  # the planner's branches, localized lazily, bound at least as high
    assert plan.lower_bound <= plan.cost * (1 + 1e-5) and plan.stats["restriction_cost"] <= plan.cost + 2e-6


def test_branches_split_the_paths_of_the_tree_by_first_contact_and_bound_them():
    from contactplan.gcs import all_paths, solve_relaxations

    # The same programs in the tree and its branches (no localizing).
    problem = PushingProblem(standard_slider("triangle"), START, [0, 0, 0], config=_config(max_contacts=2, localize="none"))
    tree, built = build_tree(problem).graph, build(problem)
    branches = built.graph.branches
    paths = set(all_paths(tree.graph, SOURCE, TARGET))
    split = [set(all_paths(b.graph, SOURCE, TARGET)) for b in branches]
    assert len(branches) == 3 + 6 and sum(map(len, split)) == len(paths) and set().union(*split) == paths
    for branch, branch_paths in zip(branches, split):
        prefix, exact = branch.branch
        for p in branch_paths:
            faces = tuple(int(n.split("_")[1]) for n in p if n.startswith("face_"))
            assert faces == prefix if exact else faces[: len(prefix)] == prefix
    forest = built.graph
    some = next(iter(split[4]))
    assert forest.graph_of(some) is branches[4].graph and built.size.branches == 9
    assert forest.program(some[3]) is branches[4].graph.programs[some[3]]
    whole = solve_relaxation(tree.graph, SOURCE, TARGET, SolverChoice(), preprocessing=False).lower_bound
    solutions = solve_relaxations([b.graph for b in branches], SOURCE, TARGET, SolverChoice(), preprocessing=False)
    least = min(s.lower_bound for s in solutions if s is not None)  # None: no path of that branch reaches the goal
    best = min(restrict(tree.graph, p, SolverChoice()).cost for p in paths)
    assert whole * (1 - 1e-5) <= least <= best * (1 + 1e-5)


def test_the_contact_point_is_localized_lazily_where_the_tree_is_relaxed_in_branches():
    assert BuildOptions().localize == "lazily" and BuildOptions(branch_depth=0).localize == "none"
    assert BuildOptions(branch_depth=0, localize="all").localize == "all"
    problem = PushingProblem(standard_slider("triangle"), START, [0, 0, 0], config=_config(max_contacts=2))
    lazily = build(problem)
    face = next(name for name in lazily.graph.relaxations)
    assert not lazily.localized and lazily.localizer is not None and lazily.localizer.localized
    assert lazily.graph.relaxations[face].num_psd_blocks == 2
    localized = lazily.localizer.build(*lazily.localizer.sequences[0])
    assert localized.relaxations[face].num_psd_blocks == 4  # two knot pairs, two localizing blocks each
    every = build(problem, BuildOptions(localize="all"))
    assert every.localized and every.graph.relaxations[face].num_psd_blocks == 4
    never = build(problem, BuildOptions(localize="none"))
    assert not never.localized and never.localizer is None and never.graph.relaxations[face].num_psd_blocks == 2
    assert not build_tree(problem).localized

def test_a_branch_splits_into_the_whole_contact_sequences_it_holds():
    from contactplan.gcs import all_paths

    problem = PushingProblem(standard_slider("triangle"), START, [0, 0, 0], config=_config(max_contacts=3))
    builder = BranchBuilder(problem, BuildOptions(), False, 2)
    sequences = builder.sequences_of((0, 1), False)
    assert sequences == [((0, 1), True), ((0, 1, 0), False), ((0, 1, 2), False)]
    assert builder.sequences_of((0,), True) == [((0,), True)] and builder.sequences_of((0, 1, 2), False) == [((0, 1, 2), False)]
    parent = set(all_paths(builder.build((0, 1), False).graph, SOURCE, TARGET))
    parts = [set(all_paths(builder.build(*sequence).graph, SOURCE, TARGET)) for sequence in sequences]
    assert sum(map(len, parts)) == len(parent) and set().union(*parts) == parent


def test_heading_sectors_copy_the_joint_faces_and_bound_at_least_as_high():
    from contactplan.gcs import all_paths, solve_relaxations
    from contactplan.pushing.graph import plain_path

    problem = PushingProblem(standard_slider("triangle"), START, [0, 0, 0], config=_config(max_contacts=3))
    builder = BranchBuilder(problem, BuildOptions(), False, 2)
    plain, sectored = builder.build((0, 1, 2), False), builder.build((0, 1, 2), False, sectors=2)
    copies = sorted(name for name in sectored.graph.vertices if "~h" in name)
    assert copies == ["face_0_t0~h0", "face_0_t0~h1", "face_2_t0-1-2_last~h0", "face_2_t0-1-2_last~h1"]
    # Every plain path once per pair of arcs (first contact's last knot, last contact's first knot).
    plain_paths = Counter(all_paths(plain.graph, SOURCE, TARGET))
    mapped = Counter(plain_path(p) for p in all_paths(sectored.graph, SOURCE, TARGET))
    assert set(mapped) == set(plain_paths) and set(mapped.values()) == {4}
    # The joint arcs split the headings one push can reach from the start (first contact) or the
    # goal (last contact, two contacts after the start: every heading); the inner knot's arc is
    # what one step reaches from both the joint's arc and the fixed end.
    step = problem.config.model.max_step_rotation_rad
    for name, heading, knot in (("face_0_t0", START[2], 2), ("face_2_t0-1-2_last", 0.0, 0)):
        copies = sorted((sectored.modes[f"{name}~h{j}"].heading_arcs for j in range(2)), key=lambda arcs: arcs[0][1])
        joints = [arcs[0] for arcs in copies]
        assert [a[0] for a in joints] == [knot, knot] and all(a[2] == pytest.approx(step) for a in joints)
        assert [a[1] for a in joints] == pytest.approx([heading - step, heading + step])
        assert plain.modes[name].heading_arcs == () and joints[0][1] + joints[0][2] == pytest.approx(joints[1][1] - joints[1][2], abs=1e-12)
        for arcs in copies:  # both joint arcs end at the fixed end's heading: the inner knot is bound by its step limits
            assert [a[0] for a in arcs] == [knot]
    low, high = solve_relaxations([plain.graph, sectored.graph], SOURCE, TARGET, SolverChoice(), preprocessing=False)
    # Tighter than the plain relaxation (and than some plain restrictions), below every sectored one.
    best = min(restrict(sectored.graph, p, SolverChoice()).cost for p in all_paths(sectored.graph, SOURCE, TARGET))
    assert low.lower_bound * (1 + 1e-4) <= high.lower_bound <= best * (1 + 1e-5)


def test_joint_arcs_cut_the_sectors_to_the_headings_reachable_from_both_ends():
    from contactplan.pushing.graph import TreeBuilder

    # Two contacts, a half-turn and more: the joint lies within one push (2 steps) of the start
    # and of the goal, two pieces of the circle (one each way round).
    problem = PushingProblem(standard_slider("box"), [-0.15, 0.05, 2.9], [0, 0, 0], config=_config(max_contacts=2))
    step = problem.config.model.max_step_rotation_rad
    builder = TreeBuilder(problem, BuildOptions(), False)
    grid = np.linspace(-np.pi, np.pi, 3601)
    on_arc = lambda middle, half: np.cos(grid - middle) >= np.cos(half) - 1e-12  # noqa: E731
    reachable = on_arc(2.9, 2 * step) & on_arc(0.0, 2 * step)
    for sectors in (2, 3, 5):
        copies = builder.joint_arcs(1, 1, 2, sectors)
        uncut = [on_arc(2.9 - 2 * step + (2 * j + 1) * 2 * step / sectors, 2 * step / sectors) for j in range(sectors)]
        assert len(copies) == sectors
        covered = np.zeros_like(grid, dtype=bool)
        for arcs in copies:
            (knot, middle, half), inner = arcs
            joint = on_arc(middle, half)
            assert knot == 2 and any(not np.any(joint & ~u) for u in uncut) and np.any(joint & reachable)
            assert inner[0] == 1 and inner[2] < step  # the inner knot is bound tighter than one step from the start
            covered |= joint
        assert np.all(covered[reachable]) and covered.mean() < 0.6 * np.mean(on_arc(2.9, 2 * step))
    assert builder.joint_arcs(1, 1, 2, 1) == [()]
    far = PushingProblem(standard_slider("box"), [-0.15, 0.05, 2.9], [0, 0, 0], config=PushingConfig(model=ModelOptions(max_contacts=2, max_step_rotation_rad=0.5)))
    assert TreeBuilder(far, BuildOptions(), False).joint_arcs(1, 1, 2, 2) == []  # 2.9 rad in 4 steps of 0.5: no plan


def test_a_heading_arc_needs_a_free_knot():
    from dataclasses import replace

    from pydrake.solvers import MathematicalProgram

    from contactplan.errors import InputError
    from contactplan.pushing.graph import face_modes

    problem = PushingProblem(standard_slider("box"), START, [0, 0, 0])
    fixed = replace(face_modes(problem)[0], first_pose=(0.0, 0.0, 1.0, 0.0), heading_arcs=((0, 0.0, 0.5),))
    with pytest.raises(InputError, match="needs a free pose at knot 0"):
        fixed.add_to(MathematicalProgram())
    prog = MathematicalProgram()
    replace(fixed, heading_arcs=((2, 0.7, 0.5),)).add_to(prog)  # the last knot is free: one more linear row
    assert len(prog.linear_constraints()) == len(_rows(replace(fixed, heading_arcs=()))) + 1
    arc = next(b for b in prog.linear_constraints() if {v.get_name() for v in b.variables()} == {"face_0_cs2(0)", "face_0_cs2(1)"})
    A, scale = arc.evaluator().GetDenseA(), np.cos(0.7) / arc.evaluator().GetDenseA()[0, 0]
    bound = scale * (arc.evaluator().lower_bound() if scale > 0 else arc.evaluator().upper_bound())  # cos θ_mid c + sin θ_mid s ≥ cos h
    assert np.allclose(scale * A, [[np.cos(0.7), np.sin(0.7)]]) and bound == pytest.approx([np.cos(0.5)])


def _rows(mode):
    from pydrake.solvers import MathematicalProgram

    prog = MathematicalProgram()
    mode.add_to(prog)
    return prog.linear_constraints()
