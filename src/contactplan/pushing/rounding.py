"""Local polish of a path: the original non-convex program, warm-started.

On a fixed mode sequence the planning problem is the chain of every mode's QCQP
(bilinear dynamics, SO(2) constraints) joined by continuity of the ports. It is solved
with SNOPT (IPOPT as fallback) from the first moments of the convex restriction on the
same path, which is what makes a local solver reliable here.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from contactplan.gcs.shortest_path import PathCandidate
from contactplan.pushing.graph import SOURCE, TARGET, ModeGraph
from contactplan.pushing.modes import FaceContactMode
from contactplan.pushing.problem import PushingProblem
from contactplan.relax.solvers import status_name

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PolishedPath:
    """Result of the local NLP on one path.

    Attributes:
        path: vertex names, source and target included.
        success: the NLP converged to a feasible point.
        cost: its objective value (inf on failure).
        status: solver status.
        solver: the NLP solver that produced it.
        values: {mode name: {variable name: array}} in non-dimensional units.
        solve_time_s: wall-clock time.
    """

    path: tuple[str, ...]
    success: bool
    cost: float
    status: str
    solver: str
    values: dict[str, dict[str, np.ndarray]]
    solve_time_s: float


def _evaluate(get, values) -> np.ndarray:
    """Values of an array of decision variables and numbers (fixed knots)."""
    from pydrake.symbolic import Variable

    array = np.asarray(values, dtype=object)
    flat = [float(get(v)) if isinstance(v, Variable) else float(v) for v in array.ravel()]
    return np.array(flat).reshape(array.shape)


def _named_values(mode, variables, get) -> dict[str, np.ndarray]:
    names = ("p", "c", "s", "lam", "a") if isinstance(mode, FaceContactMode) else ("p", "c", "s", "q")
    return {name: _evaluate(get, np.atleast_1d(getattr(variables, name))) for name in names}


def _solvers(preferred: str):
    from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

    snopt_options, ipopt_options = SolverOptions(), SolverOptions()
    snopt_options.SetOption(SnoptSolver.id(), "Major feasibility tolerance", 1e-9)
    snopt_options.SetOption(SnoptSolver.id(), "Major optimality tolerance", 1e-7)
    ipopt_options.SetOption(IpoptSolver.id(), "tol", 1e-9)
    ipopt_options.SetOption(IpoptSolver.id(), "print_level", 0)
    order = [("snopt", SnoptSolver(), snopt_options), ("ipopt", IpoptSolver(), ipopt_options)]
    if preferred == "ipopt":
        order.reverse()
    return [(n, s, o) for n, s, o in order if s.available() and s.enabled()]


def polish(problem: PushingProblem, mg: ModeGraph, candidate: PathCandidate) -> PolishedPath:
    """Solve the original program on ``candidate.vertices`` from the restriction's values."""
    from pydrake.solvers import MathematicalProgram

    path = candidate.vertices
    prog = MathematicalProgram()
    handles = {}
    for name in path[1:-1]:
        mode = mg.modes[name]
        variables = mode.add_to(prog)
        handles[name] = variables
        vp = mg.graph.programs[name]
        index = vp.program.FindDecisionVariableIndices(vp.data.flat())
        prog.SetInitialGuess(variables.flat(), candidate.values[name][index])
    ends = {
        SOURCE: problem.port_value(problem.start, problem.pusher_start),
        TARGET: problem.port_value(problem.goal, problem.pusher_goal),
    }
    for u, v in zip(path, path[1:]):
        left = ends[u] if u == SOURCE else mg.modes[u].ports(handles[u])["last"]
        right = ends[v] if v == TARGET else mg.modes[v].ports(handles[v])["first"]
        prog.AddLinearEqualityConstraint(np.array([a - b for a, b in zip(left, right)]), np.zeros(len(left)))

    start = time.perf_counter()
    result, used = None, ""
    for used, solver, options in _solvers(problem.config.nlp_solver):
        result = solver.Solve(prog, None, options)
        if result.is_success() or status_name(result) == "InfeasibleConstraints":
            break
    elapsed = time.perf_counter() - start
    status = status_name(result)
    if not result.is_success():
        log.info("NLP on path %s failed (%s %s)", path, used, status)
        return PolishedPath(path, False, float("inf"), status, used, {}, elapsed)
    values = {name: _named_values(mg.modes[name], handles[name], result.GetSolution) for name in handles}
    return PolishedPath(path, True, float(result.get_optimal_cost()), status, used, values, elapsed)
