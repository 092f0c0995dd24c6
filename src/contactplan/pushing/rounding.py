"""Stage 3, round: plans drawn from the relaxation.

Paths are drawn from the relaxed flows of the parts in the order of their bounds
(randomized rounding, :func:`~contactplan.gcs.shortest_path.sample_paths`); on each, the convex
restriction in the plain branch gives a lower bound R_p on the path's cost and a warm start,
and the local NLP on the original program (:mod:`contactplan.pushing.polish`) a plan, which
the independent checker must accept. A path whose restriction costs at least the best plan in
hand cannot hold a cheaper one and is not polished. If no drawn path rounds, more are drawn;
then (``exclusion_rounds``), and while the gap exceeds ``improvement_gap``
(``improvement_rounds``), the relaxation is solved again without the last contacts of the
paths tried, so that the flows move to other contact sequences; a round draws from the
graphs of least bound, so the graphs are solved in the order of their previous bounds only
until those are known (:meth:`_Rounding._ranked`). None of this changes the lower bound.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from contactplan.errors import SolverError
from contactplan.gcs.shortest_path import PathCandidate, restrict_all, sample_paths, solve_relaxations
from contactplan.pushing.bounds import Relaxed
from contactplan.pushing.certificate_terms import status_label
from contactplan.pushing.checker import check_plan
from contactplan.pushing.config import RoundOptions
from contactplan.pushing.graph import SOURCE, TARGET, plain_path
from contactplan.pushing.plan import distance_faces, plan_document, problem_class
from contactplan.pushing.polish import PolishedPath, polish_all
from contactplan.relax.nlp import NlpStatus
from contactplan.relax.solvers import SolverChoice

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Candidate:
    """One path tried, and what came of it.

    Attributes:
        path: vertex names, source and target included.
        restriction_status: solver status of its convex restriction.
        restriction_cost: the restriction's cost (None where it failed).
        nlp_solver, nlp_status, nlp_cost: the local NLP's outcome (None where not run).
        checker_violations: violations the checker found in its plan (None where not checked).
    """

    path: tuple[str, ...]
    restriction_status: str
    restriction_cost: float | None
    nlp_solver: str | None = None
    nlp_status: NlpStatus | None = None
    nlp_cost: float | None = None
    checker_violations: int | None = None

    def to_json(self) -> dict:
        out: dict = {"path": list(self.path), "restriction": self.restriction_status}
        if self.restriction_cost is not None:
            out["restriction_cost"] = self.restriction_cost
        if self.nlp_status is not None:
            out.update(nlp=f"{self.nlp_solver}:{self.nlp_status.value}", nlp_cost=self.nlp_cost)
        if self.checker_violations is not None:
            out["checker_violations"] = self.checker_violations
        return out


@dataclass(frozen=True)
class RoundedPlan:
    """The best plan found: its path's restriction, the polished path and its plan file
    (without a lower bound; the certify stage adds it)."""

    restriction: PathCandidate
    polished: PolishedPath
    document: dict

    @property
    def cost(self) -> float:
        return self.polished.cost


@dataclass(frozen=True)
class Rounded:
    """Stage 3's result.

    Attributes:
        best: the cheapest checker-valid plan (None if no path rounded).
        candidates: every path tried, in order.
        tried: the paths tried (as paths of the plain graphs).
        improvement_rounds: improvement rounds run.
        time_s: wall-clock time of the stage.
    """

    best: RoundedPlan | None
    candidates: tuple[Candidate, ...]
    tried: frozenset[tuple[str, ...]]
    improvement_rounds: int
    time_s: float


def gap(cost: float, lower_bound: float) -> float:
    """(cost − L) / |L|."""
    return (cost - lower_bound) / abs(lower_bound)


class _Rounding:
    """The state of the rounding over its rounds: paths tried, candidates, the best plan."""

    def __init__(self, relaxed: Relaxed, options: RoundOptions, solver: SolverChoice, threads: int, rounded: Rounded | None = None):
        self.relaxed, self.options, self.solver, self.threads = relaxed, options, solver, threads
        self.tried = set(rounded.tried) if rounded else set()
        self.candidates = list(rounded.candidates) if rounded else []
        self.best = rounded.best if rounded else None
        self.floors: list[float] | None = None

    @property
    def gap(self) -> float:
        return gap(self.best.cost, self.relaxed.lower_bound)

    def drawn(self, graph, solution, count: int, seed: int) -> list[tuple[str, ...]]:
        """Up to ``count`` distinct untried paths from ``solution``'s flows, most likely first,
        as paths of the plain graphs (:func:`~contactplan.pushing.graph.plain_path`)."""
        paths = []
        for path in map(plain_path, sample_paths(graph, SOURCE, TARGET, solution, count, seed)):
            if path not in paths and path not in self.tried:
                paths.append(path)
        return paths

    def round_new(self, flows, budget: int, seed: int) -> None:
        """Draw up to ``budget`` untried paths from ``flows`` [(graph, solution)], the first
        graph's first, and round them."""
        paths: list[tuple[str, ...]] = []
        for graph, solution in flows:
            paths += [p for p in self.drawn(graph, solution, budget, seed) if p not in paths]
            if len(paths) >= budget:
                break
        self.round(paths[:budget])

    def round(self, paths: list[tuple[str, ...]], limit: int | None = None) -> None:
        """Restrict, polish and check each path (at most ``limit`` polished, the cheapest
        restrictions first); keep the best valid plan."""
        self.tried.update(paths)
        mg, problem = self.relaxed.graph, self.relaxed.problem
        restricted = sorted(restrict_all([(mg.graph_of(p), p) for p in paths], self.solver, self.threads), key=lambda c: c.cost)
        ceiling = self.best.cost if self.best is not None else float("inf")
        hopeful = [c for c in restricted if np.isfinite(c.cost) and c.cost < ceiling][:limit]
        polished = dict(zip((c.vertices for c in hopeful), polish_all(problem, mg, hopeful, self.options, self.threads, ceiling)))
        records = {}
        for c in restricted:
            result = polished.get(c.vertices)
            ran = result is not None and result.status is not NlpStatus.NOT_SOLVED
            records[c.vertices] = Candidate(
                c.vertices, status_label(c.status), float(c.cost) if np.isfinite(c.cost) else None,
                result.solver if ran else None, result.status if ran else None, result.cost if ran else None,
            )
        for c in sorted(hopeful, key=lambda c: polished[c.vertices].cost):
            result = polished[c.vertices]
            if not result.success or (self.best is not None and result.cost >= self.best.cost):
                break
            certificate = {"problem_class": problem_class(problem), "distance_faces": distance_faces(mg.modes, c.vertices)}
            document = plan_document(problem, mg.modes, result, None, certificate)
            violations = check_plan(document)
            records[c.vertices] = replace(records[c.vertices], checker_violations=len(violations))
            if violations:
                log.warning("path %s: plan fails the checker (%s)", c.vertices, violations[0].message)
                continue
            self.best = RoundedPlan(c, result, document)
            break
        self.candidates += [records[c.vertices] for c in restricted]

    def exclude_tried(self, label: str) -> Iterator[tuple]:
        """Relaxed flows of the plain graphs with the last contact of every path tried so far
        forbidden, (graph, solution) least bound first, solved lazily (:meth:`_ranked`). The
        graphs are left with those contacts forbidden until :meth:`allow_all`."""
        graphs = self.relaxed.graph.graphs
        for path in self.tried:
            for name in [name for name in path if name.startswith("face_")][-1:]:
                for graph in graphs:
                    if name in graph.vertices:
                        graph.forbid_entering(name)
        log.info("rounding: relaxation without the %d contact sequences tried (%s)", len(self.tried), label)
        return self._ranked(graphs)

    def _ranked(self, graphs) -> Iterator[tuple]:
        """(graph, solution) of the feasible ``graphs``, least relaxed bound first, each solved
        only when the ones before it are yielded.

        Forbidding edges only raises a graph's bound, so the bound a graph had before (the
        relax stage's, or the last exclusion's) is a floor F_g under its bound now. The graphs are solved ``threads`` at a time in the order of F_g, and a solved
        graph is yielded once its bound is at most the least F_g of the graphs not solved:
        the order of solving them all, for the graphs a round draws from. Stops where a
        solve fails numerically."""
        if self.floors is None:
            known = self.relaxed.graph_bounds
            self.floors = list(known) if len(known) == len(graphs) else [-math.inf] * len(graphs)
        floors = self.floors
        pending = sorted(range(len(graphs)), key=lambda k: floors[k])
        solved: list[tuple[float, int, object]] = []
        while solved or pending:
            if solved and (not pending or solved[0][0] <= floors[pending[0]]):
                _, k, solution = heapq.heappop(solved)
                yield graphs[k], solution
                continue
            batch, pending = pending[: self.threads], pending[self.threads :]
            try:
                solutions = solve_relaxations([graphs[k] for k in batch], SOURCE, TARGET, self.solver, self.threads, preprocessing=False)
            except SolverError as exc:
                log.warning("a relaxation failed after excluding the paths tried: %s", exc)
                return
            for k, solution in zip(batch, solutions):
                floors[k] = math.inf if solution is None else solution.lower_bound
                if solution is not None:
                    heapq.heappush(solved, (solution.lower_bound, k, solution))

    def allow_all(self) -> None:
        for graph in self.relaxed.graph.graphs:
            graph.allow_all()

    def result(self, improvements: int, started: float) -> Rounded:
        return Rounded(self.best, tuple(self.candidates), frozenset(self.tried), improvements, time.perf_counter() - started)


def round_plan(relaxed: Relaxed, options: RoundOptions, solver: SolverChoice, threads: int) -> Rounded:
    """Round the relaxation (module docstring); ``best`` is None if no path rounded."""
    started = time.perf_counter()
    state = _Rounding(relaxed, options, solver, threads)
    flows = [(p.graph, p.solution) for p in relaxed.ranked]
    budgets = [options.num_paths, 4 * options.num_paths] + [options.num_paths] * options.exclusion_rounds
    improvements = 0
    try:
        for index, budget in enumerate(budgets):
            if index >= 2 and not (flows := _nonempty(state.exclude_tried(f"exclusion {index - 1}"))):
                break
            log.info("rounding: sampling up to %d paths (round %d)", budget, index + 1)
            state.round_new(flows, budget, options.seed + index)
            if state.best is not None:
                break
        while state.best is not None and improvements < options.improvement_rounds and state.gap > options.improvement_gap:
            improvements += 1
            log.info("rounding: gap %.1f %% > %.1f %%, looking for a cheaper plan", 100 * state.gap, 100 * options.improvement_gap)
            if not (flows := _nonempty(state.exclude_tried(f"improvement {improvements}"))):
                break
            state.round_new(flows, options.num_paths, options.seed + len(budgets) + improvements)
    finally:
        state.allow_all()
    return state.result(improvements, started)


def _nonempty(flows: Iterator[tuple]) -> Iterator[tuple] | None:
    """``flows``, or None (with a warning) if it yields nothing."""
    first = next(flows, None)
    if first is None:
        log.warning("no relaxation left after excluding the paths tried")
        return None
    return itertools.chain([first], flows)


def sweep(relaxed: Relaxed, rounded: Rounded, options: RoundOptions, solver: SolverChoice, threads: int) -> tuple[Rounded, int]:
    """Round the likeliest untried path of every part of ``relaxed`` whose bound lies below
    the cost U of the plan in hand; returns (``rounded`` with them, the paths swept).

    A part with L_b ≥ U holds no cheaper plan, nor does a path whose restriction costs at
    least U; of the rest, the ``num_paths`` cheapest restrictions are polished."""
    state = _Rounding(relaxed, options, solver, threads, rounded)
    ceiling = rounded.best.cost
    paths: list[tuple[str, ...]] = []
    for p in relaxed.ranked:
        if p.bound >= ceiling:
            continue
        paths += [q for q in state.drawn(p.graph, p.solution, options.num_paths, options.seed) if q not in paths][:1]
    log.info("rounding: the likeliest untried path of %d parts below the plan's cost %.5g", len(paths), ceiling)
    state.round(paths, limit=options.num_paths)
    return Rounded(state.best, tuple(state.candidates), frozenset(state.tried), rounded.improvement_rounds, rounded.time_s), len(paths)
