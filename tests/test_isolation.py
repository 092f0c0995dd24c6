"""The planner in a child process: a solver that kills its process becomes a retry or an error."""

from __future__ import annotations

import os

import pytest

from contactplan.errors import InfeasibleProblemError, SolverError
from contactplan.pushing.geometry import standard_slider
from contactplan.isolation import plan_in_child
from contactplan.pushing.problem import PushingProblem

from handmade_plans import knot, plan_document, push_knots

DOCUMENT = plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.3, 0.0)), *push_knots(0.0, 0.0, 0.3, steps=2, t0=2.0)])


def _problem() -> PushingProblem:
    return PushingProblem(standard_slider("box"), [-0.1, 0.05, 0.3], [0.0, 0.0, 0.0])


# Stand-ins for the planner; module-level so that the child process can unpickle them.
def abort_unless_refined(problem):
    if dict(problem.config.solver.extra_options).get("iterative_refinement_enable") != 1:
        os._exit(134)  # what Clarabel's panic does to the process
    return DOCUMENT


def always_abort(problem):
    os._exit(134)


def infeasible(problem):
    raise InfeasibleProblemError("the goal cannot be reached", status="InfeasibleConstraints")


def buggy(problem):
    raise KeyError("no such vertex")


def chatty(problem):
    print("a banner on stdout")
    os.write(1, b"a native write to file descriptor 1\n")
    return DOCUMENT


def test_a_planner_process_that_dies_is_run_again_with_iterative_refinement():
    assert plan_in_child(_problem(), abort_unless_refined).document == DOCUMENT


def test_a_planner_process_that_always_dies_is_a_solver_error():
    with pytest.raises(SolverError, match="aborted 2 time") as caught:
        plan_in_child(_problem(), always_abort)
    assert caught.value.status == "solver_crashed"


def test_planner_errors_reach_the_caller_with_their_type():
    with pytest.raises(InfeasibleProblemError, match="cannot be reached") as caught:
        plan_in_child(_problem(), infeasible)
    assert caught.value.status == "InfeasibleConstraints"


def test_a_bug_in_the_child_is_raised_with_its_trace():
    with pytest.raises(RuntimeError, match="KeyError: 'no such vertex'"):
        plan_in_child(_problem(), buggy)


def test_what_the_child_prints_does_not_corrupt_its_result(capfd):
    assert plan_in_child(_problem(), chatty).document == DOCUMENT
    err = capfd.readouterr().err
    assert "a banner on stdout" in err and "a native write to file descriptor 1" in err


def test_the_child_plans_after_the_caller_has_solved_in_parallel():
    """libgomp is not fork-safe: a child forked from a process that ran Drake's
    SolveInParallel hung in its own first parallel solve."""
    from pydrake.solvers import MathematicalProgram, SolveInParallel

    programs = []
    for _ in range(4):
        prog = MathematicalProgram()
        x = prog.NewContinuousVariables(2)
        prog.AddQuadraticCost((x[0] - 1) ** 2 + x[1] ** 2)
        programs.append(prog)
    assert all(r.is_success() for r in SolveInParallel(programs))
    plan = plan_in_child(PushingProblem(standard_slider("box"), [-0.1, 0.03, 0.2], [0.0, 0.0, 0.0]))
    assert plan.cost * (1 + 1e-5) >= plan.lower_bound > 0  # localized, the bound can be exact
