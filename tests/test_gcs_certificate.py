"""The conic GCS relaxation: Drake's bound reproduced, a dual bound that holds at any
accuracy, infeasibility only where certified, seeded path sampling."""

import numpy as np
import pytest

from contactplan.gcs import BoundKind, solve_relaxation
from contactplan.gcs.certificate import dual_bound, infeasibility_floor
from contactplan.gcs.conic import solve
from contactplan.gcs.relaxation import assemble
from contactplan.gcs.sampling import sample_flow_paths
from contactplan.relax import SolverChoice
from contactplan.relax.solvers import SolveStatus
from test_gcs import two_routes, unreachable

OPTIMUM = 7.5  # two_routes: through B1, B2 (see tests/test_gcs.py)


@pytest.mark.parametrize("on_out_edges", [False, True])
def test_the_conic_relaxation_equals_drakes(on_out_edges):
    g = two_routes(on_out_edges)
    drake = solve_relaxation(g, "s", "t", SolverChoice(tolerance=1e-9), preprocessing=False, method="drake")
    ours = solve_relaxation(g, "s", "t", SolverChoice(tolerance=1e-9), preprocessing=False)
    assert ours.bound_kind is BoundKind.DUAL and drake.bound_kind is BoundKind.PRIMAL
    assert ours.primal_objective == pytest.approx(drake.lower_bound, rel=1e-6)
    assert ours.lower_bound <= ours.dual_objective + 1e-12 and ours.correction >= 0
    assert ours.lower_bound == pytest.approx(drake.lower_bound, rel=1e-6)


def test_the_conic_relaxation_equals_drakes_on_a_pushing_branch():
    from contactplan.pushing.build import build
    from contactplan.pushing.config import BuildOptions
    from contactplan.pushing.geometry import standard_slider
    from contactplan.pushing.graph import SOURCE, TARGET
    from contactplan.pushing.problem import PushingProblem

    problem = PushingProblem(standard_slider("triangle"), [-0.1, 0.05, 0.5], [0, 0, 0])
    compared = 0
    for branch in build(problem, BuildOptions(localize="none")).graph.branches[3:6]:
        try:
            drake = solve_relaxation(branch.graph, SOURCE, TARGET, SolverChoice(tolerance=1e-8), preprocessing=False, method="drake")
        except Exception:  # noqa: BLE001 -- infeasible in Drake: compared below by the infeasibility test
            continue
        ours = solve_relaxation(branch.graph, SOURCE, TARGET, SolverChoice(tolerance=1e-8), preprocessing=False)
        assert ours.primal_objective == pytest.approx(drake.lower_bound, rel=1e-5)
        assert drake.lower_bound * (1 - 1e-4) <= ours.lower_bound <= drake.lower_bound * (1 + 1e-5)
        compared += 1
    assert compared >= 1


@pytest.mark.parametrize("max_iter", [2, 4, 6])
def test_an_iterate_stopped_early_still_bounds_the_optimum_from_below(max_iter):
    relaxation = assemble(two_routes(), "s", "t")
    solution = solve(relaxation.program, 1e-8, max_iter=max_iter)
    assert solution.status is SolveStatus.INACCURATE and solution.solver_status == "MaxIterations"
    certificate = dual_bound(relaxation, solution.z)
    assert certificate.bound <= OPTIMUM + 1e-9
    assert certificate.bound <= certificate.dual_objective + 1e-12


@pytest.mark.parametrize("tolerance", [1e-1, 1e-2, 1e-3])
def test_a_loose_solve_bounds_from_below_and_tightens_with_the_tolerance(tolerance):
    relaxation = assemble(two_routes(), "s", "t")
    loose = dual_bound(relaxation, solve(relaxation.program, tolerance, feasibility=tolerance).z)
    tight = dual_bound(relaxation, solve(relaxation.program, 1e-9).z)
    assert loose.bound <= OPTIMUM + 1e-12
    assert tight.bound == pytest.approx(OPTIMUM, rel=1e-6) and tight.bound <= OPTIMUM


def test_any_dual_vector_gives_a_valid_bound():
    # (★) holds for every z: random duals, projected onto the dual cone, never exceed the optimum.
    relaxation = assemble(two_routes(), "s", "t")
    rng = np.random.default_rng(3)
    for _ in range(20):
        z = rng.normal(size=relaxation.program.shape[0])
        assert dual_bound(relaxation, z).bound <= OPTIMUM


def test_infeasibility_is_reported_only_when_certified():
    relaxation = assemble(unreachable(), "s", "t")
    solution = solve(relaxation.program, 1e-8)
    assert solution.status is SolveStatus.INFEASIBLE
    assert infeasibility_floor(relaxation, solution.z) == np.inf
    # A dual vector that is no certificate (random, or zero) proves nothing.
    assert infeasibility_floor(relaxation, np.zeros(relaxation.program.shape[0])) == 0.0
    feasible = assemble(two_routes(), "s", "t")
    z = np.random.default_rng(0).normal(size=feasible.program.shape[0])
    assert infeasibility_floor(feasible, z) < 1.0  # no feasible graph is ever "proved" infeasible


def test_a_claim_of_infeasibility_without_a_certificate_is_not_trusted(monkeypatch):
    import contactplan.gcs.shortest_path as sp
    from contactplan.errors import SolverError

    real = sp.solve

    def lying(program, tolerance, max_iter=200, settings=None, feasibility=None, stop=None):
        out = real(program, tolerance, max_iter, settings, feasibility, stop=stop)
        return type(out)(out.x, out.s, np.zeros_like(out.z), SolveStatus.INFEASIBLE, "PrimalInfeasible", np.nan, np.nan, 1, 0.0)

    monkeypatch.setattr(sp, "solve", lying)
    with pytest.raises(SolverError, match="does not prove it"):
        sp.solve_relaxation(two_routes(), "s", "t", SolverChoice())


def test_sampled_paths_are_source_target_paths_and_fixed_by_the_seed():
    flows = {("s", "a"): 0.5, ("s", "b"): 0.5, ("a", "t"): 0.25, ("a", "c"): 0.25, ("c", "t"): 0.25, ("b", "t"): 0.5, ("b", "d"): 0.0, ("d", "t"): 0.0}
    paths = sample_flow_paths(flows, "s", "t", 5, seed=1)
    assert set(paths) == {("s", "a", "t"), ("s", "a", "c", "t"), ("s", "b", "t")}
    assert paths[0] == ("s", "b", "t")  # flow product 0.25, the likeliest
    for p in paths:
        assert p[0] == "s" and p[-1] == "t" and all(e in flows and flows[e] > 0 for e in zip(p, p[1:]))
    assert sample_flow_paths(flows, "s", "t", 2, seed=7) == sample_flow_paths(flows, "s", "t", 2, seed=7)
    assert sample_flow_paths(flows, "s", "t", 0) == []


def test_relaxed_solution_states_what_it_certifies():
    relaxed = solve_relaxation(two_routes(), "s", "t", SolverChoice())
    assert relaxed.status is SolveStatus.OPTIMAL and relaxed.solver == "clarabel"
    assert relaxed.lower_bound <= OPTIMUM <= relaxed.primal_objective + 1e-6
    assert relaxed.dual_objective - relaxed.lower_bound == pytest.approx(relaxed.correction)
    assert set(relaxed.flows) == set(two_routes().edges)


@pytest.mark.parametrize("max_iter, retried", [(200, False), (3, True)])
def test_an_inexact_stop_is_solved_again_only_while_its_bound_is_loose(monkeypatch, max_iter, retried):
    # The first solve stops inexact (reported AlmostSolved): converged iterates certify a bound
    # within RETRY_LOOSENESS of the primal objective and are kept; an iterate stopped after 3
    # iterations certifies a loose one and is solved again with the other settings.
    import contactplan.gcs.shortest_path as sp

    real, calls = sp.solve, []

    def first_inexact(program, tolerance, max_iter_=200, settings=None, feasibility=None, stop=None):
        calls.append(settings)
        out = real(program, tolerance, max_iter if len(calls) == 1 else max_iter_, settings, feasibility, stop=stop)
        if len(calls) == 1:
            return type(out)(out.x, out.s, out.z, SolveStatus.INACCURATE, "AlmostSolved", out.primal_objective, out.dual_objective, out.iterations, 0.0)
        return out

    monkeypatch.setattr(sp, "solve", first_inexact)
    relaxed = sp.solve_relaxation(two_routes(), "s", "t", SolverChoice(tolerance=1e-9))
    assert (len(calls) > 1) is retried
    assert relaxed.lower_bound <= OPTIMUM + 1e-9
    if retried:
        assert relaxed.lower_bound == pytest.approx(OPTIMUM, rel=1e-6)


def test_a_retry_that_would_repeat_the_solvers_own_settings_is_skipped(monkeypatch):
    # A solver choice that already sets the "more static regularization" retry's value: after a
    # numerical failure the next solve changes a setting instead of solving the same way again.
    import contactplan.gcs.shortest_path as sp

    real, seen = sp.solve, []

    def first_fails(program, tolerance, max_iter=200, settings=None, feasibility=None, stop=None):
        seen.append(dict(settings))
        out = real(program, tolerance, max_iter, settings, feasibility, stop=stop)
        if len(seen) == 1:
            return type(out)(out.x, out.s, out.z, SolveStatus.NUMERICAL_ERROR, "NumericalError", np.nan, np.nan, 1, 0.0)
        return out

    monkeypatch.setattr(sp, "solve", first_fails)
    choice = SolverChoice(extra_options=(("static_regularization_constant", 1e-7),))
    relaxed = sp.solve_relaxation(two_routes(), "s", "t", choice)
    assert len(seen) == 2 and seen[0] != seen[1] and seen[1]["max_step_fraction"] == 0.95
    assert relaxed.attempts == 2 and relaxed.lower_bound == pytest.approx(OPTIMUM, rel=1e-6)
    assert [label for label, _ in sp.retries_for(sp._wheel_settings(SolverChoice()))] == [label for label, _ in sp._RETRIES]


def test_a_relaxation_the_wheel_cannot_solve_is_solved_through_drake_with_a_primal_bound(monkeypatch):
    import contactplan.gcs.shortest_path as sp

    def failing(program, tolerance, max_iter=200, settings=None, feasibility=None, stop=None):
        n, m = program.A.shape[1], program.A.shape[0]
        nan = float("nan")
        return sp.ConicSolution(np.full(n, nan), np.full(m, nan), np.full(m, nan), SolveStatus.NUMERICAL_ERROR, "NumericalError", nan, nan, 0, 0.0)

    monkeypatch.setattr(sp, "solve", failing)
    relaxed = sp.solve_relaxation(two_routes(), "s", "t", SolverChoice(tolerance=1e-8))
    assert relaxed.bound_kind is BoundKind.PRIMAL
    assert relaxed.lower_bound == pytest.approx(OPTIMUM, rel=1e-6)
