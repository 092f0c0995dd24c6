"""Stage 4, refine: a tighter bound, and a sweep for cheaper plans, where the gap is large.

Where the plan's gap (cost − L)/L exceeds ``refine_gap`` after the rounding, the parts holding
the least bound are relaxed again as one graph per whole contact sequence they hold, with the
face vertices at the joints between contacts copied once per arc of the headings the slider can
have there, within reach of both the start and the goal (``sectors``;
:meth:`~contactplan.pushing.graph.TreeBuilder.joint_arcs`), until the least bound is
such a part's (:func:`~contactplan.pushing.bounds.localize_least`); a sequence's solve stops
once its certified bound reaches the plan's cost U (L ≤ U, so that bound decides nothing).
Each part's bound only rises, so L does. If the gap is still large, the likeliest untried path of every part whose
bound lies below the plan's cost is rounded (:func:`~contactplan.pushing.rounding.sweep`): a
part with a higher bound cannot hold a cheaper plan.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

from contactplan.pushing.bounds import Relaxed, localize_least
from contactplan.pushing.config import RefineOptions, RoundOptions
from contactplan.pushing.rounding import Rounded, gap, sweep
from contactplan.relax.solvers import SolverChoice

log = logging.getLogger(__name__)

REGULARIZATION = 1e-7
"""Clarabel's static regularization in the refine stage's relaxations (its default: 1e-8).
Many of the sequences there are infeasible; at the default Clarabel first stops on about
half of them with NumericalError and proves them infeasible only when solved again with
this value, which costs every such sequence a second solve (benchmarks/RESULTS.md)."""


def refine_solver(solver: SolverChoice) -> SolverChoice:
    """``solver`` with :data:`REGULARIZATION` (Clarabel only, unless it sets its own)."""
    key = "static_regularization_constant"
    return solver.with_option(key, REGULARIZATION) if solver.name == "clarabel" and not solver.sets(key) else solver


@dataclass(frozen=True)
class Refined:
    """Stage 4's result.

    Attributes:
        relaxed: the relaxation, refined where it was.
        rounded: the rounding, with the swept paths.
        bound_before: the lower bound before the refinement (None: the gap was small).
        swept: paths swept (None: no sweep).
        time_s: wall-clock time of the stage.
    """

    relaxed: Relaxed
    rounded: Rounded
    bound_before: float | None
    swept: int | None
    time_s: float

    def to_json(self) -> dict:
        out = {} if self.bound_before is None else {"bound_before": self.bound_before}
        return out if self.swept is None else {**out, "swept": self.swept}


def refine(relaxed: Relaxed, rounded: Rounded, options: RefineOptions, rounding: RoundOptions, solver: SolverChoice, threads: int) -> Refined:
    """Refine where the gap exceeds ``options.gap`` (module docstring); the sweep rounds
    with ``rounding``'s settings."""
    started = time.perf_counter()
    if rounded.best is None or options.gap is None or gap(rounded.best.cost, relaxed.lower_bound) <= options.gap:
        return Refined(relaxed, rounded, None, None, 0.0)
    before = relaxed.lower_bound
    if relaxed.localizer is not None:
        log.info("refine: gap %.1f %% > %.1f %%, relaxing the least parts per contact sequence with %d heading arcs",
                 100 * gap(rounded.best.cost, before), 100 * options.gap, options.sectors)
        relaxed = localize_least(relaxed, refine_solver(solver), threads, split=True, sectors=options.sectors, cutoff=rounded.best.cost)
        log.info("refine: lower bound %.5g → %.5g", before, relaxed.lower_bound)
    swept = None
    if gap(rounded.best.cost, relaxed.lower_bound) > options.gap:
        rounded, swept = sweep(relaxed, rounded, rounding, solver, threads)
    return Refined(relaxed, rounded, before, swept, time.perf_counter() - started)
