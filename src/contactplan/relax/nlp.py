"""Local solves of non-convex programs with SNOPT or IPOPT (both in the ``drake`` wheel).

Every planner rounds a relaxation by a local NLP warm-started from it. This module is the one
place that knows which NLP solvers run here, how their options are spelled, how their outcomes
map onto one status vocabulary (:class:`NlpStatus`), and how several programs are solved at
once: Drake's ``SolveInParallel`` for SNOPT; IPOPT one program at a time, since its linear
solver (MUMPS) is not thread-safe (solved at the same time, its results change;
``benchmarks/results/history.md``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from enum import Enum
from typing import Callable, Literal, Sequence

import numpy as np

from contactplan.errors import InputError

log = logging.getLogger(__name__)

NlpSolverName = Literal["snopt", "ipopt"]
NLP_SOLVERS: tuple[NlpSolverName, ...] = ("snopt", "ipopt")
THREAD_SAFE_NLP_SOLVERS: tuple[NlpSolverName, ...] = ("snopt",)
"""NLP solvers whose solves may run at the same time (see the module docstring)."""


class NlpStatus(Enum):
    """Outcome of one local solve.

    ``SOLVED``: the solver reports a (locally optimal) feasible point. ``INFEASIBLE``: it stopped
    declaring the constraints infeasible, which for a local solver is a local verdict only.
    ``ITERATION_LIMIT``: it ran out of iterations (its last iterate may be close). ``FAILED``: any
    other stop. ``NOT_SOLVED``: never run (pruned, or no solver available).
    """

    SOLVED = "solved"
    INFEASIBLE = "infeasible"
    ITERATION_LIMIT = "iteration_limit"
    FAILED = "failed"
    NOT_SOLVED = "not_solved"


@dataclass(frozen=True)
class NlpOptions:
    """Tolerances and limits of a local solve; None keeps the solver's own default.

    Attributes:
        snopt_feasibility_tolerance: SNOPT "Major feasibility tolerance".
        snopt_optimality_tolerance: SNOPT "Major optimality tolerance".
        snopt_major_iterations: SNOPT "Major iterations limit".
        snopt_iterations: SNOPT "Iterations limit" (minor iterations in total).
        ipopt_tolerance: IPOPT "tol" (overall convergence tolerance).
        ipopt_constraint_tolerance: IPOPT "constr_viol_tol".
        ipopt_max_iterations: IPOPT "max_iter".
        ipopt_time_limit_s: IPOPT "max_wall_time" (s).

    IPOPT always runs with ``print_level`` 0 (quiet).
    """

    snopt_feasibility_tolerance: float | None = None
    snopt_optimality_tolerance: float | None = None
    snopt_major_iterations: int | None = None
    snopt_iterations: int | None = None
    ipopt_tolerance: float | None = None
    ipopt_constraint_tolerance: float | None = None
    ipopt_max_iterations: int | None = None
    ipopt_time_limit_s: float | None = None

    def solver_options(self, solver: NlpSolverName):
        """The pydrake ``SolverOptions`` of these settings for ``solver``."""
        from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

        options = SolverOptions()
        if solver == "snopt":
            sid, names = SnoptSolver.id(), (
                ("Major feasibility tolerance", self.snopt_feasibility_tolerance),
                ("Major optimality tolerance", self.snopt_optimality_tolerance),
                ("Major iterations limit", self.snopt_major_iterations),
                ("Iterations limit", self.snopt_iterations),
            )
        else:
            sid, names = IpoptSolver.id(), (
                ("tol", self.ipopt_tolerance),
                ("constr_viol_tol", self.ipopt_constraint_tolerance),
                ("max_iter", self.ipopt_max_iterations),
                ("max_wall_time", None if self.ipopt_time_limit_s is None else float(self.ipopt_time_limit_s)),
                ("print_level", 0),
            )
        for name, value in names:
            if value is not None:
                options.SetOption(sid, name, value)
        return options


@dataclass(frozen=True)
class NlpResult:
    """One local solve.

    Attributes:
        solver: the solver that ran (or was meant to).
        status: outcome (:class:`NlpStatus`).
        detail: Drake's ``SolutionResult`` name (e.g. ``"IterationLimit"``), for reports.
        cost: objective value at a solved point (inf otherwise).
        x: the last iterate, ordered as the program's decision variables (empty if not run).
        solve_time_s: wall-clock time (its share of a parallel batch).
    """

    solver: str
    status: NlpStatus
    detail: str
    cost: float
    x: np.ndarray
    solve_time_s: float

    @property
    def success(self) -> bool:
        return self.status is NlpStatus.SOLVED

    @classmethod
    def not_solved(cls, solver: str = "") -> NlpResult:
        return cls(solver, NlpStatus.NOT_SOLVED, "NotSolved", float("inf"), np.zeros(0), 0.0)


def _status(result) -> tuple[NlpStatus, str]:
    detail = str(result.get_solution_result()).split(".")[-1].removeprefix("k")
    if result.is_success():
        return NlpStatus.SOLVED, detail
    return {
        "InfeasibleConstraints": NlpStatus.INFEASIBLE,
        "IterationLimit": NlpStatus.ITERATION_LIMIT,
    }.get(detail, NlpStatus.FAILED), detail


def _solver_id(solver: NlpSolverName):
    from pydrake.solvers import IpoptSolver, SnoptSolver

    if solver not in NLP_SOLVERS:
        raise InputError(f"NLP solver must be one of {', '.join(NLP_SOLVERS)}; got {solver!r}.")
    return SnoptSolver.id() if solver == "snopt" else IpoptSolver.id()


def available(preferred: NlpSolverName = "snopt") -> list[NlpSolverName]:
    """The NLP solvers that run here, ``preferred`` first."""
    from pydrake.solvers import IpoptSolver, SnoptSolver

    order = sorted(NLP_SOLVERS, key=lambda name: name != preferred)
    makers = {"snopt": SnoptSolver, "ipopt": IpoptSolver}
    return [name for name in order if makers[name]().available() and makers[name]().enabled()]


def parallel_threads(solver: NlpSolverName, threads: int) -> int:
    """Programs of ``solver`` to solve at the same time: ``threads``, or 1 for IPOPT."""
    return max(1, threads) if solver in THREAD_SAFE_NLP_SOLVERS else 1


def solve_many(
    programs: Sequence,
    guesses: Sequence[np.ndarray | None],
    solver: NlpSolverName,
    options: NlpOptions | Sequence[NlpOptions] = NlpOptions(),
    threads: int = 1,
) -> list[NlpResult]:
    """Solve each program with ``solver`` from its guess (None: the program's initial guess),
    :func:`parallel_threads` at a time (Drake's ``SolveInParallel``)."""
    from pydrake.common import Parallelism
    from pydrake.solvers import SolveInParallel

    if not programs:
        return []
    per_program = [options] * len(programs) if isinstance(options, NlpOptions) else list(options)
    starts = [p.initial_guess() if g is None else np.asarray(g, dtype=float) for p, g in zip(programs, guesses)]
    started = time.perf_counter()
    results = SolveInParallel(
        list(programs),
        starts,
        [o.solver_options(solver) for o in per_program],
        [_solver_id(solver)] * len(programs),
        Parallelism(parallel_threads(solver, threads)),
        True,
    )
    share = (time.perf_counter() - started) / len(programs)
    out = []
    for result in results:
        status, detail = _status(result)
        cost = float(result.get_optimal_cost()) if status is NlpStatus.SOLVED else float("inf")
        out.append(NlpResult(solver, status, detail, cost, np.asarray(result.get_x_val(), dtype=float), share))
        if status is not NlpStatus.SOLVED:
            log.debug("%s stopped with %s", solver, detail)
    return out


def solve(prog, guess: np.ndarray | None, solver: NlpSolverName, options: NlpOptions = NlpOptions()) -> NlpResult:
    """One local solve of ``prog`` from ``guess`` with ``solver``."""
    return solve_many([prog], [guess], solver, options)[0]


def solve_in_order(
    prog,
    guess: np.ndarray | None,
    solvers: Sequence[NlpSolverName],
    options: Callable[[NlpSolverName, NlpResult | None], NlpOptions],
    done: Callable[[NlpResult], bool] = lambda result: result.success,
) -> list[NlpResult]:
    """Try each available solver of ``solvers`` in turn, each from ``guess``, until ``done``
    holds for a result; ``options(solver, previous result)`` gives each one's settings.
    Returns every attempt in order (an unavailable solver as ``NOT_SOLVED``)."""
    here = set(available())
    attempts: list[NlpResult] = []
    for name in solvers:
        if name not in here:
            attempts.append(NlpResult.not_solved(name))
            continue
        result = solve(prog, guess, name, options(name, attempts[-1] if attempts else None))
        attempts.append(result)
        log.info("%s: %s in %.2f s", name, result.detail, result.solve_time_s)
        if done(result):
            break
    return attempts
