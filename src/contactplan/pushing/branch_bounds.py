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
from dataclasses import dataclass, field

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


def localize_least(problem: PushingProblem, branches: list[ModeGraph], solutions: list[RelaxedSolution | None], depth: int) -> BranchRelaxation:
    """Localize the branches holding the least bound until it is a localized one (see the
    module docstring). ``solutions``: the branches' plain relaxations; ``depth``: their
    branch depth. A batch whose localized relaxation fails numerically keeps its plain
    bounds (valid, only lower) and is not tried again.
    """
    cfg = problem.config
    started = time.perf_counter()
    builder = BranchBuilder(problem, depth)
    result = BranchRelaxation(list(solutions), [b.graph for b in branches], [False] * len(branches), builder.localize)
    if not builder.localize:
        return result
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
            log.warning("localized branches %s failed (%s): their plain bounds stay", [branches[k].branch_label for k in batch], exc)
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
