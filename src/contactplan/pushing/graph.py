"""Wiring of the contact-mode graph of seed talk 000.

Face-contact vertices f_i (one per face the pusher can touch) carry the SDP relaxation
of their QCQP; non-collision vertices are convex programs and enter as they are. Edges
impose continuity of the port (p, c, s, q). Four layouts of the non-collision part:

``"regions"`` (the talk): for each unordered pair of faces {i, j} a copy n^{ij}_k of
every collision-free region R_k, with n_k ↔ n_l whenever R_k ∩ R_l ≠ ∅ and
f_i ↔ n^{ij}_{r(i)}, f_j ↔ n^{ij}_{r(j)} (r(i): the region in front of face i); one
more copy for the approach from the source and one for the retreat to the target.

``"exits"``: like ``"regions"``, but one copy of the region graph per face, used to
leave that face for any other (f_i → n^{i}_{r(i)} … n^{i}_{r(j)} → f_j): each face
vertex has N_F + 2 edges instead of 2 N_F + 2, so half as many copies of its SDP.

``"layered"``: ``"exits"`` in layers; the k-th contact of a path uses the k-th copy
of the face vertices (k ≤ max_contacts, a face may be used again in a later layer).
The graph is acyclic, so the relaxation cannot circulate flow between faces.

``"tree"`` (default): one face vertex per contact history h = (f_1, …, f_k), in a
"going" variant (followed by another contact) and a "final" one (ends at the goal
pose). The pusher reaches the first face, leaves a going vertex, and retreats from a
final one through *tries* of region vertices: one vertex per route prefix
(R_{r(f)}, …) of the region graph, routes at most ``route_slack`` regions longer than
the shortest. Flows then only split and never merge (apart from the two routes
around the slider to the same face), so no vertex mixes flows with different
histories. In Drake's relaxation a vertex with several incoming and outgoing edges
only conserves the *sum* of its per-edge copies, which lets a relaxed flow enter a
face with one slider pose and leave it with another; on the tree that cannot happen,
and the relaxation loses 2–10 % against the best path instead of 20–90 % (see
benchmarks/RESULTS.md). Its size grows like F (F − 1)^(K−1), hence the automatic
max_contacts of :func:`contact_budget`. A vertex of the tree imposes its program on
its outgoing edge(s) only (:meth:`ConvexGraph.add_vertex`), once instead of twice.

The tree still lets a relaxed flow split where one route vertex leads on to several
faces (the approach to the first contact, the exits between contacts): the route's
pusher position is then the average of the positions the branches continue from.
:func:`build_branches` cuts the tree into one graph per sequence of its first
contacts, so that no flow splits between them; the least of the branches' bounds is the
planner's bound. :meth:`BranchBuilder.build` can also copy the face vertices at a joint
between two contacts once per arc of the slider's heading there (a disjunction the
relaxation of one vertex cannot express; the copies are named by :func:`sector_name`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from itertools import combinations

import numpy as np

from contactplan.errors import InputError
from contactplan.gcs.graph import ConvexGraph, ProgramCache, VertexProgram
from contactplan.pushing.modes import FaceContactMode, NonCollisionMode, pose_moments
from contactplan.pushing.problem import PushingProblem
from contactplan.pushing.regions import Region, collision_free_regions, contact_range, region_adjacency
from contactplan.relax.localizing import localize_bounded
from contactplan.relax.relaxation import relax

log = logging.getLogger(__name__)

SOURCE, TARGET = "source", "target"


@dataclass
class ModeGraph:
    """The graph and the mode objects behind its vertices.

    Attributes:
        graph: the convex graph (GCS) with relaxed face modes; None for the branches of
            a tree taken together (:meth:`forest`).
        modes: {vertex name: mode}.
        relaxations: {face vertex name: Relaxation} (moment blocks for tightness).
        regions: collision-free regions (non-dimensional).
        build_time_s: time spent building and relaxing.
        max_contacts: contacts a path may make (``"tree"`` and ``"layered"``).
        localize: the face-mode variables localized (:func:`localized_variables`).
        branch: in a branch of the tree (:func:`build_branches`), the faces every
            path's contact sequence starts with, and whether it is exactly that.
        branches: the branches of a :meth:`forest`.
    """

    graph: ConvexGraph | None
    modes: dict[str, object] = field(default_factory=dict)
    relaxations: dict[str, object] = field(default_factory=dict)
    regions: list[Region] = field(default_factory=list)
    build_time_s: float = 0.0
    max_contacts: int = 0
    localize: tuple[str, ...] = ()
    branch: tuple[tuple[int, ...], bool] | None = None
    branches: list[ModeGraph] = field(default_factory=list)

    @classmethod
    def forest(cls, branches: list[ModeGraph]) -> ModeGraph:
        """The branches of one tree as one mode graph: their modes and relaxations (the
        same objects wherever a name recurs); a path is restricted in its own branch."""
        first = branches[0]
        mg = cls(graph=None, regions=first.regions, max_contacts=first.max_contacts, localize=first.localize, branches=list(branches))
        for b in branches:
            mg.modes.update(b.modes)
            mg.relaxations.update(b.relaxations)
        mg.build_time_s = sum(b.build_time_s for b in branches)
        return mg

    @property
    def graphs(self) -> list[ConvexGraph]:
        """The convex graph, or each branch's."""
        return [self.graph] if self.graph is not None else [b.graph for b in self.branches]

    def graph_of(self, path: tuple[str, ...]) -> ConvexGraph:
        """The graph holding every edge of ``path``.

        Raises:
            InputError: no graph holds the path.
        """
        for graph in self.graphs:
            if all(edge in graph.edges for edge in zip(path, path[1:])):
                return graph
        raise InputError(f"no graph holds the path {path}")

    def program(self, name: str) -> VertexProgram:
        """The program placed on vertex ``name``."""
        return next(g.programs[name] for g in self.graphs if name in g.programs)

    @property
    def branch_label(self) -> str:
        """"1-2..." for the paths whose contacts start on faces 1, 2; "1" for exactly face 1."""
        return "tree" if self.branch is None else branch_label(*self.branch)

    @property
    def size(self) -> dict[str, int]:
        size = {key: sum(g.size[key] for g in self.graphs) for key in ("vertices", "edges")}
        if self.branches:
            size["branches"] = len(self.branches)
        size["psd_blocks"] = sum(r.num_psd_blocks for r in self.relaxations.values())
        size["relaxed_variables"] = sum(r.num_variables for r in self.relaxations.values())
        size["max_contacts"] = self.max_contacts
        return size


def branch_label(prefix: tuple[int, ...], exact: bool) -> str:
    """"1-2..." for the paths whose contacts start on faces 1, 2; "1-2" for exactly those."""
    return "-".join(map(str, prefix)) + ("" if exact else "...")


def _scaled_region(region: Region, rho: float) -> Region:
    return Region(region.A, region.b / rho, region.faces, region.distance_normal, region.distance_offset / rho)


def _with_moments(ports: dict[str, np.ndarray], moments: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each port followed by the second moments of its pose (``pose_moments``)."""
    return {name: np.concatenate([value, moments[name]]) for name, value in ports.items()}


def face_modes(problem: PushingProblem) -> list[FaceContactMode]:
    """One sticking face-contact mode per face the pusher can touch."""
    cfg, slider, rho = problem.config, problem.slider, problem.rho
    R = cfg.physics.pusher_radius_m
    modes = []
    for i in range(slider.num_faces):
        span = contact_range(slider, i, R, cfg.contact_margin_m)
        if span is None:
            continue
        v0, v1 = slider.face(i)
        modes.append(
            FaceContactMode(
                name=f"face_{i}",
                face=i,
                v0=v0 / rho,
                v1=v1 / rho,
                normal=slider.face_normal(i),
                contact_range=span,
                radius=R / rho,
                mu=cfg.physics.friction_pusher,
                vertices=slider.outline / rho,
                num_knots=cfg.knots_face,
                half_workspace=0.5 * cfg.workspace_m / rho,
                max_force=cfg.max_step_translation_m / rho,
                max_rotation=cfg.max_step_rotation_rad,
                costs=cfg.costs,
                integration=cfg.integration,
            )
        )
    if not modes:
        raise InputError(f"no face of slider {slider.name!r} can be touched by a pusher of radius {R} m.")
    return modes


class _Builder:
    """Adds modes to a :class:`ModeGraph` and wires it; ``depth``: the branch depth the
    graphs are cut at (0: the whole graph), which decides what is localized unless
    ``localize`` names it."""

    def __init__(self, problem: PushingProblem, depth: int = 0, localize: tuple[str, ...] | None = None) -> None:
        cfg, rho = problem.config, problem.rho
        self.problem, self.cfg = problem, cfg
        self.half_ws = 0.5 * cfg.workspace_m / rho
        regions = collision_free_regions(problem.slider, cfg.physics.pusher_radius_m, problem.region_half_side_m)
        self.regions = [_scaled_region(r, rho) for r in regions]
        self.region_of_face = {f: k for k, r in enumerate(self.regions) for f in r.faces}
        self.adjacency = region_adjacency(self.regions)
        src = problem.port_value(problem.start, problem.pusher_start)
        tgt = problem.port_value(problem.goal, problem.pusher_goal)
        self.ports = {"start": src, "goal": tgt}
        self._cache = ProgramCache()
        self.new_graph()
        self.faces = [m for m in face_modes(problem) if m.face in self.region_of_face]
        self._relaxed: dict[tuple, tuple[FaceContactMode, object, VertexProgram]] = {}
        self._free: dict[tuple[int, str | None], tuple[NonCollisionMode, VertexProgram]] = {}
        self.count = contact_budget(cfg, len(self.faces))
        self.localize = localized_variables(cfg, depth) if localize is None else tuple(localize)
        self.start_equals_goal = bool(np.allclose(src[:4], tgt[:4], atol=1e-9))
        self.start_regions = [k for k, r in enumerate(self.regions) if r.contains(src[4:])]
        self.goal_regions = [k for k, r in enumerate(self.regions) if r.contains(tgt[4:])]
        if not self.start_regions:
            raise InputError(
                f"pusher start {problem.pusher_start.tolist()} lies in no collision-free region "
                "of the slider at its start pose (too close to a corner?)."
            )
        if not self.goal_regions:
            raise InputError(
                f"pusher goal {problem.pusher_goal.tolist()} lies in no collision-free region "
                "of the slider at its goal pose (too close to a corner?)."
            )

    def new_graph(self) -> None:
        """Start an empty graph holding the source and the target (the modes' relaxed
        programs stay cached: graphs of one builder share them)."""
        self.mg = ModeGraph(graph=ConvexGraph(cache=self._cache), regions=self.regions)
        for name, port in ((SOURCE, "start"), (TARGET, "goal")):
            value = self.ports[port]
            if self.cfg.pose_moments:
                value = np.concatenate([value, pose_moments(value[:4], None).astype(float)])
            self.mg.graph.add_point(name, value)

    def add_faces(self, tag: str = "", first: bool = False, last: bool = False) -> list[FaceContactMode]:
        """One relaxed face-contact vertex per usable face, named ``face_<i><tag>``.

        ``first``/``last`` fix the slider pose at the first/last knot to the start/goal.
        """
        return [self.add_face(m, m.name + tag, first, last) for m in self.faces]

    def add_face(self, base: FaceContactMode, name: str, first: bool, last: bool, arc: tuple[int, float, float] | None = None) -> FaceContactMode:
        """A vertex ``name`` for the contact mode ``base``, its QCQP relaxed once per variant.

        Vertices of the same face, the same fixed knots and the same heading ``arc``
        (:attr:`FaceContactMode.heading_arc`) share one relaxed program (one
        ``VertexProgram``); the graph gives each vertex its own copy of the variables.
        """
        from pydrake.solvers import MathematicalProgram

        key = (base.face, first, last, arc)
        if key not in self._relaxed:
            first_pose = tuple(self.ports["start"][:4]) if first else None
            last_pose = tuple(self.ports["goal"][:4]) if last else None
            mode = replace(base, first_pose=first_pose, last_pose=last_pose, heading_arc=arc)
            prog = MathematicalProgram()
            variables = mode.add_to(prog, redundant=True)
            relaxation = relax(prog, mode.groups(variables), self.cfg.relaxation)
            for kind in self.localize:
                for variable, bounds in mode.localizable(variables)[kind]:
                    localize_bounded(relaxation, variable, *bounds)
            ports = mode.ports(variables)
            if self.cfg.pose_moments:
                ports = _with_moments(ports, mode.moment_ports(variables, relaxation))
            self._relaxed[key] = (mode, relaxation, VertexProgram(relaxation.program, ports, variables))
        mode, relaxation, vp = self._relaxed[key]
        mode = replace(mode, name=name)
        self.mg.graph.add_vertex(name, vp, on_out_edges=self.cfg.graph_layout == "tree")
        self.mg.modes[name] = mode
        self.mg.relaxations[name] = relaxation
        return mode

    def add_free(self, name: str, region: int, pose: str | None = None) -> str:
        """A non-collision vertex in ``region``; ``pose`` = "start"/"goal" fixes the slider.

        Vertices of the same region and pose share one program (as face vertices share
        their relaxation); the graph gives each its own copy of the variables.
        """
        from pydrake.solvers import MathematicalProgram

        key = (region, pose)
        if key not in self._free:
            fixed = None if pose is None else tuple(self.ports[pose][:4])
            mode = NonCollisionMode(name, self.regions[region], self.cfg.free_steps, self.half_ws, self.cfg.costs, fixed)
            prog = MathematicalProgram()
            variables = mode.add_to(prog, moments=self.cfg.pose_moments)
            ports = mode.ports(variables)
            if self.cfg.pose_moments:
                ports = _with_moments(ports, mode.moment_ports(variables))
            self._free[key] = (mode, VertexProgram(prog, ports, variables))
        mode, vp = self._free[key]
        self.mg.graph.add_vertex(name, vp)
        self.mg.modes[name] = replace(mode, name=name)
        return name

    def region_copy(self, tag: str, pose: str | None = None) -> list[str]:
        """One non-collision vertex per region, joined where regions overlap."""
        g = self.mg.graph
        names = [self.add_free(f"free_{tag}_r{k}", k, pose) for k in range(len(self.regions))]
        for k, l in self.adjacency:
            g.add_edge(names[k], names[l])
            g.add_edge(names[l], names[k])
        return names

    def wire_region_ends(self, first: list[FaceContactMode], last: list[FaceContactMode]) -> None:
        """Approach copy (slider at the start) and retreat copy (slider at the goal)."""
        g, rf = self.mg.graph, self.region_of_face
        start, end = self.region_copy("start", "start"), self.region_copy("end", "goal")
        for k in self.start_regions:
            g.add_edge(SOURCE, start[k], port_u="state")
        for k in self.goal_regions:
            g.add_edge(end[k], TARGET, port_v="state")
            if self.start_equals_goal:
                g.add_edge(start[k], TARGET, port_v="state")
        for f in first:
            g.add_edge(start[rf[f.face]], f.name)
        for f in last:
            g.add_edge(f.name, end[rf[f.face]])

    def wire_pairs(self, faces: list[FaceContactMode]) -> None:
        """The talk's transitions: a region copy per pair of faces, both ways."""
        g, rf = self.mg.graph, self.region_of_face
        for fi, fj in combinations(faces, 2):
            names = self.region_copy(f"{fi.face}_{fj.face}")
            for f in (fi, fj):
                g.add_edge(f.name, names[rf[f.face]])
                g.add_edge(names[rf[f.face]], f.name)

    def wire_exits(self, before: list[FaceContactMode], after: list[FaceContactMode]) -> None:
        """A region copy per face of ``before`` leading to every other face of ``after``."""
        g, rf = self.mg.graph, self.region_of_face
        for fi in before:
            names = self.region_copy(f"exit_{fi.name}")
            g.add_edge(fi.name, names[rf[fi.face]])
            for fj in after:
                if fj.face != fi.face:
                    g.add_edge(names[rf[fj.face]], fj.name)

    def heading_arcs(self, port: str, knot: int, sectors: int) -> list[tuple[int, float, float] | None]:
        """``sectors`` arcs of equal width covering every heading the slider can have
        at ``knot`` of a push that starts (``port`` "start") or ends ("goal") at that
        port's pose: within (knots_face − 1) · max_step_rotation_rad of its heading, as
        (knot, θ_mid, half-width); [None] for one sector."""
        if sectors <= 1:
            return [None]
        c, s = self.ports[port][2:4]
        centre = float(np.arctan2(s, c))
        reach = min(np.pi, (self.cfg.knots_face - 1) * self.cfg.max_step_rotation_rad)
        half = reach / sectors
        return [(knot, centre - reach + (2 * j + 1) * half, half) for j in range(sectors)]

    def routes(self, start: int, slack: int) -> list[tuple[int, ...]]:
        """Simple region paths from ``start`` at most ``slack`` regions longer than the shortest.

        A path too long for its end region is too long for every extension of it
        (shortest distances grow by at most one per region), so the search prunes there.
        """
        neighbours: dict[int, list[int]] = {k: [] for k in range(len(self.regions))}
        for k, l in self.adjacency:
            neighbours[k].append(l)
            neighbours[l].append(k)
        distance, frontier = {start: 1}, [start]
        while frontier:
            reached = []
            for k in frontier:
                for l in neighbours[k]:
                    if l not in distance:
                        distance[l] = distance[k] + 1
                        reached.append(l)
            frontier = reached
        found, stack = [], [(start,)]
        while stack:
            path = stack.pop()
            if len(path) > distance[path[-1]] + slack:
                continue
            found.append(path)
            stack.extend(path + (l,) for l in neighbours[path[-1]] if l not in path)
        return found

    def trie(self, source: str | list[str], root: int, targets: set[int], tag: str, pose: str | None = None) -> dict[tuple[int, ...], str]:
        """Region vertices for every route prefix from region ``root`` to a region of ``targets``.

        ``source`` (or each of several: the copies of one face vertex) feeds the root; each
        route prefix has its own vertex, so flows only split along the trie and never
        merge. Returns {route: vertex name}.
        """
        g = self.mg.graph
        routes = self.routes(root, self.cfg.route_slack)
        useful = {r[:n] for r in routes if r[-1] in targets for n in range(1, len(r) + 1)}
        names: dict[tuple[int, ...], str] = {}
        for route in sorted(useful, key=len):
            names[route] = self.add_free(f"free_{tag}_r{'-'.join(map(str, route))}", route[-1], pose)
            if len(route) == 1:
                for u in [source] if isinstance(source, str) else source:
                    g.add_edge(u, names[route], port_u="state" if u == SOURCE else "last")
            else:
                g.add_edge(names[route[:-1]], names[route])
        return names

    def wire_tree(self, count: int, prefix: tuple[int, ...] = (), exact: bool = False, sectors: int = 1) -> None:
        """The ``"tree"`` layout: one vertex per contact history (see module docstring);
        with ``prefix`` only the paths whose contact sequence starts with it (``exact``:
        equals it); ``sectors``: see :meth:`BranchBuilder.build`."""
        g, rf = self.mg.graph, self.region_of_face
        firsts = [f for f in self.faces if not prefix or f.face == prefix[0]]
        face_regions = {rf[f.face] for f in firsts}
        approach: dict[tuple[int, ...], str] = {}
        for k in self.start_regions:
            approach |= self.trie(SOURCE, k, face_regions | set(self.goal_regions), f"start{k}", "start")
        if self.start_equals_goal:
            for route, name in approach.items():
                if route[-1] in self.goal_regions:
                    g.add_edge(name, TARGET, port_v="state")
        for base in firsts:
            self.wire_history(base, (base.face,), approach, count, prefix, exact, sectors)

    def wire_history(
        self,
        base: FaceContactMode,
        history: tuple[int, ...],
        entries: dict,
        count: int,
        prefix: tuple[int, ...] = (),
        exact: bool = False,
        sectors: int = 1,
    ) -> None:
        """Vertices of face ``base`` after the faces ``history[:-1]``, entered from ``entries``.

        ``entries`` maps routes to region vertices; those ending in front of the face lead
        to it. The final variant ends at the goal and retreats through its own trie; the
        going one leaves through a trie towards every other face and recurses. Histories
        shorter than ``prefix`` have no final variant and go on to its next face only; with
        ``exact`` the history equal to ``prefix`` has no going variant.
        """
        g, rf = self.mg.graph, self.region_of_face
        tag = "-".join(map(str, history))
        first, n = len(history) == 1, len(history)
        finals, goings = [], []
        if n >= len(prefix):
            arcs = self.heading_arcs("goal", 0, sectors) if n > 1 else [None]
            finals = [self.add_face(base, sector_name(f"face_{base.face}_t{tag}_last", j, arcs), first, True, arc) for j, arc in enumerate(arcs)]
        if n < count and not (exact and n == len(prefix)):
            arcs = self.heading_arcs("start", self.cfg.knots_face - 1, sectors) if n == 1 else [None]
            goings = [self.add_face(base, sector_name(f"face_{base.face}_t{tag}", j, arcs), first, False, arc) for j, arc in enumerate(arcs)]
        for route, name in entries.items():
            if route[-1] == rf[base.face]:
                for v in finals + goings:
                    g.add_edge(name, v.name)
        if finals:
            retreat = self.trie([v.name for v in finals], rf[base.face], set(self.goal_regions), f"end_t{tag}", "goal")
            for route, name in retreat.items():
                if route[-1] in self.goal_regions:
                    g.add_edge(name, TARGET, port_v="state")
        if not goings:
            return
        nexts = [f for f in self.faces if f.face != base.face and (n >= len(prefix) or f.face == prefix[n])]
        exits = self.trie([v.name for v in goings], rf[base.face], {rf[f.face] for f in nexts}, f"t{tag}")
        for nxt in nexts:
            self.wire_history(nxt, history + (nxt.face,), exits, count, prefix, exact, sectors)


SECTOR_MARK = "~h"
"""Separates a face vertex's name from the index of its heading arc (:func:`sector_name`)."""


def sector_name(name: str, index: int, arcs: list) -> str:
    """``name``, or for one of several heading arcs ``name~h<index>``."""
    return name if len(arcs) == 1 else f"{name}{SECTOR_MARK}{index}"


def plain_path(path: tuple[str, ...]) -> tuple[str, ...]:
    """``path`` with each heading-arc copy named as the vertex it copies (the path of the
    plain branches that the rounding restricts)."""
    return tuple(name.split(SECTOR_MARK)[0] for name in path)


def face_histories(num_faces: int, contacts: int) -> int:
    """Σ_{k=1..K} F (F − 1)^{k−1}: sequences of up to K contacts, no face twice in a row."""
    return sum(num_faces * (num_faces - 1) ** (k - 1) for k in range(1, contacts + 1))


def contact_budget(config, num_faces: int) -> int:
    """The ``max_contacts`` in effect (see :class:`~contactplan.pushing.config.PushingConfig`)."""
    if config.max_contacts is not None:
        return config.max_contacts
    if config.graph_layout != "tree":
        return 3
    fitting = [k for k in (1, 2, 3) if face_histories(num_faces, k) <= config.max_histories]
    return max(fitting, default=1)


def localized_variables(config, depth: int) -> tuple[str, ...]:
    """The face-mode variables whose localizing matrices are added: ``config.localize``,
    or where that is None, the contact point when the tree is relaxed in branches
    (``depth`` ≥ 1), and nothing otherwise (see
    :class:`~contactplan.pushing.config.PushingConfig`)."""
    if config.localize is not None:
        return config.localize
    return ("contact_point",) if config.graph_layout == "tree" and depth >= 1 else ()


def build_mode_graph(problem: PushingProblem) -> ModeGraph:
    """Build and relax every mode, then wire the graph (see module docstring)."""
    start_time = time.perf_counter()
    builder = _Builder(problem)
    layout, count = problem.config.graph_layout, builder.count
    if layout == "layered":
        # The k-th contact is either followed by another one ("going", k < K) or is the
        # last one ("final": it ends at the goal pose); the first starts at the start pose.
        going = [builder.add_faces(f"_c{k + 1}", first=k == 0) for k in range(count - 1)]
        final = [builder.add_faces(f"_c{k + 1}_last", first=k == 0, last=True) for k in range(count)]
        entering = [(going[k] if k < count - 1 else []) + final[k] for k in range(count)]
        builder.wire_region_ends(entering[0], [f for layer in final for f in layer])
        for k in range(count - 1):
            builder.wire_exits(going[k], entering[k + 1])
    elif layout == "tree":
        builder.wire_tree(count)
    else:
        faces = builder.add_faces()
        builder.wire_region_ends(faces, faces)
        if layout == "exits":
            builder.wire_exits(faces, faces)
        else:
            builder.wire_pairs(faces)
    mg = _finish(builder, count)
    mg.build_time_s = time.perf_counter() - start_time
    log.info("graph built: %s in %.2f s", mg.size, mg.build_time_s)
    return mg


def build_branches(problem: PushingProblem, depth: int, localize: tuple[str, ...] | None = None) -> list[ModeGraph]:
    """The ``"tree"`` split by its first ``depth`` contacts (at most ``max_contacts``): one
    graph per contact sequence h of length ``depth`` holding the paths that start with h,
    and one per shorter sequence holding exactly the paths that make those contacts. The
    branches share no vertex but the source and the target (each has its own copy of the
    routes it needs), and they share the modes' relaxed programs. ``localize``: the
    localized face-mode variables (None: :func:`localized_variables`).

    Every path of the tree lies in exactly one branch, so min_b L_b over the branches'
    relaxation bounds L_b is a lower bound on every plan. It is at least the whole tree's
    L (a branch's relaxed flows are relaxed flows of the tree) and often above it: in a
    branch no flow can split between contact sequences above ``depth``, which the
    relaxation of the tree exploits where a route vertex feeds several faces. Box 0–3,
    loaded VM: L 12.33 / 18.84 / 14.50 / 18.76 for the tree, the same for depth 1, and
    12.47 / 19.71 / 15.19 / 19.32 for depth 2 (+1.1–4.8 %), the 16 branches solved one
    after the other in 5.6–8.1 s against 7.9–9.2 s for the tree.

    Raises:
        InputError: the layout is not ``"tree"``, or ``depth`` < 1.
    """
    start_time = time.perf_counter()
    builder = BranchBuilder(problem, depth, localize)
    branches = [builder.build(prefix, exact) for prefix, exact in builder.sequences]
    elapsed = time.perf_counter() - start_time
    for b in branches:
        b.build_time_s = elapsed / len(branches)
    log.info("%d branches built (%d vertices) in %.2f s", len(branches), sum(b.size["vertices"] for b in branches), elapsed)
    return branches


class BranchBuilder:
    """Builds the branches of one tree (:func:`build_branches`) one at a time, on demand;
    the branches it builds share the modes' relaxed programs.

    Attributes:
        sequences: (contact sequence h, exact) of every branch, in a fixed order.
        localize: the localized face-mode variables.

    Raises:
        InputError: the layout is not ``"tree"``, or ``depth`` < 1.
    """

    def __init__(self, problem: PushingProblem, depth: int, localize: tuple[str, ...] | None = None) -> None:
        if problem.config.graph_layout != "tree":
            raise InputError(f"branches need the 'tree' layout; got {problem.config.graph_layout!r}.")
        if depth < 1:
            raise InputError(f"branches split by at least one contact; got depth {depth}.")
        self._builder = _Builder(problem, depth, localize)
        self._fresh = True
        self.localize = self._builder.localize
        self._faces = [f.face for f in self._builder.faces]
        self.sequences = _branch_sequences(self._faces, min(depth, self._builder.count))

    def sequences_of(self, prefix: tuple[int, ...], exact: bool) -> list[tuple[tuple[int, ...], bool]]:
        """The whole contact sequences (h, True), and those of ``max_contacts`` contacts,
        that the branch (``prefix``, ``exact``) holds: its paths, one part per sequence."""
        count = self._builder.count
        if exact or len(prefix) >= count:
            return [(prefix, exact)]
        out = [(prefix, True)]
        for face in self._faces:
            if face != prefix[-1]:
                out += self.sequences_of(prefix + (face,), False)
        return out

    def build(self, prefix: tuple[int, ...], exact: bool, sectors: int = 1) -> ModeGraph:
        """The branch of the paths whose contacts start with ``prefix`` (are exactly it);
        with ``sectors`` > 1 the first contact's going vertex and every final vertex after
        another contact are copied once per arc of the heading at their joint
        (:meth:`_Builder.heading_arcs`)."""
        builder = self._builder
        if not self._fresh:
            builder.new_graph()
        self._fresh = False
        builder.wire_tree(builder.count, prefix, exact, sectors)
        branch = _finish(builder, builder.count)
        branch.branch = (prefix, exact)
        return branch


def _branch_sequences(faces: list[int], depth: int) -> list[tuple[tuple[int, ...], bool]]:
    """(h, exact) for every contact sequence h (no face twice in a row): exactly h when
    shorter than ``depth``, every path starting with h when of length ``depth``."""
    out, level = [], [(f,) for f in faces]
    for n in range(1, depth + 1):
        out += [(h, n < depth) for h in level]
        level = [h + (f,) for h in level for f in faces if f != h[-1]]
    return out


def _finish(builder: _Builder, count: int) -> ModeGraph:
    mg = builder.mg
    mg.max_contacts = count if builder.cfg.graph_layout in ("tree", "layered") else 0
    mg.localize = builder.localize
    return mg
