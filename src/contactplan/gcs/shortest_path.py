"""Convex relaxation of the shortest path problem, path sampling and restriction.

The relaxation replaces each binary edge variable by a flow φ_e ∈ [0, 1] and each
vertex constraint x ∈ X by its perspective z ∈ φ X (:mod:`~contactplan.gcs.relaxation`).
It is solved as one sparse conic program by the ``clarabel`` wheel, and its lower bound
is the *dual* bound (★) of :mod:`~contactplan.gcs.certificate`: valid for every path
whatever the solver's accuracy. Paths are drawn from the flows
(:mod:`~contactplan.gcs.sampling`); on each path the *convex restriction* fixes the
binaries and solves the remaining convex program (Drake's ``SolveInParallel``; where Drake's
Clarabel fails on it numerically, :mod:`~contactplan.gcs.restriction`). On a small
acyclic graph the restrictions of *all* paths give the tightest bound the vertex sets
allow (:func:`path_bound`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

import numpy as np

from contactplan.errors import InfeasibleProblemError, InputError, SolverError
from contactplan.gcs.certificate import dual_bound, infeasibility_floor
from contactplan.gcs.conic import ConicSolution, solve
from contactplan.gcs.drake_solve import gcs_options, solve_shortest_path, solve_with_retries, solver_word
from contactplan.gcs.graph import ConvexGraph
from contactplan.gcs.paths import all_paths, count_paths
from contactplan.gcs.relaxation import RelaxationProgram, assemble
from contactplan.gcs.sampling import sample_flow_paths
from contactplan.relax.solvers import INFEASIBLE_STATUSES, SolverChoice, SolveStatus, drake_status, status_name

log = logging.getLogger(__name__)


class BoundKind(StrEnum):
    """How a lower bound was obtained.

    * ``DUAL`` -- the dual bound (★) of the projected dual iterate over the box of the
      vertex programs (:mod:`~contactplan.gcs.certificate`): a lower bound on every path's
      cost at any solver accuracy;
    * ``PATH`` -- the least convex-restriction cost over every path of the graph (restriction
      objectives as the solver reports them);
    * ``PRIMAL`` -- the solver's primal objective (solvers other than Clarabel, and graphs
      on which the ``clarabel`` wheel fails numerically, through Drake): a bound only to the
      solver's tolerance.
    """

    DUAL = "dual"
    PATH = "path"
    PRIMAL = "primal"

    @property
    def rigorous(self) -> bool:
        """Valid whatever the solver's tolerance."""
        return self is BoundKind.DUAL


INFEASIBLE_FLOOR = 1e6
"""A relaxation counts as infeasible when its certificate proves that no path costs less
than this (in the graph's cost units): with a cost-implied box the proof covers paths up
to a cost level (:func:`~contactplan.gcs.certificate.infeasibility_floor`); plans cost
1–100 here."""


@dataclass(frozen=True)
class RelaxedSolution:
    """Solution of the GCS convex relaxation.

    Attributes:
        lower_bound: a lower bound on the cost of every source–target path, of kind
            ``bound_kind``.
        flows: flow φ_e of every edge, keyed by (u, v) names (0 on edges left out).
        result: the solver's solution (:class:`~contactplan.gcs.conic.ConicSolution`, or
            pydrake's result for ``PRIMAL`` bounds).
        solve_time_s: wall-clock time of assembling and solving (all attempts).
        status: :class:`~contactplan.relax.solvers.SolveStatus` of the solve whose bound
            is kept (``INACCURATE``: even the re-solve stopped short of its tolerance; the
            dual bound holds regardless).
        bound_kind: see :class:`BoundKind`.
        primal_objective, dual_objective: the solver's qᵀx and −bᵀz of the projected z.
        correction: dual_objective − lower_bound (≥ 0): what inexactness costs the bound.
        projection: how far the solver's dual iterate lay outside the dual cone (∞-norm).
        solver: solver name; tolerance: the tolerance of the kept solve.
        attempts: solves made (retries and re-solves included).
    """

    lower_bound: float
    flows: dict[tuple[str, str], float]
    result: object
    solve_time_s: float
    status: SolveStatus
    bound_kind: BoundKind = BoundKind.PRIMAL
    primal_objective: float = float("nan")
    dual_objective: float = float("nan")
    correction: float = float("nan")
    projection: float = float("nan")
    solver: str = "clarabel"
    tolerance: float = float("nan")
    attempts: int = 1


@dataclass(frozen=True)
class PathCandidate:
    """A source-target path and its convex restriction.

    Attributes:
        vertices: vertex names in path order, source and target included.
        cost: optimal cost of the restriction (inf if it failed).
        values: {vertex name: values of the vertex program's variables}.
        status: :class:`~contactplan.relax.solvers.SolveStatus` of the restriction.
        solve_time_s: wall-clock time of the restriction solve.
        method: how it was solved: ``"drake"`` (Drake's interface to the solver), or where
            Clarabel failed there numerically, ``"clarabel-wheel"`` or ``"scs"``
            (:mod:`~contactplan.gcs.restriction`).
    """

    vertices: tuple[str, ...]
    cost: float
    values: dict[str, np.ndarray]
    status: SolveStatus
    solve_time_s: float
    method: str = "drake"


_RETRIES = (
    ("default settings", {}),
    ("more static regularization", {"static_regularization_constant": 1e-7}),
    ("shorter steps", {"max_step_fraction": 0.95}),
    ("no equilibration", {"equilibrate_enable": False}),
)
"""Clarabel settings tried in turn after a numerical failure or an inexact stop (a stall
at AlmostSolved on a localized branch of the box went through with either of the first
two alternatives)."""

ACCURACY = 1e-2
"""The conic relaxation is solved at this fraction of ``SolverChoice.tolerance`` (relative
gap), with residuals and absolute gap at most :data:`FEASIBILITY`: the correction of the
dual bound grows with the dual residual times the box (benchmarks/RESULTS.md)."""

FEASIBILITY = 1e-9
"""Upper limit of Clarabel's ``tol_feas`` and ``tol_gap_abs`` in the conic relaxation."""

RETRY_LOOSENESS = 1e-4
"""An inexact stop (AlmostSolved) is solved again with other settings only while its
certified bound lies more than this fraction of the primal objective below it: the dual
bound is valid whatever the accuracy, and retries that gain less cost more than they
tighten (benchmarks/RESULTS.md)."""


CUTOFF_RESIDUAL = 2000.0
"""A solve given a cutoff C stops once Clarabel's dual objective d passes
C (1 + CUTOFF_RESIDUAL · r), with relative dual and primal residuals r, r_p ≤ 1e-4 and
relative gap ≤ 1e-3 (converging), or passes 20 max(C, 1) with r ≤ 1e-6 (a certificate of
infeasibility forming: d grows without bound while r_p stays large). Its certified bound is
then computed, and only if it reaches C is the stop kept; otherwise the relaxation is solved
again without the cutoff. Measured on the refine stage's relaxations (benchmarks/RESULTS.md):
the certified bound of a converging iterate lay within 600 r |d| of d, that of a forming
infeasibility certificate at 0.13–0.9 d; while an infeasibility forms, r and the gap can be
small with r_p near 1e-3, and the certified bound far below d."""


def _stop_above(cutoff: float):
    """Clarabel's termination callback for ``cutoff`` (:data:`CUTOFF_RESIDUAL`)."""

    def stop(info) -> bool:
        d, r = info.cost_dual, info.res_dual
        converging = max(r, info.res_primal) <= 1e-4 and abs(info.gap_rel) <= 1e-3 and d >= cutoff + abs(cutoff) * CUTOFF_RESIDUAL * r
        return bool(converging or (r <= 1e-6 and d >= 20.0 * max(cutoff, 1.0)))

    return stop


def _wheel_settings(choice: SolverChoice) -> dict:
    """``choice.extra_options`` as settings of the ``clarabel`` wheel (same names as Drake's)."""
    import clarabel

    defaults = clarabel.DefaultSettings()
    out = {}
    for key, value in choice.extra_options:
        current = getattr(defaults, key, None)
        out[key] = bool(value) if isinstance(current, bool) else type(current)(value) if current is not None else value
    return out


def retries_for(base: dict) -> list[tuple[str, dict]]:
    """:data:`_RETRIES` for a solve whose own settings are ``base``: the first (``base`` as it
    is), then only those that change one of its settings (a solver choice that already sets
    the retry's value would solve the same program the same way again)."""
    return [_RETRIES[0]] + [(label, settings) for label, settings in _RETRIES[1:] if any(base.get(k) != v for k, v in settings.items())]


def _solve_conic(relaxation: RelaxationProgram, choice: SolverChoice, tolerance: float, max_iter: int = 200, cutoff: float | None = None):
    """Solve with :func:`retries_for` after numerical failures; (solution, attempts). With
    ``cutoff``, the first attempt may stop early (:func:`_stop_above`; status ``CUTOFF``)."""
    base = _wheel_settings(choice)
    retries = retries_for(base)
    for attempt, (label, settings) in enumerate(retries, start=1):
        stop = _stop_above(cutoff) if cutoff is not None and attempt == 1 else None
        solution = solve(relaxation.program, tolerance, max_iter, {**base, **settings}, min(tolerance, FEASIBILITY), stop=stop)
        if solution.status not in (SolveStatus.NUMERICAL_ERROR, SolveStatus.UNBOUNDED):
            return solution, attempt
        log.info("clarabel stopped with %s under %s", solution.solver_status, label)
    return solution, len(retries)


def _infeasible(relaxation: RelaxationProgram, solution: ConicSolution, choice: SolverChoice) -> tuple[float, int]:
    """The certified cost floor of a claim of infeasibility, re-solved at full tolerance
    when the first certificate does not reach :data:`INFEASIBLE_FLOOR`."""
    floor = infeasibility_floor(relaxation, solution.z)
    if floor >= INFEASIBLE_FLOOR:
        return floor, 0
    settings = {**_wheel_settings(choice), "tol_infeas_abs": 1e-12, "tol_infeas_rel": 1e-12}
    again = solve(relaxation.program, min(choice.tolerance, 1e-9), 400, settings)
    return max(floor, infeasibility_floor(relaxation, again.z) if again.status.infeasible else 0.0), 1


def solve_relaxation(
    graph: ConvexGraph,
    source: str,
    target: str,
    choice: SolverChoice,
    preprocessing: bool = True,
    method: Literal["conic", "drake"] = "conic",
    cutoff: float | None = None,
) -> RelaxedSolution:
    """Solve the GCS convex relaxation from ``source`` to ``target``.

    With Clarabel (``method="conic"``, the default) the relaxation is assembled here and
    solved by the ``clarabel`` wheel at :data:`ACCURACY` times the tolerance; its bound
    is the dual bound (``BoundKind.DUAL``). An inexact solve (AlmostSolved, iteration
    limit) whose dual bound lies more than :data:`RETRY_LOOSENESS` below its primal
    objective is solved again with the other settings of :data:`_RETRIES` until one
    converges or the bound is that close, keeping the highest certified bound (status
    ``INACCURATE`` if no solve converged); where every setting fails numerically, the
    relaxation is solved through Drake's ``SolveShortestPath`` instead (its Clarabel
    interface converges on some graphs that the wheel does not; bound kind ``PRIMAL``, which
    the callers flag); a claim of infeasibility is accepted
    only where its certificate proves it (:data:`INFEASIBLE_FLOOR`), after a re-solve at
    full tolerance if needed. Other solvers, or ``method="drake"``, go through Drake's
    ``SolveShortestPath`` (``BoundKind.PRIMAL``). ``cutoff``: the caller needs the bound only
    where it lies below this value, so the solve may stop once its certified dual bound
    reaches it (status ``CUTOFF``; the bound is that dual bound, ≥ ``cutoff``, and the flows
    are the iterate's; Clarabel only). ``preprocessing``: Drake's removal of
    edges that lie on no source–target path (one small linear program per edge, on
    graphs with cycles; on acyclic ones, and without it, edges on no source–target walk
    are dropped by reachability).

    Raises:
        InfeasibleProblemError: no path is feasible even in the relaxation (certified).
        SolverError: the solver failed numerically on every retry, or claimed an
            infeasibility that its certificate does not prove.
    """
    if method not in ("conic", "drake"):
        raise InputError(f"method must be 'conic' or 'drake'; got {method!r}.")
    if method == "drake" or choice.name != "clarabel":
        return _solve_drake(graph, source, target, choice, preprocessing)
    start = time.perf_counter()
    relaxation = assemble(graph, source, target, preprocessing)
    if not relaxation.edges:
        raise InfeasibleProblemError("the GCS relaxation is infeasible (no source-target walk through feasible vertices): the goal cannot be reached", status=SolveStatus.INFEASIBLE)
    tolerance = choice.tolerance * ACCURACY
    solution, attempts = _solve_conic(relaxation, choice, tolerance, cutoff=cutoff)
    if solution.status is SolveStatus.CUTOFF:
        certificate = dual_bound(relaxation, solution.z)
        if certificate.bound >= cutoff:
            return _relaxed_solution(graph, relaxation, solution, certificate, start, tolerance, attempts)
        log.info("GCS relaxation stopped at the cutoff %.6g with a certified bound of only %.6g: solved again", cutoff, certificate.bound)
        again, more = _solve_conic(relaxation, choice, tolerance)
        solution, attempts = again, attempts + more
    if solution.status.infeasible:
        floor, extra = _infeasible(relaxation, solution, choice)
        if floor >= INFEASIBLE_FLOOR:
            raise InfeasibleProblemError(
                f"the GCS relaxation is infeasible (certified: no path costs less than {floor:.3g}): the goal cannot be reached",
                status=SolveStatus.INFEASIBLE,
            )
        raise SolverError(f"clarabel claimed the GCS relaxation infeasible ({solution.solver_status}) but its certificate does not prove it", solver="clarabel", status=SolveStatus.INFEASIBLE_INACCURATE)
    if not solution.status.usable:
        log.info("clarabel failed on the GCS relaxation with status %s after %d attempts: solving it through Drake (primal bound)", solution.solver_status, attempts)
        try:
            return _solve_drake(graph, source, target, choice, preprocessing)
        except SolverError:
            raise SolverError(
                f"clarabel failed on the GCS relaxation with status {solution.solver_status} after {attempts} attempts, and through Drake too",
                solver="clarabel", status=solution.status,
            ) from None
    solution, certificate, attempts = _tightened(relaxation, solution, choice, tolerance, attempts)
    if not np.isfinite(certificate.bound):
        raise SolverError("the GCS relaxation's dual iterate certifies no bound (a reduced cost of the wrong sign on an unbounded variable)", solver="clarabel", status=solution.status)
    return _relaxed_solution(graph, relaxation, solution, certificate, start, tolerance, attempts)


def _relaxed_solution(graph: ConvexGraph, relaxation: RelaxationProgram, solution: ConicSolution, certificate, start: float, tolerance: float, attempts: int) -> RelaxedSolution:
    """The :class:`RelaxedSolution` of a conic solve with its dual ``certificate``."""
    flows = dict.fromkeys(graph.edges, 0.0)
    phi = np.clip(np.nan_to_num(solution.x[relaxation.box.phi]), 0.0, 1.0)
    flows.update(zip(relaxation.edges, map(float, phi)))
    elapsed = time.perf_counter() - start
    log.info("GCS relaxation: lower bound %.6g (dual, correction %.1e) in %.2f s (clarabel %s)", certificate.bound, certificate.correction, elapsed, solution.solver_status)
    return RelaxedSolution(
        certificate.bound, flows, solution, elapsed, solution.status, BoundKind.DUAL, solution.primal_objective,
        certificate.dual_objective, certificate.correction, certificate.projection, "clarabel", tolerance, attempts,
    )


def _tightened(relaxation: RelaxationProgram, solution: ConicSolution, choice: SolverChoice, tolerance: float, attempts: int):
    """(solution, certificate, attempts): an inexact ``solution`` solved again with the other
    settings of :data:`_RETRIES` while its dual bound lies more than :data:`RETRY_LOOSENESS`
    below its primal objective, keeping the highest certified bound."""
    certificate = dual_bound(relaxation, solution.z)
    base = _wheel_settings(choice)
    for label, settings in retries_for(base)[1:] if solution.status is SolveStatus.INACCURATE else ():
        if solution.primal_objective - certificate.bound <= RETRY_LOOSENESS * abs(solution.primal_objective):
            break
        again = solve(relaxation.program, tolerance, 400, {**base, **settings}, min(tolerance, FEASIBILITY))
        attempts += 1
        log.info("clarabel stopped short on the GCS relaxation (%s): solved again with %s (%s)", solution.solver_status, label, again.solver_status)
        if again.status.usable:
            second = dual_bound(relaxation, again.z)
            if second.bound >= certificate.bound:
                solution, certificate = again, second
        if solution.status is SolveStatus.OPTIMAL:
            break
    return solution, certificate, attempts


def _solve_drake(graph: ConvexGraph, source: str, target: str, choice: SolverChoice, preprocessing: bool) -> RelaxedSolution:
    """The relaxation through Drake's ``SolveShortestPath`` (bound kind ``PRIMAL``)."""
    start = time.perf_counter()
    result, word, attempts = solve_shortest_path(graph, source, target, choice, preprocessing)
    elapsed = time.perf_counter() - start
    status = drake_status(result)
    if not result.is_success():
        if word in INFEASIBLE_STATUSES:
            raise InfeasibleProblemError(f"the GCS relaxation is infeasible ({choice.name} status {word}): the goal cannot be reached", status=word)
        raise SolverError(f"{choice.name} failed on the GCS relaxation with status {word}{solver_word(result)} after {attempts} attempts", solver=choice.name, status=word)
    flows = {key: float(result.GetSolution(edge.phi())) for key, edge in graph.drake().edges.items()}
    cost = float(result.get_optimal_cost())
    return RelaxedSolution(cost, flows, result, elapsed, status, BoundKind.PRIMAL, cost, solver=choice.name, tolerance=choice.tolerance, attempts=attempts)


def solve_relaxations(
    graphs: list[ConvexGraph],
    source: str,
    target: str,
    choice: SolverChoice,
    threads: int = 2,
    preprocessing: bool = True,
    cutoff: float | None = None,
) -> list[RelaxedSolution | None]:
    """:func:`solve_relaxation` of each graph (with ``cutoff``), ``threads`` at a time (the
    ``clarabel`` wheel and Drake release the GIL while they solve, so threads solve in
    parallel); None where the relaxation is infeasible (certified).

    Raises:
        SolverError: the solver failed numerically on one of the graphs.
    """
    from concurrent.futures import ThreadPoolExecutor

    def one(graph: ConvexGraph) -> RelaxedSolution | None:
        try:
            return solve_relaxation(graph, source, target, choice, preprocessing, cutoff=cutoff)
        except InfeasibleProblemError:
            return None

    with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
        return list(pool.map(one, graphs))


def sample_paths(
    graph: ConvexGraph, source: str, target: str, relaxed: RelaxedSolution, max_paths: int, seed: int = 0
) -> list[tuple[str, ...]]:
    """Up to ``max_paths`` distinct paths drawn from the relaxed flows, most likely first
    (:func:`~contactplan.gcs.sampling.sample_flow_paths`, seeded by ``seed``)."""
    return sample_flow_paths(relaxed.flows, source, target, max_paths, seed)


def restrict(graph: ConvexGraph, path: tuple[str, ...], choice: SolverChoice) -> PathCandidate:
    """Solve the convex restriction of the graph problem to ``path`` (Drake's
    ``SolveConvexRestriction``), retrying numerical failures of Clarabel with the settings
    of :data:`~contactplan.gcs.drake_solve.CLARABEL_RETRIES`; where all of them fail, by the
    other methods of :mod:`~contactplan.gcs.restriction` (the candidate's ``method``); a
    path none of them solves is logged as a warning and keeps status ``NUMERICAL_ERROR``."""
    mirror = graph.drake()
    edges = [mirror.edges[(a, b)] for a, b in zip(path, path[1:])]
    start = time.perf_counter()
    result, _, _ = solve_with_retries(choice, lambda options: mirror.gcs.SolveConvexRestriction(edges, options), False)
    elapsed = time.perf_counter() - start
    status = drake_status(result)
    if result.is_success():
        values = {name: graph.vertex_values(name, result) for name in path}
        return PathCandidate(path, float(result.get_optimal_cost()), values, status, elapsed)
    if status_name(result) in INFEASIBLE_STATUSES or choice.name != "clarabel":
        return PathCandidate(path, float("inf"), {}, status, time.perf_counter() - start)
    from contactplan.gcs.restriction import solve_restriction

    other = solve_restriction(graph, path, choice)
    if np.isfinite(other.cost) or other.status.infeasible:
        log.info("restriction of %s: Drake's Clarabel failed (%s), solved through %s", path, status_name(result), other.method)
        return PathCandidate(path, other.cost, other.values, other.status, time.perf_counter() - start, other.method)
    log.warning("restriction of %s failed numerically in Drake's Clarabel, the clarabel wheel and SCS: the path is dropped", path)
    return PathCandidate(path, float("inf"), {}, SolveStatus.NUMERICAL_ERROR, time.perf_counter() - start, other.method)


def restrict_all(jobs: list[tuple[ConvexGraph, tuple[str, ...]]], choice: SolverChoice, threads: int = 2) -> list[PathCandidate]:
    """:func:`restrict` of each (graph, path), ``threads`` at a time.

    Drake's ``SolveConvexRestriction`` holds the GIL, so each restriction is built as its
    own program (:meth:`ConvexGraph.restriction`, the same program) and Drake's
    ``SolveInParallel`` solves them together. A restriction that fails numerically is
    solved again through the ``clarabel`` wheel (:mod:`~contactplan.gcs.restriction`), and
    where that fails too by :func:`restrict`, with its retries and SCS.
    """
    from pydrake.common import Parallelism
    from pydrake.solvers import SolveInParallel

    if not jobs:
        return []
    built = [graph.restriction(path) for graph, path in jobs]
    options = choice.options()
    solver_id = choice.make().solver_id()
    start = time.perf_counter()
    results = SolveInParallel([p for p, _ in built], [None] * len(built), [options] * len(built), [solver_id] * len(built), Parallelism(max(1, threads)), False)
    share = (time.perf_counter() - start) / len(built)
    out = []
    for (graph, path), (_, xs), result in zip(jobs, built, results):
        status = drake_status(result)
        if result.is_success():
            values = {name: x if x.dtype != object else np.asarray(result.GetSolution(x), dtype=float) for name, x in xs.items()}
            out.append(PathCandidate(path, float(result.get_optimal_cost()), values, status, share))
        elif status_name(result) in INFEASIBLE_STATUSES:
            out.append(PathCandidate(path, float("inf"), {}, status, share))
        else:
            log.info("%s stopped with %s on a restriction; solving it again", choice.name, status_name(result))
            out.append(_restrict_again(graph, path, choice))
    return out


def _restrict_again(graph: ConvexGraph, path: tuple[str, ...], choice: SolverChoice) -> PathCandidate:
    """A restriction that failed numerically in Drake's Clarabel: through the ``clarabel``
    wheel first (one solve where Drake's retries take four), else :func:`restrict`."""
    if choice.name == "clarabel":
        from contactplan.gcs.restriction import solve_restriction

        start = time.perf_counter()
        other = solve_restriction(graph, path, choice, methods=("clarabel-wheel",))
        if np.isfinite(other.cost) or other.status.infeasible:
            return PathCandidate(path, other.cost, other.values, other.status, time.perf_counter() - start, other.method)
    return restrict(graph, path, choice)


def certified_cost(cost: float, status: str) -> float | None:
    """What a restriction solve certifies about its path: its cost, ∞ where the solver
    proved the path infeasible, or None where it failed (nothing is certified)."""
    if np.isfinite(cost):
        return float(cost)
    return np.inf if status in INFEASIBLE_STATUSES else None


@dataclass(frozen=True)
class PathBound:
    """The least convex-restriction cost over every path.

    Attributes:
        lower_bound: min over paths p of the restriction cost R_p, or ``fallback`` where
            that is lower and some restriction failed numerically (an unsolved path is
            not certified by anything but the fallback).
        best_path: the path of the least R_p (None if none was solved).
        paths: paths in the graph.
        solved: paths whose restriction was solved here (the others were ``known``).
        infeasible: paths whose restriction is infeasible (R_p = ∞).
        failed: paths whose restriction failed numerically.
        solve_time_s: wall-clock time of the restrictions solved here.
    """

    lower_bound: float
    best_path: tuple[str, ...] | None
    paths: int
    solved: int
    infeasible: int
    failed: int
    solve_time_s: float


def path_bound(
    graph: ConvexGraph,
    source: str,
    target: str,
    choice: SolverChoice,
    known: dict[tuple[str, ...], float] | None = None,
    fallback: float = -np.inf,
    progress_every: int = 50,
    threads: int = 2,
) -> PathBound:
    """Lower bound min_p R_p over all ``source``–``target`` paths p.

    Every solution follows one path p and costs at least the restriction R_p on it (the
    vertex sets relax the original constraints), so min_p R_p bounds every solution from
    below. It is at least the GCS relaxation's bound, whose feasible set contains every
    restriction's (a path is a 0/1 flow); the gap between the two is what relaxing the
    path choice loses. Costs one restriction per path: use it on graphs with few paths.

    Args:
        known: restriction costs already solved (∞ for infeasible paths, see
            :func:`certified_cost`); not solved again.
        fallback: bound used for a path whose restriction fails numerically (e.g. the
            relaxation's lower bound).
        progress_every: log a progress line every this many restrictions.
        threads: restrictions solved at the same time (:func:`restrict_all`).

    With Clarabel the restrictions run with iterative refinement on (~20 % slower each,
    costs equal to 1e-6), unless ``choice`` sets it.
    """
    known = dict(known or {})
    if choice.name == "clarabel" and not choice.sets("iterative_refinement_enable"):
        # Hundreds of solves per call: without iterative refinement Clarabel's rare
        # "Eigval error" panic, which aborts the process, hit 15 of 80 box-like instances.
        choice = choice.with_option("iterative_refinement_enable", 1)
    paths = all_paths(graph, source, target)
    start = time.perf_counter()
    costs = {path: known[path] for path in paths if path in known}
    todo = [path for path in paths if path not in known]
    solved = failed = 0
    batch = max(1, progress_every or len(todo))
    for first in range(0, len(todo), batch):
        for candidate in restrict_all([(graph, path) for path in todo[first : first + batch]], choice, threads):
            solved += 1
            cost = certified_cost(candidate.cost, candidate.status)
            if cost is None:
                failed += 1
            else:
                costs[candidate.vertices] = cost
        if progress_every:
            log.info("path bound: %d of %d restrictions solved", solved, len(todo))
    finite = {p: c for p, c in costs.items() if np.isfinite(c)}
    best = min(finite, key=finite.get) if finite else None
    bound = finite[best] if best is not None else np.inf
    if failed:
        bound = min(bound, fallback)
    return PathBound(
        float(bound),
        best,
        len(paths),
        solved,
        sum(1 for c in costs.values() if not np.isfinite(c)),
        failed,
        time.perf_counter() - start,
    )
