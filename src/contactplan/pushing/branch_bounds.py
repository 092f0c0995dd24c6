"""The lower bound of a tree relaxed in branches, with localizing where it decides the bound.

The tree's paths split among its branches (:func:`~contactplan.pushing.graph.build_branches`),
so the least branch bound min_b L_b certifies every plan. Localizing the contact point
(:mod:`contactplan.relax.localizing`) raises each L_b, at 2–3 times the solve time. Only the
least bound counts, so the branches are first relaxed without it (screened, at a looser
tolerance), then localized in the order of their bounds, ``relaxation_threads`` at a time,
until the least bound is a localized branch's:

    L = min_b L_b^loc   where   L_b ≤ L_b^loc  for every branch b,

so once the least localized bound is at most every other branch's L_b, no other branch can
hold a localized bound below it: the result is the bound of localizing every branch, for
the cost of the few branches whose plain bound lies below it (box 0–3 and 13: 1–2 of 16).
With ``localize_split`` a branch is localized as one part per whole contact sequence it
holds, which is tighter still (a flow cannot split between those sequences either).
:func:`refine_branches` does the same afterwards, on a relaxation already localized by
branches, and also splits the slider's heading at the joints of each sequence into arcs
(a disjunction, one copy of the joint's face vertex per arc); the planner calls it only
where the plan's gap is large (``refine_gap``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace

from contactplan.errors import InputError, SolverError
from contactplan.gcs.graph import ConvexGraph
from contactplan.gcs.shortest_path import RelaxedSolution, solve_relaxations
from contactplan.pushing.graph import SOURCE, TARGET, BranchBuilder, ModeGraph, branch_label, localized_variables
from contactplan.pushing.problem import PushingProblem

log = logging.getLogger(__name__)


@dataclass
class RelaxedBranch:
    """The paths whose contact sequence starts with ``prefix`` (is exactly it, ``exact``),
    and their relaxation.

    Attributes:
        prefix, exact: the contact sequence (see :func:`~contactplan.pushing.graph.build_branches`).
        graph: the graph relaxed.
        solution: its relaxed solution, None where infeasible.
        localized: whether ``graph`` is localized.
        sectors: arcs of the heading its joints are split into (1: none).
    """

    prefix: tuple[int, ...]
    exact: bool
    graph: ConvexGraph
    solution: RelaxedSolution | None
    localized: bool = False
    sectors: int = 1

    @property
    def bound(self) -> float:
        """L_b (inf where infeasible)."""
        return math.inf if self.solution is None else self.solution.lower_bound

    @property
    def label(self) -> str:
        """See :func:`~contactplan.pushing.graph.branch_label`."""
        return branch_label(self.prefix, self.exact)


@dataclass
class BranchRelaxation:
    """The relaxed parts of one tree: the branches, where one was localized its localized
    parts instead (together they hold every path of the tree once).

    Attributes:
        parts: the relaxed parts.
        localize: the localized face-mode variables.
        builder: the builder of the localized parts (None where every branch was
            localized up front).
    """

    parts: list[RelaxedBranch]
    localize: tuple[str, ...] = ()
    builder: BranchBuilder | None = None


SCREENING_SLACK = 10.0
"""A bound screened at tolerance ε counts as L_b (1 − 10 ε): at ε = 1e-4 the plain bounds of
112 branches (box 0–5, sugar box 20, 21, T 100) came out at most 4.3e-4 above the ones at the
default 1e-6 (and up to 8.6e-3 below), in 17 % less time over all of them."""


def relax_branches(problem: PushingProblem, branches: list[ModeGraph], depth: int, split: bool = False) -> BranchRelaxation:
    """Relax every branch, localizing those that hold the least bound (see the module
    docstring); ``branches`` are plain (not localized) when ``localize_lazily``. With
    ``split``, a branch is localized as one part per whole contact sequence it holds.

    Without localizing to do, the branches are solved at the solver's tolerance and their
    bounds are final. Otherwise they are screened at ``screening_tolerance``: a screened
    bound only ranks its branch and, lowered by :data:`SCREENING_SLACK`, certifies it if it
    is never localized. A batch whose localized relaxation fails numerically keeps its
    screened bounds and is not tried again.

    Raises:
        SolverError: the plain relaxation of a branch failed numerically.
    """
    cfg = problem.config
    graphs = [b.graph for b in branches]
    lazily = cfg.localize_lazily and not branches[0].localize and localized_variables(cfg, depth)
    if not lazily:
        solutions = solve_relaxations(graphs, SOURCE, TARGET, cfg.solver, cfg.relaxation_threads, preprocessing=False)
        parts = [RelaxedBranch(*b.branch, b.graph, s, bool(b.localize)) for b, s in zip(branches, solutions)]
        return BranchRelaxation(parts, branches[0].localize)
    tolerance = max(cfg.solver.tolerance, cfg.screening_tolerance)
    screened = solve_relaxations(graphs, SOURCE, TARGET, replace(cfg.solver, tolerance=tolerance), cfg.relaxation_threads, preprocessing=False)
    slack = SCREENING_SLACK * tolerance
    parts = [
        RelaxedBranch(*b.branch, b.graph, None if s is None else replace(s, lower_bound=s.lower_bound - slack * abs(s.lower_bound)))
        for b, s in zip(branches, screened)
    ]
    builder = BranchBuilder(problem, depth)
    return _localize_least(problem, BranchRelaxation(parts, builder.localize, builder), split)


def refine_branches(problem: PushingProblem, relaxation: BranchRelaxation, sectors: int = 1) -> BranchRelaxation:
    """Localize the parts holding the least bound of a lazily localized ``relaxation`` per
    whole contact sequence (as with ``localize_split``), with ``sectors`` arcs of the
    heading at the joints (:meth:`~contactplan.pushing.graph.BranchBuilder.build`), until
    the least bound is such a part's. Each part's bound only rises, so the least bound
    does too.

    Raises:
        InputError: ``relaxation`` was localized up front (it has no builder).
    """
    if relaxation.builder is None:
        raise InputError("only a lazily localized relaxation of branches can be refined")
    return _localize_least(problem, relaxation, split=True, sectors=sectors)


def _localize_least(problem: PushingProblem, result: BranchRelaxation, split: bool, sectors: int = 1) -> BranchRelaxation:
    """Localize the parts holding the least bound of ``result`` until it is a localized one
    (with ``split``: a localized whole contact sequence; with ``sectors``: of that many
    heading arcs)."""
    cfg = problem.config
    builder = result.builder
    started = time.perf_counter()
    tried: set[tuple[tuple[int, ...], bool]] = set()
    threads = max(1, cfg.relaxation_threads)

    def done(part: RelaxedBranch) -> bool:
        # A single contact has no joint: its part is the same with heading arcs or without.
        jointless = part.exact and len(part.prefix) == 1
        if not part.localized or (part.sectors < sectors and not jointless):
            return False
        return not split or builder.sequences_of(part.prefix, part.exact) == [(part.prefix, part.exact)]

    while True:
        parts = sorted(result.parts, key=lambda p: p.bound)
        least = parts[0]
        if done(least) or (least.prefix, least.exact) in tried or math.isinf(least.bound):
            break
        # The least part, and the next ones while a thread is free: refined together.
        limit = min((p.bound for p in parts if done(p) or (p.prefix, p.exact) in tried), default=math.inf)
        batch, sequences = [], []
        for part in parts:
            if len(sequences) >= threads or done(part) or (part.prefix, part.exact) in tried or part.bound >= limit:
                break
            batch.append(part)
            sequences += builder.sequences_of(part.prefix, part.exact) if split else [(part.prefix, part.exact)]
        tried.update((p.prefix, p.exact) for p in batch)
        graphs = [builder.build(*sequence, sectors=sectors).graph for sequence in sequences]
        labels = [p.label for p in batch]
        try:
            solutions = solve_relaxations(graphs, SOURCE, TARGET, cfg.solver, cfg.relaxation_threads, preprocessing=False)
        except SolverError as exc:
            log.warning("localizing branches %s failed (%s): their bounds stay", labels, exc)
            continue
        localized = [RelaxedBranch(*sequence, graph, solution, True, sectors) for sequence, graph, solution in zip(sequences, graphs, solutions)]
        result.parts = [p for p in result.parts if all(p is not b for b in batch)] + localized
        log.info("branches %s localized: least bound %.5g", labels, min(p.bound for p in localized))
    log.info(
        "%d parts localized in %.2f s; least bound %.5g",
        sum(p.localized for p in result.parts),
        time.perf_counter() - started,
        min(p.bound for p in result.parts),
    )
    return result
