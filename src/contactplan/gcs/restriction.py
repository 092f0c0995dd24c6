"""The convex restriction of one path, solved without Drake's solver interface.

The restriction of a path (:meth:`~contactplan.gcs.graph.ConvexGraph.restriction`: every
vertex program on the path once, the port equations of its edges) is one convex program.
Where Drake's Clarabel interface fails on it numerically under every setting, it is solved
here another way, in order:

1. parsed into a one-copy conic program (:func:`~contactplan.gcs.cost_bounds.one_copy_program`,
   the relaxation's rows with φ = 1) for the ``clarabel`` wheel, with the settings of
   :data:`~contactplan.gcs.shortest_path._RETRIES`: the same program in another
   transcription (Drake's interface and ours scale and order the rows differently);
2. Drake's SCS, a first-order solver with no KKT factorization to break down.

The restriction's cost is the solver's primal objective at its tolerance (as from Drake),
and its values are the solution's variables per vertex. A claim of infeasibility from the
wheel is accepted only where its certificate proves it
(:func:`~contactplan.gcs.certificate.infeasibility_floor`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from contactplan.relax.solvers import SolverChoice, SolveStatus, drake_status

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RestrictionSolve:
    """A restriction solved by :func:`solve_restriction`.

    Attributes:
        cost: the primal objective (inf where no method solved it).
        values: {vertex name: values of its program's variables} (empty where unsolved).
        status: :class:`~contactplan.relax.solvers.SolveStatus` of the method kept (else of
            the last one tried).
        method: ``"clarabel-wheel"`` or ``"scs"`` (the method kept or the last tried).
    """

    cost: float
    values: dict[str, np.ndarray]
    status: SolveStatus
    method: str


def _values(prog, xs: dict, x: np.ndarray) -> dict[str, np.ndarray]:
    index = prog.FindDecisionVariableIndices
    return {name: v if v.dtype != object else np.asarray(x[index(v)], dtype=float) for name, v in xs.items()}


def _wheel(prog, xs: dict, choice: SolverChoice) -> RestrictionSolve:
    """Through our conic transcription and the ``clarabel`` wheel, with the retry settings."""
    from contactplan.gcs.blocks import copy_data
    from contactplan.gcs.certificate import infeasibility_floor
    from contactplan.gcs.relaxation import RelaxationProgram
    from contactplan.gcs.cost_bounds import one_copy_program
    from contactplan.gcs.conic import solve
    from contactplan.gcs.shortest_path import INFEASIBLE_FLOOR, _wheel_settings, retries_for

    data = copy_data(prog)
    if data.bounds.empty:  # interval propagation proves the path infeasible
        return RestrictionSolve(np.inf, {}, SolveStatus.INFEASIBLE, "clarabel-wheel")
    program, box = one_copy_program(data)
    relaxation = RelaxationProgram(program, (), {}, box)
    n = data.form.num_vars
    base = _wheel_settings(choice)
    status = SolveStatus.NUMERICAL_ERROR
    for label, settings in retries_for(base):
        solution = solve(program, choice.tolerance, 400, {**base, **settings})
        status = solution.status
        if status.infeasible and infeasibility_floor(relaxation, solution.z) >= INFEASIBLE_FLOOR:
            return RestrictionSolve(np.inf, {}, SolveStatus.INFEASIBLE, "clarabel-wheel")
        if status is SolveStatus.OPTIMAL:
            return RestrictionSolve(float(solution.primal_objective), _values(prog, xs, solution.x[1 : 1 + n]), status, "clarabel-wheel")
        log.info("clarabel wheel stopped with %s on a restriction under %s", solution.solver_status, label)
    return RestrictionSolve(np.inf, {}, status, "clarabel-wheel")


def _scs(prog, xs: dict, choice: SolverChoice) -> RestrictionSolve:
    """Through Drake's SCS at the tolerance of ``choice``."""
    from pydrake.solvers import ScsSolver, SolverOptions

    solver = ScsSolver()
    if not (solver.available() and solver.enabled()):
        return RestrictionSolve(np.inf, {}, SolveStatus.NUMERICAL_ERROR, "scs")
    options = SolverOptions()
    for key in ("eps_abs", "eps_rel"):
        options.SetOption(ScsSolver.id(), key, choice.tolerance)
    options.SetOption(ScsSolver.id(), "max_iters", 100_000)
    result = solver.Solve(prog, None, options)
    status = drake_status(result)
    if not result.is_success():
        return RestrictionSolve(np.inf, {}, status, "scs")
    return RestrictionSolve(float(result.get_optimal_cost()), _values(prog, xs, result.GetSolution()), status, "scs")


METHODS = {"clarabel-wheel": _wheel, "scs": _scs}
"""The methods of the module docstring, in the order tried."""


def solve_restriction(graph, path: tuple[str, ...], choice: SolverChoice, methods: tuple[str, ...] = tuple(METHODS)) -> RestrictionSolve:
    """The restriction of ``graph`` to ``path`` by ``methods`` (names of :data:`METHODS`),
    the first that solves it (or proves it infeasible) kept."""
    prog, xs = graph.restriction(path)
    outcome = None
    for method in (METHODS[name] for name in methods):
        start = time.perf_counter()
        outcome = method(prog, xs, choice)
        log.info("restriction of %s through %s: %s, cost %.6g in %.2f s", path, outcome.method, outcome.status.value, outcome.cost, time.perf_counter() - start)
        if np.isfinite(outcome.cost) or outcome.status.infeasible:
            return outcome
    return outcome
