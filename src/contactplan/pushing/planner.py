"""The planar pushing planner: build → relax → round → refine → certify.

1. :func:`~contactplan.pushing.build.build`: the tree of contact histories, as branches by
   their first contacts, every face mode's QCQP relaxed to a spectrahedron.
2. :func:`~contactplan.pushing.bounds.relax`: the GCS convex relaxation of each branch; the
   least branch bound L bounds every plan (the contact point localized where it decides L).
3. :func:`~contactplan.pushing.rounding.round_plan`: paths drawn from the relaxed flows, the
   convex restriction on each, a local NLP on the original program from it; the cheapest
   plan the independent checker accepts.
4. :func:`~contactplan.pushing.refine.refine`: where the gap is large, a tighter L and a sweep
   of the parts that may hold a cheaper plan.
5. :func:`~contactplan.pushing.certify.certify`: the final bound (optionally the path bound),
   what it certifies, and the plan file.

Each stage is a function of the previous stage's result and its own options
(:mod:`contactplan.pushing.config`); :meth:`PushingPlanner.plan` runs them in order.
"""

from __future__ import annotations

import logging
import time
from collections import Counter

from contactplan.errors import SolverError
from contactplan.pushing.bounds import relax
from contactplan.pushing.build import build
from contactplan.pushing.certify import certify
from contactplan.pushing.problem import PushingProblem
from contactplan.pushing.refine import refine
from contactplan.pushing.result import PlanResult, StageTimes, plan_result
from contactplan.pushing.rounding import Rounded, round_plan
from contactplan.pushing.size import check_size

log = logging.getLogger(__name__)


def _no_plan(rounded: Rounded, solver: str) -> SolverError:
    outcomes = Counter(
        f"{c.nlp_solver}:{c.nlp_status.value}" if c.nlp_status is not None else f"restriction:{c.restriction_status}" for c in rounded.candidates
    )
    return SolverError(
        f"no rounded path gave a valid plan ({len(rounded.tried)} paths tried; outcomes "
        + ", ".join(f"{k} ×{n}" for k, n in outcomes.most_common())
        + ")",
        solver=solver,
        status="rounding_failed",
    )


class PushingPlanner:
    """Plans a push for a :class:`PushingProblem` (see the module docstring).

    Example:
        >>> result = PushingPlanner().plan(problem)     # doctest: +SKIP
        >>> result.lower_bound, result.cost, result.gap  # doctest: +SKIP
    """

    def plan(self, problem: PushingProblem) -> PlanResult:
        """Return the best checker-valid plan found, certified by a lower bound.

        Raises:
            InputError: the graph's estimated size exceeds ``config.build.limits``, or the
                problem cannot be built (no touchable face, a pusher end in no
                collision-free region).
            InfeasibleProblemError: the relaxation proves the goal unreachable.
            SolverError: the relaxation failed, or no rounded path gave a valid plan.
        """
        cfg = problem.config
        started = time.perf_counter()
        estimate = check_size(problem, cfg.build)
        log.info("[1/5] build: the mode graph of slider %r: %s", problem.slider.name, estimate.describe())
        built = build(problem, cfg.build, estimate)
        log.info("[2/5] relax: %d vertices, %d edges, %d branches", built.size.vertices, built.size.edges, built.size.branches)
        relaxed = relax(built, cfg.relax, cfg.solver, cfg.threads)
        log.info("[3/5] round: lower bound %.5g", relaxed.lower_bound)
        rounded = round_plan(relaxed, cfg.round, cfg.solver, cfg.threads)
        if rounded.best is None:
            raise _no_plan(rounded, cfg.round.nlp_solver)
        log.info("[4/5] refine: plan %.5g", rounded.best.cost)
        refined = refine(relaxed, rounded, cfg.refine, cfg.round, cfg.solver, cfg.threads)
        log.info("[5/5] certify")
        certified = certify(refined, cfg.certify, cfg.solver, cfg.threads)
        times = StageTimes(built.time_s, relaxed.time_s, rounded.time_s, refined.time_s, certified.time_s, time.perf_counter() - started)
        result = plan_result(built, refined, certified, times)
        log.info(
            "plan: cost %.4g, lower bound %.4g (%s), gap %.2f %%, modes %s",
            result.cost, result.lower_bound, result.bound_kind.value, 100 * result.gap, [m for m in result.modes if m.startswith("face")],
        )
        return result
