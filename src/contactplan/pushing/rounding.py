"""Local polish of a path: the original non-convex program, warm-started.

On a fixed mode sequence the planning problem is the chain of every mode's QCQP
(bilinear dynamics, SO(2) constraints) joined by continuity of the ports. It is solved
with SNOPT (IPOPT as fallback) from the first moments of the convex restriction on the
same path, which is what makes a local solver reliable here.

The restriction is loose where the relaxed (c, s) fall well inside the unit circle
(c² + s² down to 0.05 at interior knots), and from such a start SNOPT may declare a
feasible path infeasible within a few iterations; its verdict is therefore checked by
the fallback, on a smaller iteration budget since most such paths are indeed
infeasible. Where SNOPT instead stalls at its iteration limit, it first resumes from its
own last iterate (a fresh quasi-Newton model often gets it moving again).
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


IPOPT_FALLBACK_MAX_ITER = 500
"""IPOPT iterations after SNOPT stopped without converging (iteration limit, numerical
trouble). IPOPT's default of 3000 took up to 20 s on hopeless paths; this cap changed no
plan on the public box and tee instances."""
IPOPT_RECHECK_MAX_ITER = 200
"""IPOPT iterations after SNOPT declared the path infeasible: where IPOPT then finds a
plan it needs fewer, and a truly infeasible path costs at most ~0.5 s."""


def _snopt_options(major_iterations: int):
    """SNOPT options: tight tolerances (the plan must pass the checker) and at most
    ``major_iterations`` major iterations (``PushingConfig.snopt_major_iterations``)."""
    from pydrake.solvers import SnoptSolver, SolverOptions

    options = SolverOptions()
    options.SetOption(SnoptSolver.id(), "Major feasibility tolerance", 1e-9)
    options.SetOption(SnoptSolver.id(), "Major optimality tolerance", 1e-7)
    options.SetOption(SnoptSolver.id(), "Major iterations limit", major_iterations)
    return options


def _ipopt_options(max_iter: int | None):
    """IPOPT options; ``max_iter`` None keeps IPOPT's own limit."""
    from pydrake.solvers import IpoptSolver, SolverOptions

    options = SolverOptions()
    options.SetOption(IpoptSolver.id(), "tol", 1e-9)
    options.SetOption(IpoptSolver.id(), "print_level", 0)
    if max_iter is not None:
        options.SetOption(IpoptSolver.id(), "max_iter", max_iter)
    return options


def _solvers(preferred: str):
    """The available NLP solvers as (name, solver), ``preferred`` first."""
    from pydrake.solvers import IpoptSolver, SnoptSolver

    order = [("snopt", SnoptSolver()), ("ipopt", IpoptSolver())]
    if preferred == "ipopt":
        order.reverse()
    return [(n, s) for n, s in order if s.available() and s.enabled()]


def _options(name: str, previous_status: str | None, snopt_major_iterations: int):
    """Options of solver ``name``, given the status of the solver tried before it (if any).

    IPOPT as fallback gets a bounded iteration budget (see ``IPOPT_*_MAX_ITER``).
    """
    if name == "snopt":
        return _snopt_options(snopt_major_iterations)
    if previous_status is None:
        return _ipopt_options(None)
    recheck = previous_status == "InfeasibleConstraints"
    return _ipopt_options(IPOPT_RECHECK_MAX_ITER if recheck else IPOPT_FALLBACK_MAX_ITER)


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
        mode = mg.modes[name]
        variables = mode.add_to(prog)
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


THREAD_SAFE_NLP_SOLVERS = ("snopt",)
"""NLP solvers whose solves may run at the same time. IPOPT's linear solver (MUMPS) is not
thread-safe: on 13 box rounding programs, 15 of 52 IPOPT results solved two at a time
differed from the serial ones (other optima, failures), against 0 of 52 for SNOPT."""


def _threads(solver_name: str, threads: int) -> int:
    """NLPs of ``solver_name`` to solve at the same time (1 unless it is thread-safe)."""
    return max(1, threads) if solver_name in THREAD_SAFE_NLP_SOLVERS else 1


def _solve_all(nlps: list[_Nlp], solver_name: str, options: list, threads: int, guesses: list | None = None) -> list:
    """Solve every program with one solver, ``threads`` at a time (Drake's SolveInParallel),
    from ``guesses`` (default: each program's initial guess, the restriction's values)."""
    from pydrake.common import Parallelism
    from pydrake.solvers import IpoptSolver, SnoptSolver, SolveInParallel

    solver_id = {"snopt": SnoptSolver.id(), "ipopt": IpoptSolver.id()}[solver_name]
    return SolveInParallel(
        [n.prog for n in nlps],
        [n.prog.initial_guess() for n in nlps] if guesses is None else guesses,
        options,
        [solver_id] * len(nlps),
        Parallelism(max(1, threads)),
        True,
    )


def polish_all(
    problem: PushingProblem, mg: ModeGraph, candidates: list[PathCandidate], bound: float = float("inf")
) -> list[PolishedPath]:
    """Solve the original program on each candidate path, warm-started from its restriction.

    Paths go cheapest restriction first, ``config.rounding_threads`` at a time (SNOPT;
    IPOPT one at a time, see ``THREAD_SAFE_NLP_SOLVERS``), and a path is only solved while
    its restriction cost (a lower bound on its cost) is below ``bound`` and below the best
    cost found so far. Where SNOPT stops at its major-iteration limit, it resumes from its
    last iterate, up to ``config.snopt_resumes`` times, under the same rule. After each
    batch of the preferred solver, the other one retries, under the same rule, the paths
    of the batch the first did not converge on, before the next batch: a plan it finds
    prunes the dearer paths. Returns one :class:`PolishedPath` per candidate, in order.
    """
    cfg = problem.config
    nlps = [_program(problem, mg, c) for c in candidates]
    results: list = [None] * len(nlps)
    used: list[str] = [""] * len(nlps)
    elapsed = [0.0] * len(nlps)
    solvers = [name for name, _ in _solvers(cfg.nlp_solver)]

    def hopeful(indices: list[int]) -> list[int]:
        best = min([bound] + [r.get_optimal_cost() for r in results if r is not None and r.is_success()])
        return [k for k in indices if nlps[k].restriction_cost < best]

    def solve(name: str, batch: list[int], resume: bool = False) -> None:
        options = [
            _options(name, None if results[k] is None else status_name(results[k]), cfg.snopt_major_iterations)
            for k in batch
        ]
        guesses = [results[k].GetSolution() for k in batch] if resume else None
        start = time.perf_counter()
        solved = _solve_all([nlps[k] for k in batch], name, options, _threads(name, cfg.rounding_threads), guesses)
        share = (time.perf_counter() - start) / len(batch)
        for k, result in zip(batch, solved):
            results[k], used[k] = result, name
            elapsed[k] += share
            if not result.is_success():
                log.debug("NLP: %s stopped with %s on %s", name, status_name(result), nlps[k].path)

    pending = sorted(range(len(nlps)), key=lambda k: nlps[k].restriction_cost)
    while solvers:
        batch = hopeful(pending)[: _threads(solvers[0], cfg.rounding_threads)]
        if not batch:
            break
        pending = [k for k in pending if k not in batch]
        solve(solvers[0], batch)
        for _ in range(cfg.snopt_resumes if solvers[0] == "snopt" else 0):
            if not (stalled := hopeful([k for k in batch if status_name(results[k]) == "IterationLimit"])):
                break
            solve("snopt", stalled, resume=True)
        for name in solvers[1:]:
            while retry := hopeful([k for k in batch if not results[k].is_success() and used[k] != name]):
                solve(name, retry[: _threads(name, cfg.rounding_threads)])
    return [_polished(mg, n, r, u, t) for n, r, u, t in zip(nlps, results, used, elapsed)]


def _polished(mg: ModeGraph, nlp: _Nlp, result, used: str, elapsed: float) -> PolishedPath:
    if result is None:
        return PolishedPath(nlp.path, False, float("inf"), "NotSolved", used, {}, elapsed)
    status = status_name(result)
    if not result.is_success():
        log.info("NLP on path %s failed (%s %s)", nlp.path, used, status)
        return PolishedPath(nlp.path, False, float("inf"), status, used, {}, elapsed)
    values = {name: _named_values(mg.modes[name], h, result.GetSolution) for name, h in nlp.handles.items()}
    return PolishedPath(nlp.path, True, float(result.get_optimal_cost()), status, used, values, elapsed)
