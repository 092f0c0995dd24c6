"""Stage 1, build: the graph of relaxed contact modes, and its size before anything is solved.

Before anything is built the graph is counted (:func:`~contactplan.pushing.size.check_size`)
and refused above ``BuildOptions.limits``. With ``branch_depth`` N ≥ 1 the tree of contact histories (:mod:`contactplan.pushing.graph`)
is built as its branches, one graph per sequence of the first N contacts; with 0 as one graph.
Where the contact point is localized lazily the branches are built plain, and a second builder
(:attr:`Built.localizer`) builds localized parts on demand for the relax and refine stages.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, replace

from contactplan.pushing.config import BuildOptions
from contactplan.pushing.graph import BranchBuilder, ModeGraph
from contactplan.pushing.problem import PushingProblem
from contactplan.pushing.size import SizeEstimate, check_size

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GraphSize:
    """What the relaxation will solve, known before it runs.

    Attributes:
        vertices, edges: of all graphs together.
        branches: graphs (0: the whole tree as one graph).
        psd_blocks: PSD constraints of the distinct relaxed face programs.
        psd_block_copies: PSD blocks the relaxation solves: each face vertex's blocks times
            the edges carrying a copy of its program.
        relaxed_variables: variables of the distinct relaxed face programs.
        max_contacts: contacts a plan may make.
    """

    vertices: int
    edges: int
    branches: int
    psd_blocks: int
    psd_block_copies: int
    relaxed_variables: int
    max_contacts: int

    def to_json(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Built:
    """The built graph (stage 1's result).

    Attributes:
        problem: the problem it was built for.
        options: the build options.
        graph: the branches as a forest (:meth:`ModeGraph.forest`), or the whole tree.
        localizer: builds parts of the tree with the contact point localized (the lazy
            localizing of the relax stage, the refine stage); None without localizing, or
            on the whole tree.
        localized: whether the face modes of ``graph`` are localized already.
        size: the graph's size.
        time_s: wall-clock time of the stage.
        estimate: the size counted before building (None for the whole tree built as the
            relax stage's fallback).
    """

    problem: PushingProblem
    options: BuildOptions
    graph: ModeGraph
    localizer: BranchBuilder | None
    localized: bool
    size: GraphSize
    time_s: float
    estimate: SizeEstimate | None = None

    @property
    def branched(self) -> bool:
        return bool(self.graph.branches)


def graph_size(graph: ModeGraph, max_contacts: int) -> GraphSize:
    """The :class:`GraphSize` of ``graph``."""
    graphs = graph.graphs
    relaxations = graph.relaxations
    copies = sum(
        relaxations[name].num_psd_blocks * g.program_copies(name) for g in graphs for name in g.vertices if name in relaxations
    )
    return GraphSize(
        vertices=sum(len(g.vertices) for g in graphs),
        edges=sum(len(g.edges) for g in graphs),
        branches=len(graph.branches),
        psd_blocks=sum(r.num_psd_blocks for r in relaxations.values()),
        psd_block_copies=copies,
        relaxed_variables=sum(r.num_variables for r in relaxations.values()),
        max_contacts=max_contacts,
    )


def build(problem: PushingProblem, options: BuildOptions | None = None, estimate: SizeEstimate | None = None) -> Built:
    """Build the graph of ``problem`` (``options`` default: ``problem.config.build``);
    ``estimate``: its :func:`check_size`, where the caller has made it already.

    Raises:
        InputError: the graph's estimate exceeds ``options.limits`` (nothing is built), no
            face can be touched, or the pusher's start or goal lies in no collision-free region.
    """
    options = options or problem.config.build
    estimate = estimate or check_size(problem, options)
    if options.branch_depth == 0:
        return replace(build_tree(problem, options), estimate=estimate)
    started = time.perf_counter()
    lazily = options.localize == "lazily"
    builder = BranchBuilder(problem, options, localized=options.localize == "all", depth=options.branch_depth)
    graph = ModeGraph.forest([builder.build(prefix, exact) for prefix, exact in builder.sequences])
    localizer = BranchBuilder(problem, options, True, options.branch_depth) if lazily else builder if builder.localized else None
    size = graph_size(graph, builder.max_contacts)
    built = Built(problem, options, graph, localizer, builder.localized, size, time.perf_counter() - started, estimate)
    log.info("built %d branches: %s in %.2f s", built.size.branches, built.size, built.time_s)
    return built


def build_tree(problem: PushingProblem, options: BuildOptions | None = None) -> Built:
    """The whole tree as one graph (``branch_depth`` 0, and the relax stage's fallback when a
    branch fails numerically); its face modes localized where ``options.localize`` is "all"."""
    options = options or problem.config.build
    started = time.perf_counter()
    builder = BranchBuilder(problem, options, localized=options.localize == "all", depth=0)
    graph = builder.build()
    built = Built(problem, options, graph, None, builder.localized, graph_size(graph, builder.max_contacts), time.perf_counter() - started)
    log.info("built the tree: %s in %.2f s", built.size, built.time_s)
    return built
