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
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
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
        bound: the lower bound it certifies on those paths (∞ where infeasible; where its
            solve stopped at a cutoff, status ``cutoff``, the bound reached: at least the cutoff).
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
        graph_bounds: the bound of each of ``graph.graphs`` as relaxed here, in their order
            (∞ where infeasible): a lower bound on it with any of its edges forbidden.
    """

    problem: PushingProblem
    graph: ModeGraph
    parts: tuple[RelaxedPart, ...]
    localizer: BranchBuilder | None
    time_s: float
    graph_bounds: tuple[float, ...] = ()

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
    return Relaxed(built.problem, built.graph, (whole,), None, time.perf_counter() - started, (whole.bound,))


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
    relaxed = Relaxed(built.problem, built.graph, tuple(parts), built.localizer, 0.0, tuple(p.bound for p in parts))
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


def localize_least(
    relaxed: Relaxed, solver: SolverChoice, threads: int, split: bool = False, sectors: int = 1, cutoff: float | None = None
) -> Relaxed:
    """Localize the parts holding the least bound until it is a localized one (with
    ``split``: a localized whole contact sequence; with ``sectors``: of that many heading
    arcs at the joints; with ``cutoff``, the cost of a plan in hand, each sequence's solve
    may stop once its certified bound reaches it: the least bound never lies above a plan's
    cost, so such a bound decides nothing here, and where it stops it is still a valid
    bound of its paths, at least ``cutoff``). Each part's bound only rises, so the least bound does too, and the
    bound this ends at is the least localized bound over all parts, whatever the order the
    parts were localized in. The graphs are solved ``threads`` at a time as a queue: as one
    solve ends, the graph of the part with the next least bound (below every finished
    part's) is built and solved, so at most ``threads`` − 1 solves run past the end. A part
    whose localized relaxation fails numerically keeps its bound and is not tried again.
    Without a localizer, ``relaxed`` is returned as it is."""
    builder = relaxed.localizer
    if builder is None:
        return relaxed
    queue = _LocalizeQueue(builder, list(relaxed.parts), split, sectors)
    with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
        running: dict = {}
        while True:
            for p, sequence in queue.next_jobs(max(1, threads) - len(running)):
                graph = builder.build(*sequence, sectors=sectors).graph
                running[pool.submit(_solve_one, graph, solver, cutoff)] = (p, sequence, graph)
            if not running:
                break
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                queue.finish(*running.pop(future), future)
    parts = queue.parts
    log.info("%d parts localized; least bound %.5g", sum(p.localized for p in parts), min(p.bound for p in parts))
    return replace(relaxed, parts=tuple(parts))


def _solve_one(graph: ConvexGraph, solver: SolverChoice, cutoff: float | None) -> RelaxedSolution | None:
    """The relaxation of ``graph`` (None where it is infeasible), in a worker of the queue."""
    return solve_relaxations([graph], SOURCE, TARGET, solver, 1, preprocessing=False, cutoff=cutoff)[0]


class _LocalizeQueue:
    """The parts of :func:`localize_least` and the localizations still to run or running:
    a part is replaced by its localized parts once every sequence it holds is solved."""

    def __init__(self, builder: BranchBuilder, parts: list[RelaxedPart], split: bool, sectors: int):
        self.builder, self.parts, self.split, self.sectors = builder, parts, split, sectors
        self.tried: set = set()  # keys of parts submitted (running, or failed)
        self.pending: dict = {}  # part key -> [sequences not started], [localized parts], sequences running
        self.failed: set = set()

    def done(self, p: RelaxedPart) -> bool:
        jointless = p.exact and len(p.prefix) == 1  # a single contact has no joint to split
        if not p.localized or (p.sectors < self.sectors and not jointless):
            return False
        return not self.split or self.builder.sequences_of(p.prefix, p.exact) == [p.key]

    def next_jobs(self, count: int) -> list:
        """Up to ``count`` (part, sequence) to solve next: the unstarted sequences of the
        parts of least bound, while the least bound is not a finished part's."""
        jobs = []
        ordered = sorted(self.parts, key=lambda p: p.bound)
        limit = min((p.bound for p in ordered if self.done(p) or p.key in self.failed), default=math.inf)
        for p in ordered:
            if len(jobs) >= count or self.done(p) or p.key in self.failed or p.bound >= limit or math.isinf(p.bound):
                break
            if p.key not in self.tried:
                self.tried.add(p.key)
                sequences = self.builder.sequences_of(p.prefix, p.exact) if self.split else [p.key]
                self.pending[p.key] = [list(sequences), [], 0]
            todo = self.pending.get(p.key)
            while todo is not None and todo[0] and len(jobs) < count:
                jobs.append((p, todo[0].pop(0)))
                todo[2] += 1
        return jobs

    def finish(self, p: RelaxedPart, sequence, graph: ConvexGraph, future) -> None:
        todo = self.pending.get(p.key)
        if todo is None:  # the part failed already
            return
        todo[2] -= 1
        try:
            solution = future.result()
        except SolverError as exc:
            log.warning("localizing branch %s failed (%s): its bound stays", p.label, exc)
            self.failed.add(p.key)
            del self.pending[p.key]
            return
        todo[1].append(part(*sequence, graph, solution, True, self.sectors))
        if todo[0] or todo[2]:
            return
        del self.pending[p.key]
        self.parts = [q for q in self.parts if q is not p] + todo[1]
        log.info("branch %s localized: bound %.5g", p.label, min(q.bound for q in todo[1]))
