"""Local polish of a path: the original non-convex program, warm-started.

On a fixed mode sequence the planning problem is the chain of every mode's QCQP (bilinear
dynamics, SO(2) constraints) joined by continuity of the ports. It is solved with SNOPT
(IPOPT as fallback, :mod:`contactplan.relax.nlp`) from the first moments of the convex
restriction on the same path: the restriction's cost bounds the path's cost from below, and
its values are what makes a local solver reliable here.

The restriction is loose where the relaxed (c, s) fall well inside the unit circle, and from
such a start SNOPT may declare a feasible path infeasible; the fallback therefore re-checks
SNOPT's "infeasible" verdicts (with fewer iterations: most such paths are infeasible). Where
SNOPT instead stops at its iteration limit, it first resumes from its own last iterate (a
fresh quasi-Newton model).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from contactplan.gcs.shortest_path import PathCandidate
from contactplan.pushing.config import RoundOptions
from contactplan.pushing.graph import SOURCE, TARGET, ModeGraph
from contactplan.pushing.modes import FaceContactMode
from contactplan.pushing.problem import PushingProblem
from contactplan.relax.nlp import NlpOptions, NlpResult, NlpStatus, available, parallel_threads, solve_many

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PolishedPath:
    """Result of the local NLP on one path.

    Attributes:
        path: vertex names, source and target included.
        status: outcome of the last NLP solve on it.
        cost: its objective value (inf unless solved).
        solver: the NLP solver that produced it ("" if none ran).
        values: {mode name: {variable name: array}} in non-dimensional units (empty unless solved).
        solve_time_s: wall-clock time of every solve on it.
    """

    path: tuple[str, ...]
    status: NlpStatus
    cost: float
    solver: str
    values: dict[str, dict[str, np.ndarray]]
    solve_time_s: float

    @property
    def success(self) -> bool:
        return self.status is NlpStatus.SOLVED


IPOPT_FALLBACK_MAX_ITER = 500
"""IPOPT iterations after SNOPT stopped without converging (iteration limit, numerical trouble)."""
IPOPT_RECHECK_MAX_ITER = 200
"""IPOPT iterations after SNOPT declared the path infeasible."""


def nlp_options(solver: str, previous: NlpResult | None, options: RoundOptions) -> NlpOptions:
    """Settings of ``solver`` after ``previous`` (the other solver's result, or None): tight
    tolerances (the plan must pass the checker), SNOPT's iteration limit, and a bounded IPOPT
    budget where it is the fallback."""
    if solver == "snopt":
        return NlpOptions(snopt_feasibility_tolerance=1e-9, snopt_optimality_tolerance=1e-7, snopt_major_iterations=options.snopt_major_iterations)
    if previous is None or previous.status is NlpStatus.NOT_SOLVED:
        limit = None
    else:
        limit = IPOPT_RECHECK_MAX_ITER if previous.status is NlpStatus.INFEASIBLE else IPOPT_FALLBACK_MAX_ITER
    return NlpOptions(ipopt_tolerance=1e-9, ipopt_max_iterations=limit)


@dataclass
class _Nlp:
    """The original program on one path, with its variables per mode."""

    path: tuple[str, ...]
    prog: object
    handles: dict
    restriction_cost: float


def _program(problem: PushingProblem, mg: ModeGraph, candidate: PathCandidate) -> _Nlp:
    """The chain of the path's mode QCQPs, warm-started from the restriction's values."""
    from pydrake.solvers import MathematicalProgram

    path = candidate.vertices
    prog = MathematicalProgram()
    handles = {}
    for name in path[1:-1]:
        variables = mg.modes[name].add_to(prog)
        handles[name] = variables
        vp = mg.program(name)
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
    return _Nlp(path, prog, handles, candidate.cost)


def polish_all(
    problem: PushingProblem, mg: ModeGraph, candidates: list[PathCandidate], options: RoundOptions, threads: int, bound: float = float("inf")
) -> list[PolishedPath]:
    """Solve the original program on each candidate path, warm-started from its restriction.

    Paths go cheapest restriction first, ``threads`` at a time (SNOPT; IPOPT one at a time),
    and a path is only solved while its restriction cost (a lower bound on its cost) is below
    ``bound`` and below the best cost found so far. Where SNOPT stops at its iteration limit
    it resumes from its last iterate, up to ``options.snopt_resumes`` times, under the same
    rule. After each batch of the preferred solver the other one retries, under the same
    rule, the paths of the batch the first did not converge on, before the next batch: a
    plan it finds prunes the dearer paths. Returns one :class:`PolishedPath` per candidate.
    """
    nlps = [_program(problem, mg, c) for c in candidates]
    results: list[NlpResult] = [NlpResult.not_solved() for _ in nlps]
    elapsed = [0.0] * len(nlps)
    solvers = available(options.nlp_solver)

    def hopeful(indices: list[int]) -> list[int]:
        best = min([bound] + [r.cost for r in results if r.success])
        return [k for k in indices if nlps[k].restriction_cost < best]

    def solve(name: str, batch: list[int], resume: bool = False) -> None:
        settings = [nlp_options(name, results[k] if results[k].solver != name else None, options) for k in batch]
        guesses = [results[k].x if resume else None for k in batch]
        for k, result in zip(batch, solve_many([nlps[k].prog for k in batch], guesses, name, settings, threads)):
            results[k] = result
            elapsed[k] += result.solve_time_s

    pending = sorted(range(len(nlps)), key=lambda k: nlps[k].restriction_cost)
    while solvers:
        batch = hopeful(pending)[: parallel_threads(solvers[0], threads)]
        if not batch:
            break
        pending = [k for k in pending if k not in batch]
        solve(solvers[0], batch)
        for _ in range(options.snopt_resumes if solvers[0] == "snopt" else 0):
            if not (stalled := hopeful([k for k in batch if results[k].status is NlpStatus.ITERATION_LIMIT])):
                break
            solve("snopt", stalled, resume=True)
        for name in solvers[1:]:
            while retry := hopeful([k for k in batch if not results[k].success and results[k].solver != name]):
                solve(name, retry[: parallel_threads(name, threads)])
    return [_polished(mg, n, r, t) for n, r, t in zip(nlps, results, elapsed)]


def _evaluate(x: np.ndarray, prog, values) -> np.ndarray:
    """Values of an array of decision variables and numbers (fixed knots) at ``x``."""
    from pydrake.symbolic import Variable

    array = np.asarray(values, dtype=object)
    flat = [float(x[prog.FindDecisionVariableIndex(v)]) if isinstance(v, Variable) else float(v) for v in array.ravel()]
    return np.array(flat).reshape(array.shape)


def _polished(mg: ModeGraph, nlp: _Nlp, result: NlpResult, elapsed: float) -> PolishedPath:
    if not result.success:
        if result.status is not NlpStatus.NOT_SOLVED:
            log.info("NLP on path %s failed (%s %s)", nlp.path, result.solver, result.detail)
        return PolishedPath(nlp.path, result.status, float("inf"), result.solver, {}, elapsed)
    values = {}
    for name, handles in nlp.handles.items():
        names = ("p", "c", "s", "lam", "a") if isinstance(mg.modes[name], FaceContactMode) else ("p", "c", "s", "q")
        values[name] = {key: _evaluate(result.x, nlp.prog, np.atleast_1d(getattr(handles, key))) for key in names}
    return PolishedPath(nlp.path, result.status, result.cost, result.solver, values, elapsed)
