"""The GCS layer on a small graph with a known shortest path."""

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram

from contactplan.gcs import ConvexGraph, VertexProgram, restrict, solve_relaxation
from contactplan.gcs.shortest_path import sample_paths
from contactplan.relax import SolverChoice


def segment(fixed_cost: float) -> VertexProgram:
    """A 1-D move from x_in to x_out, x ∈ [−10, 10], cost (x_out − x_in)² + fixed_cost."""
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2, "x")
    prog.AddBoundingBoxConstraint(-10, 10, x)
    prog.AddQuadraticCost((x[1] - x[0]) ** 2, is_convex=True)
    prog.AddLinearCost(fixed_cost)
    return VertexProgram(prog, {"first": np.array([x[0]]), "last": np.array([x[1]])})


def two_routes(on_out_edges: bool = False) -> ConvexGraph:
    """Source 0 -> target 3. Through A: one move of 3, cost 9 + 1 = 10.
    Through B1, B2: two moves of 1.5, cost 2·(2.25 + 1.5) = 7.5 (optimal)."""
    g = ConvexGraph()
    g.add_point("s", [0.0])
    g.add_point("t", [3.0])
    for name, c in (("A", 1.0), ("B1", 1.5), ("B2", 1.5)):
        g.add_vertex(name, segment(c), on_out_edges=on_out_edges)
    for u, v in (("s", "A"), ("A", "t"), ("s", "B1"), ("B1", "B2"), ("B2", "t")):
        g.add_edge(u, v, port_u="state" if u == "s" else "last", port_v="state" if v == "t" else "first")
    return g


def test_known_shortest_path():
    g = two_routes()
    relaxed = solve_relaxation(g, "s", "t", SolverChoice())
    assert relaxed.lower_bound <= 7.5 + 1e-5
    paths = sample_paths(g, "s", "t", relaxed, 3)
    assert paths[0] == ("s", "B1", "B2", "t")
    best = restrict(g, paths[0], SolverChoice())
    assert best.cost == pytest.approx(7.5, abs=1e-5)
    assert best.values["B1"] == pytest.approx([0.0, 1.5], abs=1e-4)
    other = restrict(g, ("s", "A", "t"), SolverChoice())
    assert other.cost == pytest.approx(10.0, abs=1e-5)


def unreachable() -> ConvexGraph:
    """Source 0 -> A -> target 30, outside A's set [−10, 10]: no path."""
    g = ConvexGraph()
    g.add_point("s", [0.0])
    g.add_point("t", [30.0])
    g.add_vertex("A", segment(1.0))
    g.add_edge("s", "A", port_u="state")
    g.add_edge("A", "t", port_v="state")
    return g


def test_restrictions_solved_together_match_drakes_one_by_one():
    from contactplan.gcs import restrict_all

    graphs = [two_routes(), two_routes(on_out_edges=True), unreachable()]
    jobs = [(g, p) for g in graphs[:2] for p in (("s", "B1", "B2", "t"), ("s", "A", "t"))] + [(graphs[2], ("s", "A", "t"))]
    together = restrict_all(jobs, SolverChoice(), threads=2)
    assert [c.cost for c in together[:4]] == pytest.approx([7.5, 10.0, 7.5, 10.0], abs=1e-5)
    assert together[4].cost == np.inf and together[4].status == "infeasible"
    for (graph, path), candidate in zip(jobs[:4], together):
        alone = restrict(graph, path, SolverChoice())
        assert candidate.vertices == path and candidate.cost == pytest.approx(alone.cost, abs=1e-6)
        for name in path:
            assert candidate.values[name] == pytest.approx(alone.values[name], abs=1e-4)
    assert restrict_all([], SolverChoice()) == []


def test_unreachable_target_is_reported():
    from contactplan.errors import InfeasibleProblemError

    with pytest.raises(InfeasibleProblemError, match="infeasible"):
        solve_relaxation(unreachable(), "s", "t", SolverChoice())


def test_relaxations_of_several_graphs_in_threads_mark_the_infeasible_ones():
    from contactplan.gcs import solve_relaxations

    solutions = solve_relaxations([two_routes(), unreachable(), two_routes(on_out_edges=True)], "s", "t", SolverChoice(), threads=2, preprocessing=False)
    assert solutions[1] is None
    assert solutions[0].lower_bound <= 7.5 + 1e-5
    assert solutions[2].lower_bound == pytest.approx(7.5, rel=1e-4) and solutions[2].lower_bound <= 7.5


def test_a_cutoff_stops_the_relaxation_once_its_certified_bound_passes_it():
    from contactplan.gcs import solve_relaxations
    from contactplan.gcs.shortest_path import BoundKind
    from contactplan.relax.solvers import SolveStatus

    full = solve_relaxation(two_routes(), "s", "t", SolverChoice())
    assert full.status is SolveStatus.OPTIMAL
    for cutoff in (5.0, 7.4):
        stopped = solve_relaxation(two_routes(), "s", "t", SolverChoice(), cutoff=cutoff)
        assert stopped.status is SolveStatus.CUTOFF and stopped.bound_kind is BoundKind.DUAL
        assert cutoff <= stopped.lower_bound <= full.lower_bound + 1e-9
        assert stopped.result.iterations < full.result.iterations
    above = solve_relaxation(two_routes(), "s", "t", SolverChoice(), cutoff=8.0)  # the optimum lies below: solved to the end
    assert above.status is SolveStatus.OPTIMAL and above.lower_bound == pytest.approx(full.lower_bound, rel=1e-9)
    # an infeasible graph's forming certificate passes any cutoff: a bound at least the cutoff, not a solution
    infeasible, feasible = solve_relaxations([unreachable(), two_routes()], "s", "t", SolverChoice(), cutoff=5.0)
    assert infeasible.status is SolveStatus.CUTOFF and infeasible.lower_bound >= 5.0 and feasible.lower_bound <= 7.5


def test_a_stop_at_the_cutoff_that_certifies_less_is_solved_again(monkeypatch):
    import contactplan.gcs.shortest_path as shortest_path
    from contactplan.relax.solvers import SolveStatus

    full = solve_relaxation(two_routes(), "s", "t", SolverChoice())
    monkeypatch.setattr(shortest_path, "_stop_above", lambda cutoff: lambda info: info.iterations >= 1)  # far too early
    again = solve_relaxation(two_routes(), "s", "t", SolverChoice(), cutoff=7.0)
    assert again.status is SolveStatus.OPTIMAL and again.attempts == 2
    assert again.lower_bound == pytest.approx(full.lower_bound, rel=1e-9)


def test_programs_on_outgoing_edges_keep_the_optimum():
    # Same graph, every vertex program imposed on its outgoing edge only: the paths
    # cost the same and the relaxation still bounds them from below.
    g = two_routes(on_out_edges=True)
    relaxed = solve_relaxation(g, "s", "t", SolverChoice(), preprocessing=False)
    assert relaxed.lower_bound == pytest.approx(7.5, rel=1e-4) and relaxed.lower_bound <= 7.5
    assert restrict(g, ("s", "B1", "B2", "t"), SolverChoice()).cost == pytest.approx(7.5, abs=1e-5)
    assert restrict(g, ("s", "A", "t"), SolverChoice()).cost == pytest.approx(10.0, abs=1e-5)


@pytest.mark.parametrize("on_out_edges", [False, True])
def test_vertices_sharing_one_program_get_their_own_variables(on_out_edges):
    # B1 and B2 place the same program object: the graph parses it once, but each vertex
    # moves on its own (0 -> 1.5 -> 3), as with two separate programs.
    g = ConvexGraph()
    g.add_point("s", [0.0])
    g.add_point("t", [3.0])
    shared = segment(1.5)
    g.add_vertex("A", segment(1.0), on_out_edges=on_out_edges)
    for name in ("B1", "B2"):
        g.add_vertex(name, shared, on_out_edges=on_out_edges)
    for u, v in (("s", "A"), ("A", "t"), ("s", "B1"), ("B1", "B2"), ("B2", "t")):
        g.add_edge(u, v, port_u="state" if u == "s" else "last", port_v="state" if v == "t" else "first")
    assert solve_relaxation(g, "s", "t", SolverChoice(), preprocessing=False).lower_bound == pytest.approx(7.5, rel=1e-4)
    best = restrict(g, ("s", "B1", "B2", "t"), SolverChoice())
    assert best.cost == pytest.approx(7.5, abs=1e-5)
    assert best.values["B1"] == pytest.approx([0.0, 1.5], abs=1e-4)
    assert best.values["B2"] == pytest.approx([1.5, 3.0], abs=1e-4)


def test_ports_with_different_fixed_parts_are_rejected():
    from contactplan.errors import InputError

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1, "x")
    prog.AddBoundingBoxConstraint(-1, 1, x)
    g = ConvexGraph()
    g.add_vertex("A", VertexProgram(prog, {"last": np.array([x[0], 1.0])}))
    g.add_vertex("B", VertexProgram(prog, {"first": np.array([x[0], 2.0])}))
    with pytest.raises(InputError, match="fixed parts"):
        g.add_edge("A", "B")


def test_forbidden_vertex_moves_the_flow_until_allowed_again():
    g = two_routes()
    g.forbid_entering("B2")
    relaxed = solve_relaxation(g, "s", "t", SolverChoice())
    assert relaxed.lower_bound == pytest.approx(10.0, rel=1e-4) and relaxed.lower_bound <= 10.0
    assert sample_paths(g, "s", "t", relaxed, 3) == [("s", "A", "t")]
    g.allow_all()
    assert solve_relaxation(g, "s", "t", SolverChoice()).lower_bound <= 7.5 + 1e-5


def test_drakes_graph_is_built_on_first_use_with_the_edges_forbidden_before():
    g = two_routes()
    g.forbid_entering("B2")
    assert solve_relaxation(g, "s", "t", SolverChoice()).lower_bound == pytest.approx(10.0, rel=1e-4)
    assert g._drake is None  # Clarabel relaxes the graph's own conic program
    scs = SolverChoice("scs", 1e-7)
    assert solve_relaxation(g, "s", "t", scs).lower_bound == pytest.approx(10.0, rel=1e-3)
    mirror = g.drake()
    assert set(mirror.edges) == set(g.edges) and set(mirror.vertices) == set(g.vertices)
    g.allow_all()
    assert solve_relaxation(g, "s", "t", scs).lower_bound == pytest.approx(7.5, rel=1e-3)
    g.add_vertex("C", segment(0.0))  # a straight route of cost 9, added once the mirror exists
    g.add_edge("s", "C", port_u="state")
    g.add_edge("C", "t", port_v="state")
    assert g.drake() is mirror and ("C", "t") in mirror.edges
    g.forbid_entering("t")
    assert not mirror.gcs.SolveShortestPath(mirror.vertices["s"], mirror.vertices["t"]).is_success()


def test_paths_are_enumerated_and_cycles_rejected():
    from contactplan.errors import InputError
    from contactplan.gcs import all_paths, count_paths

    g = two_routes()
    assert count_paths(g, "s", "t") == 2
    assert sorted(all_paths(g, "s", "t")) == [("s", "A", "t"), ("s", "B1", "B2", "t")]
    g.add_edge("B2", "B1")
    with pytest.raises(InputError, match="cycle"):
        all_paths(g, "s", "t")


def test_path_bound_is_the_cheapest_restriction_and_reuses_known_costs():
    from contactplan.gcs import path_bound

    g = two_routes()
    bound = path_bound(g, "s", "t", SolverChoice())
    assert bound.lower_bound == pytest.approx(7.5, abs=1e-5)
    assert bound.best_path == ("s", "B1", "B2", "t")
    assert (bound.paths, bound.solved, bound.infeasible, bound.failed) == (2, 2, 0, 0)
    # A known cost is taken as given: here a (false) cheaper one wins and is not re-solved.
    again = path_bound(g, "s", "t", SolverChoice(), known={("s", "A", "t"): 5.0})
    assert again.solved == 1 and again.lower_bound == 5.0 and again.best_path == ("s", "A", "t")


def test_path_bound_falls_back_where_a_restriction_fails(monkeypatch):
    import contactplan.gcs.shortest_path as sp

    g = two_routes()
    real = sp.restrict_all

    seen = []

    def failing(jobs, choice, threads=2):
        seen.append(dict(choice.extra_options).get("iterative_refinement_enable"))
        return [
            sp.PathCandidate(path, float("inf"), {}, "SolverSpecificError", 0.0) if path == ("s", "B1", "B2", "t") else real([(graph, path)], choice, threads)[0]
            for graph, path in jobs
        ]

    monkeypatch.setattr(sp, "restrict_all", failing)
    # The failed path is not certified by its (unknown) restriction: the fallback bounds it.
    bound = sp.path_bound(g, "s", "t", SolverChoice(), fallback=6.0)
    assert bound.failed == 1 and bound.lower_bound == 6.0
    assert sp.path_bound(g, "s", "t", SolverChoice()).lower_bound == -np.inf
    assert seen and all(flag == 1 for flag in seen)  # Clarabel refines: fewer aborts over many solves


@pytest.mark.parametrize("method", ["clarabel-wheel", "scs"])
def test_restriction_solved_without_drakes_clarabel_matches_it(method):
    from contactplan.gcs.restriction import solve_restriction

    for g, path in ((g, p) for g in (two_routes(), two_routes(on_out_edges=True)) for p in (("s", "B1", "B2", "t"), ("s", "A", "t"))):
        drake = restrict(g, path, SolverChoice())
        other = solve_restriction(g, path, SolverChoice(), methods=(method,))
        assert other.method == method and other.status == "optimal"
        assert other.cost == pytest.approx(drake.cost, abs=1e-4)
        for name in path:
            assert other.values[name] == pytest.approx(drake.values[name], abs=1e-3)
    # Infeasible: proved (interval propagation or the wheel's certificate), not dropped as a failure.
    assert solve_restriction(unreachable(), ("s", "A", "t"), SolverChoice(), methods=(method,)).status.infeasible


def test_restriction_failing_in_drake_is_solved_through_the_wheel(monkeypatch):
    import contactplan.gcs.shortest_path as sp

    real = sp.solve_with_retries
    # Drake's Clarabel stopped after one iteration under every setting: an iteration limit, no answer.
    monkeypatch.setattr(sp, "solve_with_retries", lambda choice, solve, pre=True: real(choice.with_option("max_iter", 1), solve, pre))
    candidate = restrict(two_routes(), ("s", "B1", "B2", "t"), SolverChoice())
    assert candidate.method == "clarabel-wheel" and candidate.cost == pytest.approx(7.5, abs=1e-5)
    assert candidate.values["B1"] == pytest.approx([0.0, 1.5], abs=1e-3)


def test_restriction_failing_everywhere_keeps_its_failure_and_warns(monkeypatch, caplog):
    import contactplan.gcs.restriction as rs
    import contactplan.gcs.shortest_path as sp
    from contactplan.relax.solvers import SolveStatus

    real = sp.solve_with_retries
    monkeypatch.setattr(sp, "solve_with_retries", lambda choice, solve, pre=True: real(choice.with_option("max_iter", 1), solve, pre))
    failed = lambda prog, xs, choice: rs.RestrictionSolve(np.inf, {}, SolveStatus.NUMERICAL_ERROR, "stub")  # noqa: E731
    monkeypatch.setattr(rs, "METHODS", {"clarabel-wheel": failed, "scs": failed})
    with caplog.at_level("WARNING"):
        candidate = restrict(two_routes(), ("s", "B1", "B2", "t"), SolverChoice())
    assert candidate.cost == np.inf and candidate.status is SolveStatus.NUMERICAL_ERROR
    assert sp.certified_cost(candidate.cost, candidate.status) is None  # nothing certified about the path
    assert any("failed numerically" in r.message for r in caplog.records)
