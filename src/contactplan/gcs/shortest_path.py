"""Convex relaxation of the shortest path problem, path sampling and restriction.

The relaxation replaces each binary edge variable by a flow φ_e ∈ [0, 1] and each
vertex constraint x ∈ X by its perspective z ∈ φ X; its optimum is a certified lower
bound on every path's cost. Paths are drawn from the flows (randomized rounding,
Drake's ``SamplePaths``); on each path the *convex restriction* fixes the binaries and
solves the remaining convex program. On a small acyclic graph the restrictions of *all*
paths give the tightest bound the vertex sets allow (:func:`path_bound`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from contactplan.errors import InfeasibleProblemError, InputError, SolverError
from contactplan.gcs.graph import ConvexGraph
from contactplan.relax.solvers import INFEASIBLE_STATUSES, SolverChoice, status_name

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RelaxedSolution:
    """Solution of the GCS convex relaxation.

    Attributes:
        lower_bound: optimal cost of the relaxation.
        flows: flow φ_e of every edge, keyed by (u, v) names.
        result: the pydrake result (for vertex values and path sampling).
        solve_time_s: wall-clock time of the solve.
        status: solver status.
    """

    lower_bound: float
    flows: dict[tuple[str, str], float]
    result: object
    solve_time_s: float
    status: str


@dataclass(frozen=True)
class PathCandidate:
    """A source-target path and its convex restriction.

    Attributes:
        vertices: vertex names in path order, source and target included.
        cost: optimal cost of the restriction (inf if it failed).
        values: {vertex name: values of the vertex program's variables}.
        status: solver status of the restriction.
        solve_time_s: wall-clock time of the restriction solve.
    """

    vertices: tuple[str, ...]
    cost: float
    values: dict[str, np.ndarray]
    status: str
    solve_time_s: float


def _solver_options(choice: SolverChoice):
    """Solver options for ``choice``. Clarabel keeps its own default of iterative refinement
    of the KKT solves: without it the GCS programs ran 25 % faster, but Clarabel 0.11.1
    (bundled with Drake) then panics in its PSD cone ("Eigval error") and aborts the process
    on some machines, e.g. on 1 of 83 triangle restrictions of the test suite on an
    AVX-512 Xeon."""
    return choice.options()


def _options(choice: SolverChoice, max_paths: int = 0, seed: int = 0):
    """GCS options for ``choice`` (solver options of :func:`_solver_options`)."""
    from pydrake.geometry.optimization import GraphOfConvexSetsOptions

    options = GraphOfConvexSetsOptions()
    options.convex_relaxation = True
    options.preprocessing = True
    options.max_rounded_paths = 0
    options.solver = choice.make()
    options.solver_options = _solver_options(choice)
    options.max_rounding_trials = max(100, 20 * max_paths)
    options.rounding_seed = seed
    options.flow_tolerance = 1e-5
    return options


def _solver_status(result) -> str:
    """The solver's own status word, when its details expose one (e.g. Clarabel)."""
    try:
        return f" ({result.get_solver_details().status})"
    except (AttributeError, RuntimeError, TypeError):
        return ""


# Clarabel occasionally stops with NumericalError on these problems; each of these
# settings (measured on the failing instances) lets it through. They are tried in order.
_CLARABEL_RETRIES = (
    ("iterative refinement", {"iterative_refinement_enable": 1}, True),
    ("more static regularization", {"iterative_refinement_enable": 1, "static_regularization_constant": 1e-7}, True),
    ("no equilibration", {"iterative_refinement_enable": 1, "equilibrate_enable": 0}, True),
    ("no GCS preprocessing", {"iterative_refinement_enable": 1}, False),
)


def _solve_with_retries(choice: SolverChoice, solve, preprocessing: bool = True):
    """``solve(options)`` with the default settings, then with each of ``_CLARABEL_RETRIES``
    (Clarabel only) until it succeeds or proves infeasibility; returns (result, status, attempts).

    Without ``preprocessing`` the retry that only drops Drake's preprocessing is skipped.
    """
    from pydrake.solvers import ClarabelSolver

    retries = [("default settings", {}, True)] + (list(_CLARABEL_RETRIES) if choice.name == "clarabel" else [])
    if not preprocessing:
        retries = [r for r in retries if r[2]]
    for label, settings, preprocess in retries:
        options = _options(choice)
        options.preprocessing = preprocess and preprocessing
        for key, value in settings.items():
            options.solver_options.SetOption(ClarabelSolver.id(), key, value)
        result = solve(options)
        status = status_name(result)
        if result.is_success() or status in INFEASIBLE_STATUSES:
            break
        log.info("%s stopped with %s%s under %s", choice.name, status, _solver_status(result), label)
    return result, status, len(retries)


def solve_relaxation(
    graph: ConvexGraph, source: str, target: str, choice: SolverChoice, preprocessing: bool = True
) -> RelaxedSolution:
    """Solve the GCS convex relaxation from ``source`` to ``target``.

    A numerical failure of Clarabel is retried with the settings of ``_CLARABEL_RETRIES``.
    ``preprocessing`` (Drake's removal of edges on no source-target path) costs one small
    program per edge; it is useless on a graph where every edge lies on such a path.

    Raises:
        InfeasibleProblemError: no path is feasible even in the relaxation (e.g. the
            goal cannot be reached).
        SolverError: the conic solver failed numerically on every retry.
    """
    start = time.perf_counter()
    result, status, attempts = _solve_with_retries(
        choice, lambda options: graph.gcs.SolveShortestPath(graph.vertices[source], graph.vertices[target], options), preprocessing
    )
    elapsed = time.perf_counter() - start
    if not result.is_success():
        if status in INFEASIBLE_STATUSES:
            raise InfeasibleProblemError(
                f"the GCS relaxation is infeasible ({choice.name} status {status}): the goal cannot be reached",
                status=status,
            )
        raise SolverError(
            f"{choice.name} failed on the GCS relaxation with status {status}{_solver_status(result)} "
            f"after {attempts} attempts",
            solver=choice.name,
            status=status,
        )
    flows = {key: float(result.GetSolution(edge.phi())) for key, edge in graph.edges.items()}
    log.info("GCS relaxation: lower bound %.5g in %.2f s (%s)", result.get_optimal_cost(), elapsed, choice.name)
    return RelaxedSolution(float(result.get_optimal_cost()), flows, result, elapsed, status)


def solve_relaxations(
    graphs: list[ConvexGraph], source: str, target: str, choice: SolverChoice, threads: int = 2, preprocessing: bool = True
) -> list[RelaxedSolution | None]:
    """:func:`solve_relaxation` of each graph, ``threads`` at a time (Drake releases the
    GIL while the solver runs, so threads solve in parallel); None where the relaxation
    is infeasible.

    Raises:
        SolverError: the solver failed numerically on one of the graphs.
    """
    from concurrent.futures import ThreadPoolExecutor

    def solve(graph: ConvexGraph) -> RelaxedSolution | None:
        try:
            return solve_relaxation(graph, source, target, choice, preprocessing)
        except InfeasibleProblemError:
            return None

    with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
        return list(pool.map(solve, graphs))


def sample_paths(
    graph: ConvexGraph, source: str, target: str, relaxed: RelaxedSolution, max_paths: int, seed: int = 0
) -> list[tuple[str, ...]]:
    """Up to ``max_paths`` distinct paths drawn from the relaxed flows (most likely first)."""
    options = _options(SolverChoice(), max_paths, seed)
    options.max_rounded_paths = max_paths
    paths = graph.gcs.SamplePaths(graph.vertices[source], graph.vertices[target], relaxed.result, options)
    named = []
    for edges in paths:
        names = [edges[0].u().name()] + [e.v().name() for e in edges]
        named.append(tuple(names))
    weight = {p: np.prod([relaxed.flows[(a, b)] for a, b in zip(p, p[1:])]) for p in named}
    return sorted(named, key=lambda p: -weight[p])


def restrict(graph: ConvexGraph, path: tuple[str, ...], choice: SolverChoice) -> PathCandidate:
    """Solve the convex restriction of the graph problem to ``path``.

    A numerical failure of Clarabel is retried with the solver settings of ``_CLARABEL_RETRIES``.
    """
    edges = [graph.edges[(a, b)] for a, b in zip(path, path[1:])]
    start = time.perf_counter()
    result, status, _ = _solve_with_retries(choice, lambda options: graph.gcs.SolveConvexRestriction(edges, options), False)
    elapsed = time.perf_counter() - start
    if not result.is_success():
        return PathCandidate(path, float("inf"), {}, status, elapsed)
    values = {name: graph.vertex_values(name, result) for name in path}
    return PathCandidate(path, float(result.get_optimal_cost()), values, status, elapsed)


def restrict_all(jobs: list[tuple[ConvexGraph, tuple[str, ...]]], choice: SolverChoice, threads: int = 2) -> list[PathCandidate]:
    """:func:`restrict` of each (graph, path), ``threads`` at a time.

    Drake's ``SolveConvexRestriction`` holds the GIL, so restrictions solved through it run
    one after the other; here each restriction is its own program
    (:meth:`ConvexGraph.restriction`, the same program) and Drake's ``SolveInParallel``
    solves them together. A restriction that fails numerically is solved again by
    :func:`restrict`, with its retries.
    """
    from pydrake.common import Parallelism
    from pydrake.solvers import SolveInParallel

    if not jobs:
        return []
    built = [graph.restriction(path) for graph, path in jobs]
    options = _solver_options(choice)
    solver_id = choice.make().solver_id()
    start = time.perf_counter()
    results = SolveInParallel([p for p, _ in built], [None] * len(built), [options] * len(built), [solver_id] * len(built), Parallelism(max(1, threads)), False)
    share = (time.perf_counter() - start) / len(built)
    out = []
    for (graph, path), (_, xs), result in zip(jobs, built, results):
        status = status_name(result)
        if result.is_success():
            values = {name: x if x.dtype != object else np.asarray(result.GetSolution(x), dtype=float) for name, x in xs.items()}
            out.append(PathCandidate(path, float(result.get_optimal_cost()), values, status, share))
        elif status in INFEASIBLE_STATUSES:
            out.append(PathCandidate(path, float("inf"), {}, status, share))
        else:
            log.info("%s stopped with %s on a restriction; solving it again with retries", choice.name, status)
            out.append(restrict(graph, path, choice))
    return out


def certified_cost(cost: float, status: str) -> float | None:
    """What a restriction solve certifies about its path: its cost, ∞ where the solver
    proved the path infeasible, or None where it failed (nothing is certified)."""
    if np.isfinite(cost):
        return float(cost)
    return np.inf if status in INFEASIBLE_STATUSES else None


def _successors(graph: ConvexGraph) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for u, v in graph.edges:
        out.setdefault(u, []).append(v)
    return out


def count_paths(graph: ConvexGraph, source: str, target: str) -> int:
    """Number of ``source``–``target`` paths (dynamic programming over the edges).

    Raises:
        InputError: a cycle is reachable from ``source`` (paths are then unbounded).
    """
    out = _successors(graph)
    counts: dict[str, int] = {}
    active: set[str] = set()

    def count(u: str) -> int:
        if u == target:
            return 1
        if u in counts:
            return counts[u]
        if u in active:
            raise InputError(f"the graph has a cycle through {u!r}: its paths cannot be enumerated")
        active.add(u)
        counts[u] = sum(count(v) for v in out.get(u, ()))
        active.discard(u)
        return counts[u]

    return count(source)


def all_paths(graph: ConvexGraph, source: str, target: str) -> list[tuple[str, ...]]:
    """Every ``source``–``target`` path of an acyclic graph (depth first, in edge order)."""
    count_paths(graph, source, target)  # rejects cycles
    out = _successors(graph)
    paths: list[tuple[str, ...]] = []
    stack: list[tuple[str, tuple[str, ...]]] = [(source, (source,))]
    while stack:
        u, prefix = stack.pop()
        if u == target:
            paths.append(prefix)
            continue
        stack.extend((v, prefix + (v,)) for v in reversed(out.get(u, [])))
    return paths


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
