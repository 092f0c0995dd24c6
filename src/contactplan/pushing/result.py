"""The result of the pushing planner: the plan file, and what was found on the way."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import Enum
from types import MappingProxyType
from typing import Mapping

import numpy as np

from contactplan.pushing.build import Built, GraphSize
from contactplan.pushing.certificate_terms import BoundKind
from contactplan.pushing.certify import Certified
from contactplan.pushing.graph import ModeGraph
from contactplan.pushing.plan import Plan
from contactplan.pushing.refine import Refined
from contactplan.pushing.rounding import Candidate
from contactplan.relax.tightness import moment_eigenvalue_ratios, quadratic_equality_violations


class PlanStatus(Enum):
    """``SOLVED``: a checker-valid plan with a lower bound valid at any solver tolerance, every
    solve behind it exact. ``SOLVED_INACCURATE``: a checker-valid plan whose bound is flagged
    (``certificate.flags``: valid only to the solver's tolerance, or an inexact solve)."""

    SOLVED = "solved"
    SOLVED_INACCURATE = "solved_inaccurate"


@dataclass(frozen=True)
class StageTimes:
    """Wall-clock seconds per stage, and in total."""

    build: float
    relax: float
    round: float
    refine: float
    certify: float
    total: float

    def to_json(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class PlanResult(Plan):
    """A plan (:class:`~contactplan.pushing.plan.Plan`: the plan file and its accessors
    ``lower_bound``, ``cost``, ``gap``, ``modes``, ``knots``, ``stats``, ``save``) and how it
    was found.

    Attributes:
        status: see :class:`PlanStatus`.
        bound_kind: how the lower bound was obtained.
        times: per-stage times.
        candidates: every path tried by the rounding, in order.
        solver_statuses: solver statuses of the relaxed parts, the plan's restriction and NLP.
        flags: what limits the certificate (empty for :attr:`PlanStatus.SOLVED`).
        size: the graph's size, as built.
    """

    status: PlanStatus
    bound_kind: BoundKind
    times: StageTimes
    candidates: tuple[Candidate, ...]
    solver_statuses: Mapping[str, object]
    flags: tuple[str, ...]
    size: GraphSize

    def __post_init__(self) -> None:
        object.__setattr__(self, "solver_statuses", MappingProxyType(dict(self.solver_statuses)))

    @property
    def gap_variable(self) -> float | None:
        """The gap with the constant cost terms removed from cost and bound (PLAN_FORMAT.md)."""
        return self.document["certificate"]["gap_variable"]

    @property
    def certificate(self) -> dict:
        return dict(self.document["certificate"])


def tightness(mg: ModeGraph, restriction) -> dict:
    """λ₂/λ₁ of every moment block and the worst violation of each family of quadratic
    equalities at the restriction's values on its path."""
    ratios, violations = [], {}
    for name in restriction.vertices:
        relaxation = mg.relaxations.get(name)
        if relaxation is None:
            continue
        prog = relaxation.program
        values = restriction.values[name]

        def get(variables, prog=prog, values=values):
            return values[prog.FindDecisionVariableIndices(np.ravel(variables))]

        ratios += moment_eigenvalue_ratios(get, relaxation.moment_blocks)
        for family, worst in quadratic_equality_violations(relaxation.original, get).items():
            violations[family] = max(violations.get(family, 0.0), worst)
    return {"eigenvalue_ratios": ratios, "max_eigenvalue_ratio": max(ratios, default=0.0), "equality_violation": violations}


def plan_result(built: Built, refined: Refined, certified: Certified, times: StageTimes) -> PlanResult:
    """The :class:`PlanResult` of the stages' results; its plan file's ``stats`` hold the
    per-stage times, bounds, branch bounds, solver statuses, every candidate, the problem
    size and the tightness at the plan's restriction."""
    relaxed, rounded, config = refined.relaxed, refined.rounded, built.problem.config
    best = rounded.best
    least = relaxed.ranked[0]
    statuses = {**certified.certificate["solver_statuses"], "parts": relaxed.statuses}
    stats = {
        "times": times.to_json(),
        "bounds": certified.bounds,
        "branch_bounds": relaxed.branch_bounds,
        "relaxation_status": least.status,
        "improvement_rounds": rounded.improvement_rounds,
        "refined": refined.to_json(),
        "restriction_cost": best.restriction.cost,
        "nlp_solver": best.polished.solver,
        "nlp_status": best.polished.status.value,
        "candidates": [c.to_json() for c in rounded.candidates],
        "problem_size": built.size.to_json(),
        "size_estimate": built.estimate.to_json() if built.estimate is not None else None,
        "localize": {
            "variables": ["contact_point"] if built.localized or relaxed.localizer is not None else [],
            "branches": [p.label for p in relaxed.parts if p.localized and relaxed.graph.branches],
        },
        "tightness": tightness(relaxed.graph, best.restriction),
        "config": asdict(config),
    }
    status = PlanStatus.SOLVED if not certified.flags else PlanStatus.SOLVED_INACCURATE
    document = {**certified.document, "status": status.value, "stats": stats}
    return PlanResult(document, status, certified.kind, times, rounded.candidates, statuses, certified.flags, built.size)
