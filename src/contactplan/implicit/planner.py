"""Relax, solve, round: the mode-free planner.

:func:`plan` = :func:`round_solution` ∘ :func:`solve_relaxation`:

1. Transcribe the task into one QCQP (:mod:`~contactplan.implicit.transcription`).
2. Relax it with the shared layer (:func:`contactplan.relax.relax`: Shor, + equality
   products, + RLT; band-sparse or dense) and solve the SDP with a free conic solver.
   Its optimal value is a lower bound on every plan's cost; its first moments ξ = X e₁
   are the read-back point.
3. Round from ξ:
   * ``"nlp"``: a local NLP on the original complementarity QCQP warm-started at ξ
     (SNOPT directly, SNOPT along a complementarity homotopy, IPOPT), the fixed-pattern
     problem below from ξ, and SNOPT along the homotopy from a few samples ξ + σ ⊙ z with
     the relaxation's spread σ; the best feasible result is kept;
   * ``"pattern"``: read the complementarity pattern from ξ (in each pair the smaller
     factor is set to zero), replace the products by those linear equalities and solve
     the remaining (still bilinear) problem with the same NLP solvers from ξ.
4. Report lower bound, cost, gap = (cost − lower bound) / lower bound, the eigenvalue
   ratio λ₂/λ₁ of every moment block, the worst violation of each family of quadratic
   equalities at ξ, times and problem size in an immutable :class:`ImplicitResult`.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal, Mapping

import numpy as np

from contactplan.errors import InfeasibleProblemError, InputError, SolverError
from contactplan.implicit.complementarity import Pattern
from contactplan.implicit.system import Task
from contactplan.implicit.trajectory import Mode, Trajectory
from contactplan.implicit.transcription import Tightening, Transcription, build_transcription
from contactplan.relax import (
    RelaxationOptions,
    SolverChoice,
    moment_eigenvalue_ratios,
    quadratic_equality_violations,
    relax,
    solve_convex,
)
from contactplan.relax.solvers import status_name

log = logging.getLogger(__name__)

Rounding = Literal["nlp", "pattern"]
NlpSolverName = Literal["snopt", "ipopt"]

DEFAULT_SOLVER = SolverChoice(extra_options=(("static_regularization_constant", 1e-7),))
"""Clarabel with a slightly larger static regularization than its default (1e-8): the
complementarity SDPs have no strictly feasible point, and with 1e-8 Clarabel stops with
NumericalError on the 1-D problem's RLT relaxation, with 1e-7 it converges."""

RANK_ONE_RATIO = 1e-4
"""A moment block counts as numerically rank one when λ₂/λ₁ is below this."""

FORCE_TOLERANCE = 1e-3
"""Contact counts as active above this normal force, in multiples of the force scale."""

SPEED_TOLERANCE = 1e-3
"""A contact counts as sliding above this speed, in length scales per time step."""


@dataclass(frozen=True)
class PlannerOptions:
    """How to relax, solve and round.

    Attributes:
        relaxation: variant (``shor``/``eq``/``rlt``) and sparsity (``band``/``dense``).
        solver: conic solver for the SDP.
        rounding: ``"nlp"`` or ``"pattern"``.
        nlp_solver: the local solver tried first (the other one is the fallback).
        rounding_samples: further ``"nlp"`` rounding starts drawn around ξ with the
            relaxation's spread (:func:`round_from_samples`);
            the cheapest feasible plan of all starts is kept.
        tightening: redundant rows and bounds written into the QCQP for its relaxation
            (:class:`~contactplan.implicit.transcription.Tightening`; none changes the
            feasible set, so the bound stays a bound of the same problem).
    """

    relaxation: RelaxationOptions = RelaxationOptions()
    tightening: Tightening = Tightening()
    solver: SolverChoice = DEFAULT_SOLVER
    rounding: Rounding = "nlp"
    nlp_solver: NlpSolverName = "snopt"
    rounding_samples: int = 4

    def __post_init__(self) -> None:
        if self.rounding not in ("nlp", "pattern"):
            raise InputError(f"PlannerOptions.rounding must be 'nlp' or 'pattern'; got {self.rounding!r}.")
        if isinstance(self.rounding_samples, bool) or not isinstance(self.rounding_samples, int) or self.rounding_samples < 0:
            raise InputError(f"PlannerOptions.rounding_samples must be an integer ≥ 0; got {self.rounding_samples!r}.")
        if self.nlp_solver not in ("snopt", "ipopt"):
            raise InputError(f"PlannerOptions.nlp_solver must be 'snopt' or 'ipopt'; got {self.nlp_solver!r}.")


@dataclass(frozen=True)
class Tightness:
    """How far the relaxation was from exact, measured at its solution.

    Attributes:
        eigenvalue_ratios: λ₂/λ₁ of every moment block (0 ⇔ rank one).
        violations: {family: max |residual|} of the quadratic equalities at the read-back
            point ξ, families "complementarity", "so2", "torque", "rotation"
            (non-dimensional: lengths / L, forces / m·g).
    """

    eigenvalue_ratios: tuple[float, ...]
    violations: Mapping[str, float]

    @property
    def max_eigenvalue_ratio(self) -> float:
        return max(self.eigenvalue_ratios, default=0.0)

    @property
    def rank_one(self) -> bool:
        """Every moment block numerically rank one (λ₂/λ₁ < :data:`RANK_ONE_RATIO`)."""
        return self.max_eigenvalue_ratio < RANK_ONE_RATIO


@dataclass(frozen=True)
class ImplicitResult:
    """One planning run (immutable).

    Attributes:
        task: the task planned.
        options: how it was planned.
        lower_bound: optimal value of the SDP relaxation (certified lower bound).
        cost: cost of the rounded plan (a feasible point of the QCQP).
        gap: (cost − lower_bound) / lower_bound.
        tightness: eigenvalue ratios and quadratic-equality violations at ξ.
        trajectory: the rounded plan (SI units).
        relaxed: the read-back point ξ as a trajectory (SI units; may be infeasible).
        modes: {contact: mode per knot} read from the rounded plan.
        times: seconds per stage (build, relax, sdp, round, total).
        statuses: solver statuses (sdp, rounding) and the rounding solver used.
        problem_size: QCQP and SDP sizes (variables, constraints, PSD blocks, largest block).
    """

    task: Task
    options: PlannerOptions
    lower_bound: float
    cost: float
    gap: float
    tightness: Tightness
    trajectory: Trajectory
    relaxed: Trajectory
    modes: Mapping[str, tuple[Mode, ...]]
    times: Mapping[str, float]
    statuses: Mapping[str, str]
    problem_size: Mapping[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("modes", "times", "statuses", "problem_size"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))


def read_pattern(transcription: Transcription, values: np.ndarray) -> Pattern:
    """The complementarity pattern at ``values``: per pair the side with the smaller value
    (f̄ ≤ ḡ → f = 0, else g = 0), both factors being non-dimensional."""
    evaluate = transcription.evaluator(values)
    pattern = {}
    for pair in transcription.pairs:
        f, g = evaluate([pair.f, pair.g])
        pattern[pair.key] = "f" if f <= g else "g"
    return pattern


HOMOTOPY = (1e-1, 1e-2, 1e-3, 1e-4)
"""Complementarity tolerances ε of the homotopy fallback (f·g ≤ ε, then ε = 0)."""


def _nlp_solver(name: NlpSolverName):
    from pydrake.solvers import IpoptSolver, SnoptSolver

    solver = SnoptSolver() if name == "snopt" else IpoptSolver()
    return solver if solver.available() and solver.enabled() else None


def solve_local(prog, guess: np.ndarray, name: NlpSolverName):
    """One local solve of ``prog`` from ``guess``: (result or ``None``, a status note)."""
    solver = _nlp_solver(name)
    if solver is None:
        return None, f"{name}: not available"
    result = solver.Solve(prog, guess, None)
    return result, f"{name}: {status_name(result)}"


def solve_nlp(
    build, guess: np.ndarray, first: NlpSolverName = "snopt", what: str = "rounding NLP", homotopy: bool = True
) -> tuple[object, Transcription, str]:
    """Solve a (non-convex) transcription locally, warm-started at ``guess``.

    Runs every attempt and keeps the feasible one of least cost: ``first`` on the exact
    problem; if ``homotopy``, ``first`` along f·g ≤ ε for ε in :data:`HOMOTOPY` and then on
    the exact problem (each stage warm-started at the previous one); the other solver on
    the exact problem. All are local solves from the relaxation: cheap next to the SDP.

    Args:
        build: ``build(ε) -> Transcription`` for complementarity tolerance ε.
        guess: warm start, ordered as the programs' decision variables.

    Returns:
        (result, the exact transcription it solves, the attempt that produced it).

    Raises:
        SolverError: no attempt found a feasible point.
    """
    exact = build(0.0)
    second: NlpSolverName = "ipopt" if first == "snopt" else "snopt"
    attempts = [(first, lambda: solve_local(exact.prog, guess, first))]
    if homotopy:
        attempts.append((f"{first} (homotopy)", lambda: solve_homotopy(build, exact, guess, first)))
    attempts.append((second, lambda: solve_local(exact.prog, guess, second)))
    best, label_of_best, failures = None, "", []
    for label, attempt in attempts:
        result, note = attempt()
        if result is None or not result.is_success():
            failures.append(note)
        elif best is None or result.get_optimal_cost() < best.get_optimal_cost():
            best, label_of_best = result, label
    if best is not None:
        return best, exact, label_of_best
    log.info("%s failed: %s", what, "; ".join(failures))
    raise SolverError(
        f"the {what} found no feasible plan from the relaxation's point ({'; '.join(failures)}); "
        "try the other rounding (--rounding nlp|pattern), a stronger relaxation or a longer horizon",
        solver=f"{first}/{second}",
        status=failures[-1],
    )


def solve_homotopy(build, exact: Transcription, guess: np.ndarray, name: NlpSolverName):
    """Solve f·g ≤ ε for ε in :data:`HOMOTOPY`, each warm-started at the last, then ε = 0.

    Returns (result or ``None``, a note naming the stage that failed)."""
    start = guess
    for tolerance in HOMOTOPY:
        result, note = solve_local(build(tolerance).prog, start, name)
        if result is None or not result.is_success():
            return None, f"{note} at ε = {tolerance:g}"
        start = result.get_x_val()
    result, note = solve_local(exact.prog, start, name)
    return result, f"{note} after the homotopy"


def _sizes(transcription: Transcription, relaxation) -> dict[str, int]:
    prog = transcription.prog
    return {
        "qcqp_variables": int(prog.num_vars()),
        "qcqp_quadratic_constraints": len(prog.quadratic_constraints()),
        "complementarity_pairs": len(transcription.pairs),
        "sdp_variables": relaxation.num_variables,
        "sdp_constraints": int(sum(b.evaluator().num_constraints() for b in relaxation.program.GetAllConstraints())),
        "psd_blocks": relaxation.num_psd_blocks,
        "largest_psd_block": max((len(b) for b in relaxation.moment_blocks), default=0),
    }


@dataclass(frozen=True)
class RelaxedSolution:
    """The solved SDP relaxation of a task (steps 1–2), ready to be rounded.

    Attributes:
        task, options: what was relaxed and how.
        transcription: the QCQP.
        lower_bound: optimal value of the SDP.
        guess: read-back point ξ (first moments), ordered as the QCQP's variables.
        spread: the relaxation's standard deviation of each variable, √(E[y_i²] − ξ_i²).
        tightness: eigenvalue ratios and quadratic-equality violations at ξ.
        times: seconds of build, relax and sdp.
        sdp_status: the conic solver's status.
        problem_size: QCQP and SDP sizes.
    """

    task: Task
    options: PlannerOptions
    transcription: Transcription
    lower_bound: float
    guess: np.ndarray
    tightness: Tightness
    times: Mapping[str, float]
    sdp_status: str
    problem_size: Mapping[str, int]
    spread: np.ndarray | None = None


CLARABEL_RETRIES = (
    # push with a heading limit of ±0.1 rad: NumericalError at 1e-7 (and with the two below),
    # solved with 1e-6 and tolerances 1e-5
    ("static regularization 1e-6", (("static_regularization_constant", 1e-6), ("tol_gap_abs", 1e-5),
                                    ("tol_gap_rel", 1e-5), ("tol_feas", 1e-5), ("tol_ktratio", 1e-5))),
    ("iterative refinement", (("iterative_refinement_enable", 1),)),
    ("no equilibration", (("iterative_refinement_enable", 1), ("equilibrate_enable", 0))),
)
"""Clarabel settings tried in order after a numerical failure (not after infeasibility)."""


def _solve_sdp(program, choice: SolverChoice, what: str):
    """:func:`solve_convex`, retried with :data:`CLARABEL_RETRIES` when Clarabel fails numerically."""
    retries = CLARABEL_RETRIES if choice.name == "clarabel" else ()
    for label, settings in retries:
        try:
            return solve_convex(program, choice, what=what)
        except InfeasibleProblemError:
            raise
        except SolverError as exc:
            log.info("%s: %s; retrying with %s", what, exc, label)
            for key, value in settings:
                choice = choice.with_option(key, value)
    return solve_convex(program, choice, what=what)


def solve_relaxation(task: Task, options: PlannerOptions = PlannerOptions()) -> RelaxedSolution:
    """Transcribe ``task``, relax it and solve the SDP.

    Raises:
        InfeasibleProblemError: the relaxation is infeasible, so the task certainly is.
        SolverError: the conic solver failed.
    """
    start = time.perf_counter()
    times: dict[str, float] = {}
    transcription = build_transcription(task, tightening=options.tightening)
    times["build"] = time.perf_counter() - start
    log.info("%s: QCQP with %d variables, %d complementarity pairs, %d knots", task.name,
             transcription.prog.num_vars(), len(transcription.pairs), task.horizon)

    tick = time.perf_counter()
    relaxation = relax(transcription.prog, transcription.variable_groups, options.relaxation)
    times["relax"] = time.perf_counter() - tick
    log.info("%s: %s/%s relaxation with %d PSD blocks (largest %d), %d variables", task.name,
             options.relaxation.variant, options.relaxation.sparsity, relaxation.num_psd_blocks,
             max(len(b) for b in relaxation.moment_blocks), relaxation.num_variables)

    tick = time.perf_counter()
    sdp = _solve_sdp(relaxation.program, options.solver, f"{options.relaxation.variant} relaxation of {task.name}")
    times["sdp"] = time.perf_counter() - tick
    lower_bound = float(sdp.get_optimal_cost())
    tightness = Tightness(
        eigenvalue_ratios=tuple(moment_eigenvalue_ratios(sdp, relaxation.moment_blocks)),
        violations=MappingProxyType(quadratic_equality_violations(transcription.prog, lambda v: sdp.GetSolution(v))),
    )
    log.info("%s: lower bound %.6g in %.2f s, max λ₂/λ₁ %.3g", task.name, lower_bound, times["sdp"],
             tightness.max_eigenvalue_ratio)
    variables = transcription.prog.decision_variables()
    guess = np.asarray(sdp.GetSolution(variables), dtype=float)
    guess.flags.writeable = False
    second = np.array([float(sdp.GetSolution(relaxation.second_moment(v, v))) for v in variables])
    spread = np.sqrt(np.maximum(second - guess ** 2, 0.0))
    spread.flags.writeable = False
    return RelaxedSolution(
        spread=spread,
        task=task,
        options=options,
        transcription=transcription,
        lower_bound=lower_bound,
        guess=guess,
        tightness=tightness,
        times=MappingProxyType(times),
        sdp_status=str(getattr(sdp.get_solver_details(), "status", status_name(sdp))),
        problem_size=MappingProxyType(_sizes(transcription, relaxation)),
    )


def round_solution(relaxed: RelaxedSolution) -> ImplicitResult:
    """Round a solved relaxation to a feasible plan (step 3) and assemble the result.

    Raises:
        SolverError: the local solvers found no feasible plan.
    """
    task, options, transcription, guess = relaxed.task, relaxed.options, relaxed.transcription, relaxed.guess
    tick = time.perf_counter()
    if options.rounding == "nlp":
        built = {0.0: transcription}

        def build(eps: float) -> Transcription:
            if eps not in built:
                built[eps] = build_transcription(task, complementarity_tolerance=eps, tightening=options.tightening)
            return built[eps]

        try:
            rounded, final, nlp_name = solve_nlp(build, guess, options.nlp_solver)
        except SolverError:
            rounded, final, nlp_name = None, transcription, ""
        rounded, nlp_name = _better(rounded, nlp_name, *_round_pattern(relaxed))
        rounded, nlp_name = round_from_samples(build, relaxed, rounded, nlp_name, options.rounding_samples)
        if rounded is None:
            raise SolverError(f"the rounding NLP found no feasible plan of {task.name} from the relaxation's point "
                              f"or {options.rounding_samples} samples around it; try --rounding pattern, a stronger "
                              "relaxation or a longer horizon", solver="snopt/ipopt", status="infeasible")
    else:
        pattern = read_pattern(transcription, guess)
        rounded, final, nlp_name = solve_nlp(
            lambda eps: build_transcription(task, pattern, tightening=options.tightening), guess, options.nlp_solver,
            what="fixed-pattern problem", homotopy=False)
    times = dict(relaxed.times)
    times["round"] = time.perf_counter() - tick
    times["total"] = sum(times.values())
    cost = float(rounded.get_optimal_cost())
    gap = (cost - relaxed.lower_bound) / max(abs(relaxed.lower_bound), 1e-12)
    log.info("%s: rounded (%s, %s) cost %.6g, gap %.3g %%", task.name, options.rounding, nlp_name, cost, 100 * gap)

    trajectory = final.trajectory(np.asarray(rounded.get_x_val(), dtype=float))
    force_tol = FORCE_TOLERANCE * task.force_scale
    speed_tol = SPEED_TOLERANCE * task.length_scale / task.time_step
    return ImplicitResult(
        task=task,
        options=options,
        lower_bound=relaxed.lower_bound,
        cost=cost,
        gap=gap,
        tightness=relaxed.tightness,
        trajectory=trajectory,
        relaxed=transcription.trajectory(guess),
        modes={c.name: tuple(c.modes(force_tol, speed_tol)) for c in trajectory.contacts},
        times=times,
        statuses={"sdp": relaxed.sdp_status, "rounding": nlp_name},
        problem_size=relaxed.problem_size,
    )


def _better(best, label: str, other, other_label: str):
    """The cheaper feasible one of two local results (either may be ``None``)."""
    if other is not None and (best is None or other.get_optimal_cost() < best.get_optimal_cost() - 1e-9):
        return other, other_label
    return best, label


def _round_pattern(relaxed: RelaxedSolution):
    """The fixed-pattern problem (:func:`read_pattern` at ξ) solved from ξ: (result or
    ``None``, label). Its plans satisfy every complementarity constraint, so they are
    plans of the task; on the θ-held push (N = 10) it reached 0.8877 where the direct
    and homotopy solves from ξ stopped at 1.03."""
    task, options = relaxed.task, relaxed.options
    pattern = read_pattern(relaxed.transcription, relaxed.guess)
    try:
        result, _, name = solve_nlp(lambda eps: build_transcription(task, pattern, tightening=options.tightening),
                                    relaxed.guess, options.nlp_solver, what="fixed-pattern problem", homotopy=False)
    except SolverError:
        return None, ""
    return result, f"{name} (fixed pattern)"


def round_from_samples(build, relaxed: RelaxedSolution, best, label: str, samples: int):
    """The cheaper of ``best`` (a local solution from ξ, or ``None``) and SNOPT along the
    complementarity homotopy from ``samples`` points ξ + σ ⊙ z, z ~ N(0, I) (σ the
    relaxation's spread, seed 0): the relaxation's second moments say how far each
    variable ranges, which a start from ξ alone ignores. Returns (result, label)."""
    if not samples or relaxed.spread is None:
        return best, label
    rng = np.random.default_rng(0)
    exact = build(0.0)
    for index in range(samples):
        start = relaxed.guess + relaxed.spread * rng.standard_normal(relaxed.guess.shape)
        result, _ = solve_homotopy(build, exact, start, "snopt")
        if result is not None and result.is_success() and (
                best is None or result.get_optimal_cost() < best.get_optimal_cost() - 1e-9):
            best, label = result, f"snopt (homotopy, sample {index + 1})"
    return best, label


def plan(task: Task, options: PlannerOptions = PlannerOptions()) -> ImplicitResult:
    """Plan ``task``: relax, solve the SDP, round, and measure tightness.

    Raises:
        InfeasibleProblemError: the relaxation is infeasible, so the task certainly is.
        SolverError: the conic solver failed, or rounding found no feasible plan.
    """
    return round_solution(solve_relaxation(task, options))
