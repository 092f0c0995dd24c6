"""The size of the graph the build stage would make, counted before anything is built.

:func:`estimate_size` counts what :meth:`~contactplan.pushing.graph.TreeBuilder.wire_tree`
adds to each branch (or to the whole tree where ``branch_depth`` is 0) without making or
relaxing a program: each route trie is counted once per (root region, target regions) from
its routes, each contact history once per (face, depth, faces the branch still requires),
so vertices, edges and PSD blocks solved are exact (equal to the built
:class:`~contactplan.pushing.build.GraphSize`) and the count takes milliseconds for the public
sliders and about a second for a 40-gon. A face vertex relaxed with band sparsity has
knots − 1 PSD blocks (one per pair of knots; one with dense sparsity), twice as many with the
contact point localized up front, imposed on each outgoing edge
(:meth:`~contactplan.gcs.graph.ConvexGraph.program_copies`); lazy localizing adds blocks later
and is not counted.

Memory and time are predicted from these counts by a model fitted on measurements of the
planner's build and relax stages (``benchmarks/size_model.py``: 13 graphs from 254 to 54 140
edges, regular 3- to 10-gons and the shipped sliders, default options, 2-core VM shared with
other jobs; numbers in ``benchmarks/RESULTS.md``, "Scaling with the number of faces"):

    memory_GB ≈ m_0 + m_e · E + m_p · P      (peak resident memory, least squares),
    time_s ≈ t_e · E + t_p · P               (build + relax, least relative squares),

E the edges of all branches, P the PSD blocks solved (both counted, not fitted). The
coefficients are :data:`MEMORY_MODEL` and :data:`TIME_MODEL`. On the graphs they were fitted
on, the predicted memory was within ±15 % of the measured one and the predicted time within a
factor :data:`TIME_FACTOR` (time was measured on a loaded machine); rounding and refinement
are not predicted.

:func:`check_size` refuses a problem whose estimate exceeds the build stage's
:class:`~contactplan.pushing.config.SizeLimits` with one :class:`~contactplan.errors.InputError`
that names the estimate and the options that shrink the graph. Counting stops once the
graph is certainly above a limit (the estimate is then a lower bound, marked "≥").
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import numpy as np

from contactplan.errors import InputError
from contactplan.pushing.config import BuildOptions, SizeLimits
from contactplan.pushing.graph import TreeBuilder, _branch_sequences
from contactplan.pushing.problem import PushingProblem

log = logging.getLogger(__name__)

MEMORY_MODEL = {"base_gb": 0.17, "per_edge_gb": 2.49e-5, "per_psd_block_gb": 2.3e-4}
"""memory_GB ≈ base + per_edge · E + per_psd_block · P (module docstring)."""

TIME_MODEL = {"per_edge_s": 1.41e-3, "per_psd_block_s": 0.040}
"""time_s ≈ per_edge · E + per_psd_block · P (module docstring)."""

MEMORY_FACTOR = 1.15
TIME_FACTOR = 2.2
"""The predicted memory and time were within these factors of the measured ones."""


@dataclass(frozen=True)
class SizeEstimate:
    """The graph the build stage would make.

    Attributes:
        vertices, edges: of all graphs together (branches hold their own route copies).
        branches: graphs (0: the whole tree as one graph).
        face_vertices: face-contact vertices of all graphs.
        psd_blocks: PSD blocks the relaxation solves (each face vertex's blocks times the
            edges carrying its program), before any lazy localizing.
        memory_gb, time_s: predicted peak memory (GB) and build + relax time (s) on 2 cores.
        max_contacts: contacts a plan may make.
        complete: False when counting stopped above a limit: the counts are lower bounds.
        count_time_s: time the count took (s).
    """

    vertices: int
    edges: int
    branches: int
    face_vertices: int
    psd_blocks: int
    memory_gb: float
    time_s: float
    max_contacts: int
    complete: bool = True
    count_time_s: float = 0.0

    def describe(self) -> str:
        at = "" if self.complete else "≥ "
        return (
            f"{at}{self.vertices} vertices, {at}{self.edges} edges, {at}{self.psd_blocks} PSD blocks solved "
            f"({self.branches} branches, {self.max_contacts} contact(s)), predicted {at}{self.memory_gb:.1f} GB "
            f"and {at}{self.time_s:.0f} s"
        )

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def predicted_memory_gb(edges: int, psd_blocks: int) -> float:
    m = MEMORY_MODEL
    return m["base_gb"] + m["per_edge_gb"] * edges + m["per_psd_block_gb"] * psd_blocks


def predicted_time_s(edges: int, psd_blocks: int) -> float:
    t = TIME_MODEL
    return t["per_edge_s"] * edges + t["per_psd_block_s"] * psd_blocks


class _Stop(Exception):
    """Counting passed the cap."""


@dataclass(frozen=True)
class _Trie:
    """A route trie (:meth:`TreeBuilder.trie`) as counts: its vertices (one in-edge each,
    from its parent or, for the root, from the one vertex feeding it), whether the root
    route is in it (the feeding vertex's one out-edge), and its routes by last region."""

    vertices: int
    rooted: bool
    ends: dict[int, int]


@dataclass(frozen=True)
class _Subtree:
    """Counts of the face vertices of one contact history and everything below them,
    without the edges entering them; ``entered``: face vertices each entry route feeds."""

    vertices: int
    edges: int
    face_vertices: int
    face_out_edges: int
    entered: int


class _Counter:
    """Counts what :meth:`TreeBuilder.wire_tree` adds to a graph, with one count per route
    trie and per contact history below a given prefix state (the tree's parts repeat)."""

    def __init__(self, builder: TreeBuilder, cap_edges: float) -> None:
        self.b, self.cap = builder, cap_edges
        self.rf = builder.region_of_face
        self.faces = [f.face for f in builder.faces]
        self.goal_regions = frozenset(builder.goal_regions)
        self._tries: dict[tuple[int, frozenset], _Trie] = {}
        self._subtrees: dict[tuple, _Subtree] = {}
        self._route_arrays: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _routes(self, root: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(last region, parent index, length) of every route from ``root``; parents come
        before their children (the search is prefix-closed)."""
        if root not in self._route_arrays:
            routes = self.b._find_routes(root, self.b.route_slack, self.cap)
            if len(routes) > self.cap:
                raise _Stop
            index = {r: i for i, r in enumerate(routes)}
            last = np.fromiter((r[-1] for r in routes), int, len(routes))
            parent = np.fromiter((index.get(r[:-1], -1) for r in routes), int, len(routes))
            length = np.fromiter((len(r) for r in routes), int, len(routes))
            self._route_arrays[root] = (last, parent, length)
        return self._route_arrays[root]

    def trie(self, root: int, targets: frozenset) -> _Trie:
        key = (root, targets)
        if key not in self._tries:
            last, parent, length = self._routes(root)
            useful = np.isin(last, list(targets))
            for n in range(int(length.max(initial=1)), 1, -1):
                marked = useful & (length == n)
                useful[parent[marked]] = True
            regions, counts = np.unique(last[useful], return_counts=True)
            self._tries[key] = _Trie(int(useful.sum()), bool(useful[0]) if len(useful) else False,
                                     dict(zip(regions.tolist(), counts.tolist())))
        return self._tries[key]

    def subtree(self, face: int, n: int, rest: tuple[int, ...], exact: bool) -> _Subtree:
        """The history ending on ``face`` with ``n`` contacts; ``rest``: the faces the
        branch's prefix still requires (as :meth:`TreeBuilder.wire_history`)."""
        key = (face, n, rest, exact)
        if key in self._subtrees:
            return self._subtrees[key]
        finals = int(not rest)
        goings = int(n < self.b.count and not (exact and not rest))
        vertices = edges = out = 0
        fv = finals + goings
        if finals:
            t = self.trie(self.rf[face], self.goal_regions)
            vertices += t.vertices
            edges += t.vertices + sum(t.ends.get(g, 0) for g in self.goal_regions)
            out += t.rooted
        if goings:
            nexts = [rest[0]] if rest else [f for f in self.faces if f != face]
            t = self.trie(self.rf[face], frozenset(self.rf[f] for f in nexts))
            vertices += t.vertices
            edges += t.vertices
            out += t.rooted
            for nxt in nexts:
                sub = self.subtree(nxt, n + 1, rest[1:], exact)
                vertices += sub.vertices
                edges += sub.edges + t.ends.get(self.rf[nxt], 0) * sub.entered
                fv += sub.face_vertices
                out += sub.face_out_edges
        found = _Subtree(vertices + finals + goings, edges, fv, out, finals + goings)
        self._subtrees[key] = found
        return found

    def graph(self, prefix: tuple[int, ...], exact: bool) -> _Subtree:
        """One graph (as :meth:`TreeBuilder.wire_tree`, with the source and the target)."""
        b = self.b
        firsts = [f for f in self.faces if not prefix or f == prefix[0]]
        targets = frozenset(self.rf[f] for f in firsts) | self.goal_regions
        approach = [self.trie(k, targets) for k in b.start_regions]
        vertices = 2 + sum(t.vertices for t in approach)
        edges = sum(t.vertices for t in approach)
        ends = lambda region: sum(t.ends.get(region, 0) for t in approach)  # noqa: E731
        if b.start_equals_goal:
            edges += sum(ends(g) for g in self.goal_regions)
        fv = out = 0
        for face in firsts:
            sub = self.subtree(face, 1, tuple(prefix[1:]), exact)
            vertices += sub.vertices
            edges += sub.edges + ends(self.rf[face]) * sub.entered
            fv += sub.face_vertices
            out += sub.face_out_edges
        return _Subtree(vertices, edges, fv, out, 0)


def face_psd_blocks(problem: PushingProblem, options: BuildOptions, localized: bool) -> int:
    """PSD blocks of one relaxed face program (module docstring)."""
    knots = problem.config.model.knots_per_contact
    blocks = knots - 1 if options.relaxation.sparsity == "band" else 1
    return blocks * (2 if localized else 1)


def estimate_size(
    problem: PushingProblem, options: BuildOptions | None = None, cap_edges: float = float("inf"), route_slack: int | None = None
) -> SizeEstimate:
    """Count the graph ``build(problem, options)`` would make (module docstring), with
    ``route_slack`` if given instead of the problem's; stop once more than ``cap_edges``
    edges are counted (or routes found in one trie).

    Raises:
        InputError: as :func:`~contactplan.pushing.build.build` (no touchable face, a pusher
            end in no collision-free region).
    """
    options = options or problem.config.build
    started = time.perf_counter()
    blocks = face_psd_blocks(problem, options, options.localize == "all")
    builder = TreeBuilder(problem, options, localized=False, graph=False, route_slack=route_slack)
    counter = _Counter(builder, cap_edges)
    depth = min(options.branch_depth, builder.count)
    sequences = _branch_sequences(counter.faces, depth) if depth else [((), False)]
    vertices = edges = fv = out = 0
    complete = True
    try:
        for prefix, exact in sequences:
            g = counter.graph(prefix, exact)
            vertices, edges, fv, out = vertices + g.vertices, edges + g.edges, fv + g.face_vertices, out + g.face_out_edges
            if edges > cap_edges:
                raise _Stop
    except _Stop:
        complete = False
    psd = blocks * out
    return SizeEstimate(
        vertices=vertices,
        edges=edges,
        branches=len(sequences) if depth else 0,
        face_vertices=fv,
        psd_blocks=psd,
        memory_gb=predicted_memory_gb(edges, psd),
        time_s=predicted_time_s(edges, psd),
        max_contacts=builder.count,
        complete=complete,
        count_time_s=time.perf_counter() - started,
    )


def _edge_cap(limits: SizeLimits) -> float:
    """Edges beyond which some limit is certainly exceeded (the edge term alone passes it)."""
    caps = [float("inf")]
    if limits.max_edges is not None:
        caps.append(limits.max_edges)
    if limits.max_memory_gb is not None:
        caps.append(max(0.0, limits.max_memory_gb - MEMORY_MODEL["base_gb"]) / MEMORY_MODEL["per_edge_gb"])
    if limits.max_time_s is not None:
        caps.append(limits.max_time_s / TIME_MODEL["per_edge_s"])
    return min(caps)


_LIMITS = (
    ("max_psd_blocks", "PSD blocks", "psd_blocks", "{:d}"),
    ("max_edges", "edges", "edges", "{:d}"),
    ("max_memory_gb", "memory (GB)", "memory_gb", "{:.1f}"),
    ("max_time_s", "time (s)", "time_s", "{:.0f}"),
)


def exceeded(estimate: SizeEstimate, limits: SizeLimits) -> list[str]:
    """The limits ``estimate`` exceeds, as "what value > option limit" phrases."""
    over = []
    for option, what, attr, fmt in _LIMITS:
        limit, value = getattr(limits, option), getattr(estimate, attr)
        if limit is not None and value > limit:
            over.append(f"{what} {fmt.format(value)} > {option} {limit}")
    return over


def shrinking_options(problem: PushingProblem, options: BuildOptions, estimate: SizeEstimate) -> list[str]:
    """The options that make this graph smaller, as they would be given."""
    found = []
    if estimate.max_contacts > 1:
        found.append(f"--max-contacts {estimate.max_contacts - 1} (now {estimate.max_contacts})")
    if options.branch_depth > 0 and estimate.branches > 1:
        found.append(f"--branch-depth 0 (one graph; its {estimate.branches} branches copy the routes)")
    if problem.route_slack > 0:
        found.append(f"--route-slack 0 (now {problem.route_slack})")
    if options.localize == "all":
        found.append("--localize lazily")
    return found


def check_size(problem: PushingProblem, options: BuildOptions | None = None) -> SizeEstimate:
    """:func:`estimate_size`, refused above ``options.limits``.

    Raises:
        InputError: the estimate exceeds a limit; the one-line message names the estimate,
            the limits exceeded and the options that make the graph smaller.
    """
    options = options or problem.config.build
    limits = options.limits
    estimate = estimate_size(problem, options, _edge_cap(limits))
    over = exceeded(estimate, limits)
    if not estimate.complete and not over:
        over = [f"edges ≥ {estimate.edges}, where counting stopped"]
    if over:
        smaller = shrinking_options(problem, options, estimate)
        raise InputError(
            f"the graph of slider {problem.slider.name!r} is too large to build: {estimate.describe()} "
            f"({'; '.join(over)}). " + (f"Smaller with {', '.join(smaller)}; or " if smaller else "")
            + "raise the limits (--max-psd-blocks, --max-memory-gb, --max-time-s) or drop them (--no-size-limits)."
        )
    return estimate


def without_limits(options: BuildOptions) -> BuildOptions:
    """``options`` with every size limit off."""
    return replace(options, limits=SizeLimits(None, None, None, None))
