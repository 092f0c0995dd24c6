"""The lower bound of a tree relaxed in branches, with localizing where it decides the bound.

The tree's paths split among its branches (:func:`~contactplan.pushing.graph.build_branches`),
so the least branch bound min_b L_b certifies every plan. Localizing the contact point
(:mod:`contactplan.relax.localizing`) raises each L_b, at 2–4 times the solve time. Only the
least bound counts, so the branches are first relaxed without it, then localized in the
order of their bounds, ``relaxation_threads`` at a time, until the least bound is a
localized branch's:

    L = min_b L_b^loc   where   L_b ≤ L_b^loc  for every branch b,

so once min over the localized branches is at most every other branch's L_b, no other
branch can hold a localized bound below it: the result is the bound of localizing every
branch, for the cost of the few branches whose plain bound lies below it. Box 1–3 and 13
(16 branches): 1–2 branches localized; the T (64 branches): the same bound as localizing
all of them (see benchmarks/RESULTS.md).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace

from contactplan.errors import SolverError
from contactplan.gcs.graph import ConvexGraph
from contactplan.gcs.shortest_path import RelaxedSolution, solve_relaxations
from contactplan.pushing.graph import SOURCE, TARGET, BranchBuilder, ModeGraph
from contactplan.pushing.problem import PushingProblem

log = logging.getLogger(__name__)


@dataclass
class BranchRelaxation:
    """The relaxed branches of one tree.

    Attributes:
        solutions: per branch, its relaxed solution (localized where ``localized``), None
            where the relaxation is infeasible.
        graphs: per branch, the graph ``solutions`` belong to (the localized copy where
            ``localized``, else the branch's own graph).
        localized: per branch, whether its bound is the localized one.
        localize: the localized face-mode variables.
        localize_time_s: time spent building and solving the localized branches.
    """

    solutions: list[RelaxedSolution | None]
    graphs: list[ConvexGraph]
    localized: list[bool] = field(default_factory=list)
    localize: tuple[str, ...] = ()
    localize_time_s: float = 0.0

    def bound(self, k: int) -> float:
        """L_b of branch ``k`` (inf where infeasible)."""
        solution = self.solutions[k]
        return math.inf if solution is None else solution.lower_bound


SCREENING_SLACK = 10.0
"""A bound screened at tolerance ε counts as L_b (1 − 10 ε): at ε = 1e-4 the plain bounds of
box 1 and 5 came out up to 4e-4 above the ones at the default 1e-6, in 30 % less time."""


def relax_branches(problem: PushingProblem, branches: list[ModeGraph], depth: int) -> BranchRelaxation:
    """Relax every branch, localizing those that hold the least bound (see the module
    docstring); ``branches`` are plain (not localized) when ``localize_lazily``.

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
    builder = BranchBuilder(problem, depth) if cfg.localize_lazily and not branches[0].localize else None
    if builder is None or not builder.localize:
        solutions = solve_relaxations(graphs, SOURCE, TARGET, cfg.solver, cfg.relaxation_threads, preprocessing=False)
        return BranchRelaxation(solutions, graphs, [bool(b.localize) for b in branches], branches[0].localize)
    tolerance = max(cfg.solver.tolerance, cfg.screening_tolerance)
    screened = solve_relaxations(graphs, SOURCE, TARGET, replace(cfg.solver, tolerance=tolerance), cfg.relaxation_threads, preprocessing=False)
    slack = SCREENING_SLACK * tolerance
    solutions = [None if s is None else replace(s, lower_bound=s.lower_bound - slack * abs(s.lower_bound)) for s in screened]
    return _localize_least(problem, builder, branches, BranchRelaxation(solutions, graphs, [False] * len(branches), builder.localize))


def _localize_least(problem: PushingProblem, builder: BranchBuilder, branches: list[ModeGraph], result: BranchRelaxation) -> BranchRelaxation:
    """Localize the branches holding the least bound of ``result`` until it is a localized one."""
    cfg = problem.config
    started = time.perf_counter()
    n = len(branches)
    tried = [False] * n
    while True:
        order = sorted(range(n), key=result.bound)
        if tried[order[0]] or math.isinf(result.bound(order[0])):
            break
        limit = min((result.bound(k) for k in range(n) if tried[k]), default=math.inf)
        batch = [k for k in order if not tried[k] and result.bound(k) < limit][: max(1, cfg.relaxation_threads)]
        graphs = [builder.build(*branches[k].branch).graph for k in batch]
        for k in batch:
            tried[k] = True
        try:
            localized = solve_relaxations(graphs, SOURCE, TARGET, cfg.solver, cfg.relaxation_threads, preprocessing=False)
        except SolverError as exc:
            log.warning("localized branches %s failed (%s): their screened bounds stay", [branches[k].branch_label for k in batch], exc)
            continue
        for k, graph, solution in zip(batch, graphs, localized):
            result.solutions[k], result.graphs[k], result.localized[k] = solution, graph, True
            log.info("branch %s localized: bound %.5g", branches[k].branch_label, result.bound(k))
    result.localize_time_s = time.perf_counter() - started
    log.info(
        "%d of %d branches localized in %.2f s; least bound %.5g",
        sum(result.localized),
        n,
        result.localize_time_s,
        min(result.bound(k) for k in range(n)),
    )
    return result
