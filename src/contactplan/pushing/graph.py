"""The contact-mode graph of planar pushing: a tree of contact histories.

Face-contact vertices carry the SDP relaxation of their QCQP (:mod:`contactplan.pushing.modes`);
non-collision vertices are convex programs and enter as they are. Edges impose continuity of
the port (p, c, s, q), followed by the pose's second moments where ``pose_moments`` is on.

There is one face vertex per contact history h = (f_1, …, f_k), k ≤ K = ``max_contacts``,
no face twice in a row, in a "going" variant (another contact follows) and a "final" one (it
ends at the goal pose). The pusher reaches the first face, leaves a going vertex and retreats
from a final one through *tries* of region vertices: one vertex per route prefix
(R_{r(f)}, …) of the region graph, routes at most ``route_slack`` regions longer than the
shortest. Flows therefore only split and never merge (apart from the two routes around the
slider to the same face). Drake's relaxation copies a vertex program once per incident edge
and conserves only the *sum* of the copies, so at a vertex where flows of different histories
merge a relaxed flow could enter with one slider pose and leave with another; on the tree it
cannot. A tree vertex imposes its program on its outgoing edge(s) only
(:meth:`~contactplan.gcs.graph.ConvexGraph.add_vertex`). The tree has
Σ_{k ≤ K} F (F − 1)^{k−1} histories for F faces.

A relaxed flow can still split where one route vertex leads on to several faces: the route's
pusher position is then the average of the positions the parts continue from.
:class:`BranchBuilder` cuts the tree into *branches*, one graph per sequence of its first
contacts, so that no flow splits between those; every path of the tree lies in exactly one
branch. It can also copy the face vertices at a joint between two contacts once per arc of
the slider's heading there (a disjunction the relaxation of one vertex cannot express; the
copies are named by :func:`sector_name`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from contactplan.errors import InputError
from contactplan.gcs.graph import ConvexGraph, ProgramCache, VertexProgram
from contactplan.pushing.config import BuildOptions
from contactplan.pushing.modes import FaceContactMode, NonCollisionMode, pose_moments
from contactplan.pushing.problem import PushingProblem
from contactplan.pushing.regions import Region, region_adjacency
from contactplan.relax.arcs import arc_intersection, split_arcs, two_end_arcs
from contactplan.relax.localizing import localize_bounded
from contactplan.relax.relaxation import relax

SOURCE, TARGET = "source", "target"

MIN_ARC_HALF_WIDTH = 1e-3
"""Half-width (rad) an arc of :meth:`TreeBuilder.joint_arcs` is widened to where the reachable
headings shrink to a point (a wider arc holds every plan too)."""


@dataclass
class ModeGraph:
    """A graph of relaxed modes (one tree or one branch of it), or the branches of one tree
    taken together (:meth:`forest`), and the mode objects behind its vertices.

    Attributes:
        graph: the convex graph (GCS); None for a forest.
        modes: {vertex name: mode}.
        relaxations: {face vertex name: Relaxation} (moment blocks, for tightness).
        branch: in a branch, (h, exact): the paths whose contact sequence starts with h
            (is exactly h); None for the whole tree.
        branches: the branches of a forest.
    """

    graph: ConvexGraph | None
    modes: dict[str, object] = field(default_factory=dict)
    relaxations: dict[str, object] = field(default_factory=dict)
    branch: tuple[tuple[int, ...], bool] | None = None
    branches: list[ModeGraph] = field(default_factory=list)

    @classmethod
    def forest(cls, branches: list[ModeGraph]) -> ModeGraph:
        """The branches of one tree as one mode graph: their modes and relaxations (the
        same objects wherever a name recurs); a path is restricted in its own branch."""
        mg = cls(graph=None, branches=list(branches))
        for b in branches:
            mg.modes.update(b.modes)
            mg.relaxations.update(b.relaxations)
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
        """See :func:`branch_label`; "tree" for the whole tree."""
        return "tree" if self.branch is None else branch_label(*self.branch)


def branch_label(prefix: tuple[int, ...], exact: bool) -> str:
    """"1-2..." for the paths whose contacts start on faces 1, 2; "1-2" for exactly those."""
    return "-".join(map(str, prefix)) + ("" if exact else "...")


def _scaled_region(region: Region, rho: float) -> Region:
    return Region(region.A, region.b / rho, region.faces, region.distance_normal, region.distance_offset / rho)


def _with_moments(ports: dict[str, np.ndarray], moments: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each port followed by the second moments of its pose (``pose_moments``)."""
    return {name: np.concatenate([value, moments[name]]) for name, value in ports.items()}


def face_modes(problem: PushingProblem) -> list[FaceContactMode]:
    """One sticking face-contact mode per face the pusher can touch (non-dimensional)."""
    model, physics, slider, rho = problem.config.model, problem.config.physics, problem.slider, problem.rho
    modes = []
    for i, span in sorted(problem.contact_faces.items()):
        v0, v1 = slider.face(i)
        modes.append(
            FaceContactMode(
                name=f"face_{i}",
                face=i,
                v0=v0 / rho,
                v1=v1 / rho,
                normal=slider.face_normal(i),
                contact_range=span,
                radius=physics.pusher_radius_m / rho,
                mu=physics.friction_pusher,
                vertices=slider.outline / rho,
                num_knots=model.knots_per_contact,
                half_workspace=0.5 * model.workspace_m / rho,
                max_force=model.max_step_translation_m / rho,
                max_rotation=model.max_step_rotation_rad,
                costs=problem.config.costs,
                integration=model.integration,
            )
        )
    return modes


class TreeBuilder:
    """Adds relaxed modes to a :class:`ModeGraph` and wires the tree (module docstring).

    Graphs of one builder share the relaxed programs of their modes (one per face, fixed
    knots and heading arc; one per region and fixed pose) and their parsed form.

    Args:
        problem: the problem.
        options: the build options (relaxation, pose moments).
        localized: whether the face modes' relaxations get the localizing matrices of their
            contact point.
        graph: start an empty graph (False: only the regions, routes and face modes, for
            counting).
        route_slack: the routes' slack (default: the problem's).

    Raises:
        InputError: the pusher's start or goal lies in no collision-free region.
    """

    def __init__(
        self, problem: PushingProblem, options: BuildOptions, localized: bool, graph: bool = True, route_slack: int | None = None
    ) -> None:
        rho = problem.rho
        self.problem, self.options, self.localized = problem, options, localized
        self.model = problem.config.model
        self.count = problem.max_contacts
        self.route_slack = problem.route_slack if route_slack is None else route_slack
        self.half_ws = 0.5 * self.model.workspace_m / rho
        self.regions = [_scaled_region(r, rho) for r in problem.regions]
        self.region_of_face = {f: k for k, r in enumerate(self.regions) for f in r.faces}
        self.adjacency = region_adjacency(self.regions)
        src = problem.port_value(problem.start, problem.pusher_start)
        tgt = problem.port_value(problem.goal, problem.pusher_goal)
        self.ports = {"start": src, "goal": tgt}
        self._cache = ProgramCache()
        self._routes: dict[tuple[int, int], list[tuple[int, ...]]] = {}
        self.faces = face_modes(problem)
        self._relaxed: dict[tuple, tuple[FaceContactMode, object, VertexProgram]] = {}
        self._free: dict[tuple[int, str | None], tuple[NonCollisionMode, VertexProgram]] = {}
        self.start_equals_goal = bool(np.allclose(src[:4], tgt[:4], atol=1e-9))
        self.start_regions = [k for k, r in enumerate(self.regions) if r.contains(src[4:])]
        self.goal_regions = [k for k, r in enumerate(self.regions) if r.contains(tgt[4:])]
        for label, point, found in (("start", problem.pusher_start, self.start_regions), ("goal", problem.pusher_goal, self.goal_regions)):
            if not found:
                raise InputError(
                    f"pusher {label} {point.tolist()} lies in no collision-free region "
                    f"of the slider at its {label} pose (too close to a corner?)."
                )
        if graph:
            self.new_graph()

    def new_graph(self) -> None:
        """Start an empty graph holding the source and the target."""
        self.mg = ModeGraph(graph=ConvexGraph(cache=self._cache))
        for name, port in ((SOURCE, "start"), (TARGET, "goal")):
            value = self.ports[port]
            if self.options.pose_moments:
                value = np.concatenate([value, pose_moments(value[:4], None).astype(float)])
            self.mg.graph.add_point(name, value)

    def add_face(self, base: FaceContactMode, name: str, first: bool, last: bool, arcs: tuple[tuple[int, float, float], ...] = ()) -> FaceContactMode:
        """A vertex ``name`` for the contact mode ``base``; ``first``/``last`` fix the slider
        pose at the first/last knot to the start/goal, ``arcs`` bound the heading at some knots
        (:attr:`FaceContactMode.heading_arcs`). Its QCQP is relaxed once per such variant."""
        from pydrake.solvers import MathematicalProgram

        key = (base.face, first, last, arcs)
        if key not in self._relaxed:
            first_pose = tuple(self.ports["start"][:4]) if first else None
            last_pose = tuple(self.ports["goal"][:4]) if last else None
            mode = replace(base, first_pose=first_pose, last_pose=last_pose, heading_arcs=arcs)
            prog = MathematicalProgram()
            variables = mode.add_to(prog, redundant=True)
            relaxation = relax(prog, mode.groups(variables), self.options.relaxation)
            if self.localized:
                variable, (lower, upper) = mode.localizable(variables)
                localize_bounded(relaxation, variable, lower, upper)
            ports = mode.ports(variables)
            if self.options.pose_moments:
                ports = _with_moments(ports, mode.moment_ports(variables, relaxation))
            self._relaxed[key] = (mode, relaxation, VertexProgram(relaxation.program, ports, variables))
        mode, relaxation, vp = self._relaxed[key]
        mode = replace(mode, name=name)
        self.mg.graph.add_vertex(name, vp, on_out_edges=True)
        self.mg.modes[name] = mode
        self.mg.relaxations[name] = relaxation
        return mode

    def add_free(self, name: str, region: int, pose: str | None = None) -> str:
        """A non-collision vertex in ``region``; ``pose`` = "start"/"goal" fixes the slider.
        Vertices of the same region and pose share one program."""
        from pydrake.solvers import MathematicalProgram

        key = (region, pose)
        if key not in self._free:
            fixed = None if pose is None else tuple(self.ports[pose][:4])
            costs = self.problem.config.costs
            mode = NonCollisionMode(name, self.regions[region], self.model.free_steps, self.half_ws, costs, fixed)
            prog = MathematicalProgram()
            variables = mode.add_to(prog, moments=self.options.pose_moments)
            ports = mode.ports(variables)
            if self.options.pose_moments:
                ports = _with_moments(ports, mode.moment_ports(variables))
            self._free[key] = (mode, VertexProgram(prog, ports, variables))
        mode, vp = self._free[key]
        self.mg.graph.add_vertex(name, vp)
        self.mg.modes[name] = replace(mode, name=name)
        return name

    def joint_arcs(self, before: int, after: int, joint: int, sectors: int) -> list[tuple[tuple[int, float, float], ...]]:
        """Heading arcs of the copies of a face vertex whose knot ``joint`` is a joint with
        ``before`` contacts behind it and at most ``after`` ahead (the goal's end included),
        and whose other end knot is the start (``joint`` last) or the goal (``joint`` 0).

        ``sectors`` = 1: one copy without arcs. More: the headings one contact can turn from
        that fixed end, (knots_per_contact − 1) · max_step_rotation_rad either way, split into
        ``sectors`` arcs of equal width; each arc is cut to its hull of the headings the slider
        can have at the joint at all, within reach of both the start and the goal
        (:func:`~contactplan.relax.arcs.two_end_arcs`; the slider does not turn between
        contacts); an arc holding none of them is dropped (no plan passes there) and the
        widest cut is halved in its place, so that ``sectors`` copies remain (none where no
        heading is reachable). Every copy's set lies inside an uncut arc's, so the bound is at
        least the uncut disjunction's. A copy's arcs, as (knot, θ_mid, half-width), bound the joint and
        each inner knot by the headings within reach of both the joint's arc and the fixed end
        (where that is narrower than the fixed end's reach, which its linear step limits
        already state).
        """
        if sectors <= 1:
            return [()]
        steps, step = self.model.knots_per_contact - 1, self.model.max_step_rotation_rad
        start, goal = (float(np.arctan2(self.ports[port][3], self.ports[port][2])) for port in ("start", "goal"))
        end, end_knot = (start, 0) if joint == steps else (goal, steps)
        reach = min(np.pi, steps * step)
        pieces = two_end_arcs(start, before * steps, goal, after * steps, step)
        cuts = [split_arcs([q for p in pieces for q in arc_intersection(arc, p)], 1) for arc in split_arcs([(end - reach, end + reach)], sectors)]
        cuts = [c[0] for c in cuts if c]
        while cuts and len(cuts) < sectors:  # arcs dropped: halve the widest cut instead
            w = max(range(len(cuts)), key=lambda i: cuts[i][1] - cuts[i][0])
            lo, hi = cuts[w]
            cuts[w : w + 1] = [(lo, 0.5 * (lo + hi)), (0.5 * (lo + hi), hi)]
        copies = []
        for lo, hi in cuts:
            bounds = [(joint, lo, hi)]
            for k in range(1, steps):
                near, far = abs(k - joint) * step, abs(k - end_knot) * step
                inner = split_arcs(arc_intersection((lo - near, hi + near), (end - far, end + far)), 1)
                if inner and inner[0][1] - inner[0][0] < 2 * far - 1e-9:
                    bounds.append((k, *inner[0]))
            copies.append(tuple((k, 0.5 * (a + b), max(0.5 * (b - a), MIN_ARC_HALF_WIDTH)) for k, a, b in bounds))
        return copies

    def routes(self, start: int, slack: int) -> list[tuple[int, ...]]:
        """Simple region paths from ``start`` at most ``slack`` regions longer than the shortest.

        A path too long for its end region is too long for every extension of it
        (shortest distances grow by at most one per region), so the search prunes there.
        Computed once per (start, slack).
        """
        key = (start, slack)
        if key not in self._routes:
            self._routes[key] = self._find_routes(start, slack)
        return self._routes[key]

    def _find_routes(self, start: int, slack: int, limit: float = float("inf")) -> list[tuple[int, ...]]:
        """:meth:`routes`, uncached; stops once more than ``limit`` routes are found."""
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
        while stack and len(found) <= limit:
            path = stack.pop()
            found.append(path)
            n = len(path) + 1
            stack.extend(path + (l,) for l in neighbours[path[-1]] if n <= distance[l] + slack and l not in path)
        return found

    def trie(self, source: str | list[str], root: int, targets: set[int], tag: str, pose: str | None = None) -> dict[tuple[int, ...], str]:
        """Region vertices for every route prefix from region ``root`` to a region of ``targets``.

        ``source`` (or each of several: the copies of one face vertex) feeds the root; each
        route prefix has its own vertex, so flows only split along the trie and never
        merge. Returns {route: vertex name}.
        """
        g = self.mg.graph
        routes = self.routes(root, self.route_slack)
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
            arcs = self.joint_arcs(n - 1, 1, 0, sectors) if n > 1 else [()]
            finals = [self.add_face(base, sector_name(f"face_{base.face}_t{tag}_last", j, arcs), first, True, arc) for j, arc in enumerate(arcs)]
        if n < count and not (exact and n == len(prefix)):
            ahead = (len(prefix) if exact else count) - 1
            arcs = self.joint_arcs(1, ahead, self.model.knots_per_contact - 1, sectors) if n == 1 else [()]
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




class BranchBuilder:
    """Builds the whole tree or its branches one at a time, on demand; every graph it builds
    shares the modes' relaxed programs (see :class:`TreeBuilder` for the arguments).

    Attributes:
        depth: contacts the branches are split by (at most ``max_contacts``).
        sequences: (contact sequence h, exact) of every branch, in a fixed order: exactly h
            where h is shorter than ``depth``, every path starting with h where it has
            ``depth`` contacts.
        localized: whether the face modes are localized.
    """

    def __init__(self, problem: PushingProblem, options: BuildOptions, localized: bool, depth: int) -> None:
        self._builder = TreeBuilder(problem, options, localized)
        self._fresh = True
        self.localized = localized
        self.depth = min(depth, self._builder.count)
        self._faces = [f.face for f in self._builder.faces]
        self.sequences = _branch_sequences(self._faces, self.depth)

    @property
    def max_contacts(self) -> int:
        return self._builder.count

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

    def build(self, prefix: tuple[int, ...] = (), exact: bool = False, sectors: int = 1) -> ModeGraph:
        """The branch of the paths whose contacts start with ``prefix`` (are exactly it; the
        whole tree for the empty prefix); with ``sectors`` > 1 the first contact's going
        vertex and every final vertex after another contact are copied once per arc of the
        heading at their joint (:meth:`TreeBuilder.joint_arcs`)."""
        builder = self._builder
        if not self._fresh:
            builder.new_graph()
        self._fresh = False
        builder.wire_tree(builder.count, prefix, exact, sectors)
        branch = builder.mg
        branch.branch = (prefix, exact) if prefix else None
        return branch


def _branch_sequences(faces: list[int], depth: int) -> list[tuple[tuple[int, ...], bool]]:
    """(h, exact) for every contact sequence h (no face twice in a row): exactly h when
    shorter than ``depth``, every path starting with h when of length ``depth``."""
    out, level = [], [(f,) for f in faces]
    for n in range(1, depth + 1):
        out += [(h, n < depth) for h in level]
        level = [h + (f,) for h in level for f in faces if f != h[-1]]
    return out


SECTOR_MARK = "~h"
"""Separates a face vertex's name from the index of its heading arc (:func:`sector_name`)."""


def sector_name(name: str, index: int, arcs: list) -> str:
    """``name``, or for one of several heading arcs ``name~h<index>``."""
    return name if len(arcs) == 1 else f"{name}{SECTOR_MARK}{index}"


def plain_path(path: tuple[str, ...]) -> tuple[str, ...]:
    """``path`` with each heading-arc copy named as the vertex it copies (the path of the
    plain branches that the rounding restricts)."""
    return tuple(name.split(SECTOR_MARK)[0] for name in path)


