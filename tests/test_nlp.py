"""The NLP helper below both planners (contactplan.relax.nlp): known optima, statuses, fallback."""

import math

import numpy as np
import pytest

from contactplan.errors import InputError
from contactplan.relax.nlp import NlpOptions, NlpStatus, available, parallel_threads, solve, solve_in_order, solve_many


def _circle(infeasible: bool = False):
    """min x + y s.t. x² + y² = 1: optimum −√2 at x = y = −1/√2 (with x + y ≥ 3: infeasible)."""
    from pydrake.solvers import MathematicalProgram

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2, "x")
    prog.AddConstraint(x[0] ** 2 + x[1] ** 2 == 1.0)
    prog.AddLinearCost(x[0] + x[1])
    if infeasible:
        prog.AddLinearConstraint(x[0] + x[1] >= 3.0)
    return prog


TIGHT = NlpOptions(snopt_feasibility_tolerance=1e-9, snopt_optimality_tolerance=1e-9, ipopt_tolerance=1e-10)


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_both_solvers_reach_the_known_optimum(solver):
    assert solver in available()
    result = solve(_circle(), np.array([-0.5, -0.6]), solver, TIGHT)
    assert result.success and result.status is NlpStatus.SOLVED and result.solver == solver
    assert result.cost == pytest.approx(-math.sqrt(2), abs=1e-7)
    assert result.x == pytest.approx([-1 / math.sqrt(2)] * 2, abs=1e-5)


def test_statuses_name_what_stopped_the_solver():
    infeasible = solve(_circle(infeasible=True), np.array([1.0, 1.0]), "snopt", TIGHT)
    assert infeasible.status is NlpStatus.INFEASIBLE and not infeasible.success and infeasible.cost == math.inf
    stopped = solve(_circle(), np.array([30.0, -20.0]), "snopt", NlpOptions(snopt_major_iterations=1))
    assert stopped.status is NlpStatus.ITERATION_LIMIT and stopped.detail == "IterationLimit" and len(stopped.x) == 2


def test_many_programs_at_once_give_the_serial_results_and_ipopt_runs_alone():
    starts = [np.array([-0.5, -0.6]), np.array([0.2, -0.9]), np.array([-0.9, 0.1])]
    together = solve_many([_circle() for _ in starts], starts, "snopt", TIGHT, threads=2)
    alone = [solve(_circle(), s, "snopt", TIGHT) for s in starts]
    assert [r.cost for r in together] == pytest.approx([r.cost for r in alone], abs=1e-9)
    assert parallel_threads("snopt", 2) == 2 and parallel_threads("ipopt", 2) == 1


def test_solve_in_order_falls_back_until_done():
    tried = []

    def options(solver, previous):
        tried.append((solver, None if previous is None else previous.solver))
        return TIGHT

    attempts = solve_in_order(_circle(), np.array([-0.5, -0.6]), ["snopt", "ipopt"], options, done=lambda r: False)
    assert [a.solver for a in attempts] == ["snopt", "ipopt"] and tried == [("snopt", None), ("ipopt", "snopt")]
    first = solve_in_order(_circle(), np.array([-0.5, -0.6]), ["ipopt", "snopt"], options)
    assert [a.solver for a in first] == ["ipopt"] and first[0].success


def test_options_are_spelled_for_each_solver_and_an_unknown_solver_is_rejected():
    options = NlpOptions(snopt_major_iterations=7, ipopt_max_iterations=9, ipopt_time_limit_s=2)
    assert options.solver_options("snopt").options == {"SNOPT": {"Major iterations limit": 7}}  # None: the solver's default
    ipopt = options.solver_options("ipopt").options["Ipopt"]
    assert ipopt["max_iter"] == 9 and ipopt["max_wall_time"] == 2.0 and ipopt["print_level"] == 0
    with pytest.raises(InputError, match="NLP solver must be one of snopt, ipopt"):
        solve(_circle(), None, "knitro")
