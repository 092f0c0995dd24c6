"""Stage 2, relax: the GCS relaxation of the branches, and the lower bound it certifies.

Every path of the tree lies in exactly one branch b (:mod:`contactplan.pushing.graph`), so

    L = min_b L_b

bounds every plan, L_b the optimum of the relaxation of branch b (∞ where it is infeasible).
Localizing the contact point (:mod:`contactplan.relax.localizing`) raises each L_b. Only the
least bound counts, so with ``localize="lazily"`` the branches are first relaxed plain at the
looser ``screening_tolerance``, then localized in the order of their bounds, ``threads`` at a
time, until the least bound is a localized branch's. Since L_b ≤ L_b^loc for every branch, no
branch left plain can hold a localized bound below it: the result is the bound of localizing
every branch. A branch declared infeasible at the screening tolerance is solved again at the
solver's tolerance before it is dropped. A screened bound certifies its branch only if it is
valid at any tolerance (:attr:`~contactplan.pushing.certificate_terms.BoundKind.rigorous`);
a primal objective screened at tolerance ε is lowered by :data:`SCREENING_SLACK` · ε · |L_b|.
:func:`localize_least` also serves the refine stage (per whole contact sequence, with the
heading split at the joints).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace

from contactplan.errors import InfeasibleProblemError, SolverError
from contactplan.gcs.graph import ConvexGraph
from contactplan.gcs.shortest_path import RelaxedSolution, solve_relaxation, solve_relaxations
from contactplan.pushing.build import Built, build_tree
from contactplan.pushing.certificate_terms import BoundKind, bound_kind_of, status_label, weakest
from contactplan.pushing.config import RelaxOptions
from contactplan.pushing.graph import SOURCE, TARGET, BranchBuilder, ModeGraph, branch_label
from contactplan.pushing.problem import PushingProblem
from contactplan.relax.solvers import SolverChoice

log = logging.getLogger(__name__)

SCREENING_SLACK = 10.0
"""A primal objective screened at tolerance ε certifies L_b (1 − 10 ε); a bound valid at any
tolerance (dual, or primal corrected by residuals) needs no slack."""


@dataclass(frozen=True)
class RelaxedPart:
    """The paths whose contact sequence starts with ``prefix`` (is exactly it, ``exact``; the
    whole tree for the empty prefix) and their relaxation.

    Attributes:
        prefix, exact: the contact sequence.
        graph: the graph relaxed.
        solution: its relaxed solution; None where infeasible at the solver's tolerance.
        bound: the lower bound it certifies on those paths (∞ where infeasible).
        localized: whether ``graph`` is localized.
        sectors: arcs of the heading its joints are split into (1: none).
        screened: solved at the screening tolerance.
    """

    prefix: tuple[int, ...]
    exact: bool
    graph: ConvexGraph
    solution: RelaxedSolution | None
    bound: float
    localized: bool = False
    sectors: int = 1
    screened: bool = False

    @property
    def label(self) -> str:
        """See :func:`~contactplan.pushing.graph.branch_label` ("tree" for the whole tree)."""
        return branch_label(self.prefix, self.exact) if self.prefix else "tree"

    @property
    def key(self) -> tuple[tuple[int, ...], bool]:
        return self.prefix, self.exact

    @property
    def kind(self) -> BoundKind:
        return bound_kind_of(self.solution) if self.solution is not None else BoundKind.DUAL

    @property
    def status(self) -> str:
        return status_label(None if self.solution is None else self.solution.status)


def part(
    prefix: tuple[int, ...],
    exact: bool,
    graph: ConvexGraph,
    solution: RelaxedSolution | None,
    localized: bool = False,
    sectors: int = 1,
    tolerance: float | None = None,
) -> RelaxedPart:
    """A :class:`RelaxedPart`; ``tolerance``: the screening tolerance it was solved at (None:
    the solver's own), which lowers a primal bound by :data:`SCREENING_SLACK`."""
    if solution is None:
        return RelaxedPart(prefix, exact, graph, None, math.inf, localized, sectors, tolerance is not None)
    bound = solution.lower_bound
    if tolerance is not None and not bound_kind_of(solution).rigorous:
        bound -= SCREENING_SLACK * tolerance * abs(bound)
    return RelaxedPart(prefix, exact, graph, solution, bound, localized, sectors, tolerance is not None)


@dataclass(frozen=True)
class Relaxed:
    """The relaxed parts of one tree (stage 2's result): its branches, or where one was
    localized its localized parts instead; together they hold every path once.

    Attributes:
        problem: the problem.
        graph: the plain graphs the rounding restricts paths in.
        parts: the relaxed parts.
        localizer: builds localized parts (None: nothing more can be localized).
        time_s: wall-clock time of the stage.
    """

    problem: PushingProblem
    graph: ModeGraph
    parts: tuple[RelaxedPart, ...]
    localizer: BranchBuilder | None
    time_s: float

    @property
    def lower_bound(self) -> float:
        """L = min over the parts of their bounds."""
        return min(p.bound for p in self.parts)

    @property
    def ranked(self) -> list[RelaxedPart]:
        """The feasible parts, least bound first."""
        return sorted((p for p in self.parts if p.solution is not None), key=lambda p: p.bound)

    @property
    def kind(self) -> BoundKind:
        """The kind of L (the weakest of the feasible parts')."""
        return weakest(p.kind for p in self.parts if p.solution is not None)

    @property
    def branch_bounds(self) -> dict[str, float]:
        """{part label: bound} of a relaxation of branches; empty for the whole tree."""
        return {p.label: p.bound for p in self.parts} if self.graph.branches else {}

    @property
    def statuses(self) -> dict[str, str]:
        """{part label: solver status} ("infeasible" where a part has no solution)."""
        return {p.label: p.status for p in self.parts}

    @property
    def solve_time_s(self) -> float:
        return sum(p.solution.solve_time_s for p in self.parts if p.solution is not None)


def relax(built: Built, options: RelaxOptions, solver: SolverChoice, threads: int) -> Relaxed:
    """Relax the built graph (module docstring). If a plain branch fails numerically, the
    whole tree is built and relaxed instead.

    Raises:
        InfeasibleProblemError: every branch (or the tree) is infeasible.
        SolverError: the relaxation of the whole tree failed.
    """
    started = time.perf_counter()
    if built.branched:
        try:
            relaxed = _relax_branches(built, options, solver, threads)
        except SolverError as exc:
            log.warning("a branch failed (%s): relaxing the whole tree", exc)
            built = build_tree(built.problem, built.options)
        else:
            if math.isinf(relaxed.lower_bound):
                raise InfeasibleProblemError("the GCS relaxation is infeasible in every branch: the goal cannot be reached", status="infeasible")
            return replace(relaxed, time_s=time.perf_counter() - started)
    solution = solve_relaxation(built.graph.graph, SOURCE, TARGET, solver, preprocessing=False)
    whole = part((), False, built.graph.graph, solution, built.localized)
    return Relaxed(built.problem, built.graph, (whole,), None, time.perf_counter() - started)


def _relax_branches(built: Built, options: RelaxOptions, solver: SolverChoice, threads: int) -> Relaxed:
    branches = built.graph.branches
    graphs = [b.graph for b in branches]
    lazily = built.options.localize == "lazily"
    tolerance = max(solver.tolerance, options.screening_tolerance) if lazily else None
    choice = solver if tolerance is None else screening_choice(solver, tolerance)
    solutions = solve_relaxations(graphs, SOURCE, TARGET, choice, threads, preprocessing=False)
    parts = [part(*b.branch, b.graph, s, built.localized, tolerance=tolerance) for b, s in zip(branches, solutions)]
    if tolerance is not None:
        parts = _recheck_infeasible(parts, solver, threads)
    relaxed = Relaxed(built.problem, built.graph, tuple(parts), built.localizer, 0.0)
    return localize_least(relaxed, solver, threads) if lazily else relaxed


def screening_choice(solver: SolverChoice, tolerance: float) -> SolverChoice:
    """``solver`` at the screening ``tolerance``. The conic relaxation keeps Clarabel's
    residuals and absolute gap at :data:`~contactplan.gcs.shortest_path.FEASIBILITY` whatever
    the tolerance; for the screening they are loosened to ACCURACY × ``tolerance`` too (unless
    ``solver`` sets them). The dual bound stays valid; it is only looser by its correction."""
    from contactplan.gcs.shortest_path import ACCURACY

    choice = replace(solver, tolerance=tolerance)
    if solver.name == "clarabel":
        for key in ("tol_feas", "tol_gap_abs"):
            if not solver.sets(key):
                choice = choice.with_option(key, ACCURACY * tolerance)
    return choice


def _recheck_infeasible(parts: list[RelaxedPart], solver: SolverChoice, threads: int) -> list[RelaxedPart]:
    """Parts declared infeasible at the screening tolerance, solved again at the solver's."""
    doubtful = [k for k, p in enumerate(parts) if p.solution is None]
    if not doubtful:
        return parts
    again = solve_relaxations([parts[k].graph for k in doubtful], SOURCE, TARGET, solver, threads, preprocessing=False)
    out = list(parts)
    for k, solution in zip(doubtful, again):
        out[k] = part(parts[k].prefix, parts[k].exact, parts[k].graph, solution, parts[k].localized)
    log.info("%d branches infeasible at the screening tolerance, %d of them at the solver's", len(doubtful), sum(s is None for s in again))
    return out


def localize_least(relaxed: Relaxed, solver: SolverChoice, threads: int, split: bool = False, sectors: int = 1) -> Relaxed:
    """Localize the parts holding the least bound until it is a localized one (with
    ``split``: a localized whole contact sequence; with ``sectors``: of that many heading
    arcs at the joints), ``threads`` parts at a time. Each part's bound only rises, so the
    least bound does too. A batch whose localized relaxation fails numerically keeps its
    bounds and is not tried again. Without a localizer, ``relaxed`` is returned as it is."""
    builder = relaxed.localizer
    if builder is None:
        return relaxed
    parts, tried = list(relaxed.parts), set()
    threads = max(1, threads)

    def done(p: RelaxedPart) -> bool:
        jointless = p.exact and len(p.prefix) == 1  # a single contact has no joint to split
        if not p.localized or (p.sectors < sectors and not jointless):
            return False
        return not split or builder.sequences_of(p.prefix, p.exact) == [p.key]

    while True:
        ordered = sorted(parts, key=lambda p: p.bound)
        least = ordered[0]
        if done(least) or least.key in tried or math.isinf(least.bound):
            break
        limit = min((p.bound for p in ordered if done(p) or p.key in tried), default=math.inf)
        batch, sequences = [], []
        for p in ordered:
            if len(sequences) >= threads or done(p) or p.key in tried or p.bound >= limit:
                break
            batch.append(p)
            sequences += builder.sequences_of(p.prefix, p.exact) if split else [p.key]
        tried.update(p.key for p in batch)
        graphs = [builder.build(*sequence, sectors=sectors).graph for sequence in sequences]
        labels = [p.label for p in batch]
        try:
            solutions = solve_relaxations(graphs, SOURCE, TARGET, solver, threads, preprocessing=False)
        except SolverError as exc:
            log.warning("localizing branches %s failed (%s): their bounds stay", labels, exc)
            continue
        localized = [part(*seq, graph, solution, True, sectors) for seq, graph, solution in zip(sequences, graphs, solutions)]
        parts = [p for p in parts if all(p is not b for b in batch)] + localized
        log.info("branches %s localized: least bound %.5g", labels, min(p.bound for p in localized))
    log.info("%d parts localized; least bound %.5g", sum(p.localized for p in parts), min(p.bound for p in parts))
    return replace(relaxed, parts=tuple(parts))
