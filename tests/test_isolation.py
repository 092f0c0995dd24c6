"""The planner in a child process: a solver that kills its process becomes an error (not a
rerun), the child's log and output reach the caller, and stopped children stay stopped."""

from __future__ import annotations

import logging
import os
import sys

import pytest

from contactplan.errors import InfeasibleProblemError, SolverError
from contactplan.pushing.geometry import standard_slider
from contactplan.isolation import ChildBug, Stopped, allow_children, plan_in_child, run_planner, stop_children
from contactplan.pushing.problem import PushingProblem

from handmade_plans import knot, plan_document, push_knots

DOCUMENT = plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.3, 0.0)), *push_knots(0.0, 0.0, 0.3, steps=2, t0=2.0)])


def _problem() -> PushingProblem:
    return PushingProblem(standard_slider("box"), [-0.1, 0.05, 0.3], [0.0, 0.0, 0.0])


# Stand-ins for the planner; module-level so that the child process can unpickle them.
def abort_counting(problem, runs):
    with open(runs, "a") as handle:
        handle.write("run\n")
    sys.stderr.write("thread '<unnamed>' panicked at psdtrianglecone.rs: Eigval error\n")
    sys.stderr.flush()
    os.abort()  # what Clarabel's panic does to the process


def infeasible(problem):
    raise InfeasibleProblemError("the goal cannot be reached", status="InfeasibleConstraints")


def buggy(problem):
    raise KeyError("no such vertex")


def logging_stand_in(problem):
    log = logging.getLogger("contactplan.pushing.planner")
    log.info("[1/3] a stage")
    log.debug("not forwarded at INFO")
    log.warning("a warning %d", 7)
    return DOCUMENT


def chatty(problem):
    print("a banner on stdout")
    os.write(1, b"a native write to file descriptor 1\n")
    return DOCUMENT


def test_a_planner_process_that_dies_is_a_solver_error_and_is_not_run_again(tmp_path):
    runs = tmp_path / "runs"
    with pytest.raises(SolverError, match=r"process was killed by SIGABRT, most likely in the conic solver \(clarabel; "
                       r".*its last output: thread '<unnamed>' panicked at psdtrianglecone.rs: Eigval error") as caught:
        run_planner(_problem(), abort_counting, str(runs))
    assert caught.value.status == "solver_crashed"
    assert runs.read_text() == "run\n"  # refinement is on by default: a second run would die the same way


def test_the_child_reports_its_peak_memory():
    run = run_planner(_problem(), chatty)
    assert run.value == DOCUMENT and 20 < run.peak_memory_mb < 4000 and run.wall_time_s > 0


def test_planner_errors_reach_the_caller_with_their_type():
    with pytest.raises(InfeasibleProblemError, match="cannot be reached") as caught:
        plan_in_child(_problem(), infeasible)
    assert caught.value.status == "InfeasibleConstraints"


def test_a_bug_in_the_child_is_raised_with_its_trace():
    with pytest.raises(ChildBug, match="KeyError: 'no such vertex'") as caught:
        plan_in_child(_problem(), buggy)
    assert "Traceback (most recent call last)" in caught.value.trace and len(str(caught.value).splitlines()) == 1


def test_the_childs_log_records_reach_the_callers_loggers(caplog):
    caplog.set_level(logging.INFO, logger="contactplan")
    assert plan_in_child(_problem(), logging_stand_in).document == DOCUMENT
    records = [r for r in caplog.records if r.name == "contactplan.pushing.planner"]
    assert [(r.levelname, r.getMessage()) for r in records] == [("INFO", "[1/3] a stage"), ("WARNING", "a warning 7")]
    assert records[0].process != os.getpid()


def test_no_child_starts_once_children_are_stopped():
    stop_children()
    try:
        with pytest.raises(Stopped):
            run_planner(_problem(), chatty)
    finally:
        allow_children()


def test_what_the_child_prints_does_not_corrupt_its_result(caplog):
    caplog.set_level(logging.INFO, logger="contactplan.child_output")
    assert plan_in_child(_problem(), chatty).document == DOCUMENT
    printed = [r.getMessage() for r in caplog.records if r.name == "contactplan.child_output"]
    assert "a banner on stdout" in printed and "a native write to file descriptor 1" in printed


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
