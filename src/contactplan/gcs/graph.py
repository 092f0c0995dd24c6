"""A name-addressed graph of convex programs, and its pydrake ``GraphOfConvexSets``.

Each vertex is given as a convex ``MathematicalProgram`` (:class:`VertexProgram`). Its
linear constraints become the vertex set (an ``HPolyhedron``, whose perspective is
A z ≤ b φ); every other convex constraint (PSD, Lorentz cones) and every cost is
attached to the vertex, so Drake applies the perspective transform to all of them.
Vertices placing the same program object share its parsed form (set, bindings; the same
``VertexProgram`` also its ports as affine maps), and each edge equates its two ports with one linear-equality binding: on the
box's tree (283 vertices, 370 edges) this builds the graph 2.3 times faster than parsing
every vertex and adding one symbolic formula per port entry. Graphs built from the same
programs (the branches of a tree) can share one :class:`ProgramCache`.

The graph itself is names, parsed programs and port equations: what the relaxation
(:mod:`~contactplan.gcs.relaxation`) and the restrictions (:meth:`ConvexGraph.restriction`)
are assembled from. The ``GraphOfConvexSets`` holding the same vertices, edges and
φ constraints (:meth:`ConvexGraph.drake`) is built on first use, for the solvers other
than Clarabel and the fallbacks that go through Drake, and kept up to date after; a
graph relaxed only by Clarabel never builds it.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from contactplan.errors import InputError


@dataclass
class VertexProgram:
    """A convex program to place on a vertex.

    Attributes:
        program: convex pydrake ``MathematicalProgram`` (linear, PSD and Lorentz-cone
            constraints; linear and convex quadratic costs).
        ports: named vectors of affine symbolic expressions in the program's variables
            (e.g. ``"first"``/``"last"`` state); edges equate ports.
        data: anything the domain model wants back with the solution.
    """

    program: object
    ports: dict[str, np.ndarray] = field(default_factory=dict)
    data: object = None


def _linear_rows(prog, bounds_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Stack every linear (in)equality and bound of ``prog`` (only the bounds) as A x ≤ b."""
    n = prog.num_vars()
    rows, rhs = [], []

    def add(A_local, lb, ub, variables):
        idx = prog.FindDecisionVariableIndices(variables)
        A = np.zeros((A_local.shape[0], n))
        A[:, idx] = A_local
        for sign, bound in ((1.0, ub), (-1.0, lb)):
            keep = np.isfinite(bound)
            if np.any(keep):
                rows.append(sign * A[keep])
                rhs.append(sign * bound[keep])

    for b in prog.bounding_box_constraints():
        e = b.evaluator()
        add(np.eye(len(b.variables())), e.lower_bound(), e.upper_bound(), b.variables())
    for b in [] if bounds_only else list(prog.linear_constraints()) + list(prog.linear_equality_constraints()):
        e = b.evaluator()
        add(e.GetDenseA(), e.lower_bound(), e.upper_bound(), b.variables())
    if not rows:
        return np.zeros((0, n)), np.zeros(0)
    return np.vstack(rows), np.concatenate(rhs)


def _affine_map(prog, exprs) -> tuple[np.ndarray, np.ndarray]:
    """(M, m) with exprs = M x + m, x the decision variables of ``prog`` (numbers give zero rows)."""
    from pydrake.symbolic import DecomposeAffineExpressions, Expression

    exprs = [e if isinstance(e, Expression) else Expression(e) for e in np.ravel(exprs)]
    M, m = DecomposeAffineExpressions(exprs, prog.decision_variables())
    return np.asarray(M, dtype=float).reshape(len(exprs), prog.num_vars()), np.asarray(m, dtype=float)


@dataclass
class _Template:
    """What every vertex placing the same program shares: the set, and the constraints and
    costs as (evaluator, variable indices)."""

    program: object
    set: object
    constraints: list
    costs: list


@dataclass
class ProgramCache:
    """Parsed programs that several :class:`ConvexGraph` objects may share (e.g. the
    branches of one tree): templates by (program, on_out_edges), port maps by
    ``VertexProgram``; each entry holds its key object, so ids stay unique."""

    templates: dict[tuple[int, bool], _Template] = field(default_factory=dict)
    port_maps: dict[int, tuple[VertexProgram, dict]] = field(default_factory=dict)
    copies: dict[int, tuple[object, object]] = field(default_factory=dict)


_CONIC = (
    "positive_semidefinite_constraints",
    "linear_matrix_inequality_constraints",
    "lorentz_cone_constraints",
    "rotated_lorentz_cone_constraints",
)


@dataclass
class DrakeMirror:
    """A :class:`ConvexGraph` as pydrake objects: the ``GraphOfConvexSets`` and its
    vertices and edges by name."""

    gcs: object
    vertices: dict[str, object] = field(default_factory=dict)
    edges: dict[tuple[str, str], object] = field(default_factory=dict)


class ConvexGraph:
    """A graph of convex programs addressed by name (module docstring).

    With ``costs_on_edges`` (the default) the cost ℓ_v of a vertex is charged on each
    incoming edge e, evaluated on that edge's copy of x_v. A path pays the same, but
    the relaxation pays Σ_e φ_e ℓ_v(z_e/φ_e) ≥ φ_v ℓ_v(Σ_e z_e/φ_v): flows entering v
    from different edges can no longer average their states to lower a convex cost,
    which tightens the lower bound.

    Attributes:
        vertices: vertex name → its program (None for a point).
        programs: vertex name → its program, for the program vertices.
        edges: the edges (u, v), in the order they were added.
        forbidden: edges fixed to φ = 0 (:meth:`forbid_entering`).
    """

    def __init__(self, costs_on_edges: bool = True, cache: ProgramCache | None = None) -> None:
        self.costs_on_edges = costs_on_edges
        self._costs: dict[str, list] = {}
        self._on_out_edges: dict[str, tuple[list, list]] = {}
        self._cache = cache if cache is not None else ProgramCache()
        self.vertices: dict[str, VertexProgram | None] = {}
        self.programs: dict[str, VertexProgram] = {}
        self._ports: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
        self._points: dict[str, np.ndarray] = {}
        self._parts: dict[str, _Template] = {}
        self._edge_rows: dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self.forbidden: set[tuple[str, str]] = set()
        self._drake: DrakeMirror | None = None
        self._drake_lock = threading.Lock()

    def add_point(self, name: str, value: np.ndarray, port: str = "state") -> None:
        """A vertex fixed at ``value`` (source or target) exposing it as ``port``."""
        if name in self.vertices:
            raise InputError(f"duplicate vertex name {name!r}")
        value = np.asarray(value, dtype=float)
        self.vertices[name] = None
        self._points[name] = value
        self._ports[name] = {port: (np.eye(len(value)), np.zeros(len(value)))}
        if self._drake is not None:
            self._mirror_vertex(self._drake, name)

    def add_vertex(self, name: str, vp: VertexProgram, on_out_edges: bool = False) -> None:
        """Place the convex program ``vp`` on a new vertex called ``name``.

        With ``on_out_edges`` the vertex set is only the box of the variable bounds, and
        every other constraint and the cost go on each outgoing edge's copy of x_v. A
        path leaves the vertex through exactly one edge, so paths are unchanged; a vertex
        with one incoming and one outgoing edge has both copies equal in the relaxation
        (conservation of flow), so its program is imposed once instead of twice.
        """
        from pydrake.solvers import Binding, Constraint, Cost

        if name in self.vertices:
            raise InputError(f"duplicate vertex name {name!r}")
        template = self._template(vp, on_out_edges)
        self._parts[name] = template
        if on_out_edges:
            self._on_out_edges[name] = (template.constraints, template.costs)
        elif self.costs_on_edges:
            self._costs[name] = template.costs
        self._ports[name] = self._affine_ports(vp)
        self.vertices[name] = vp
        self.programs[name] = vp
        if self._drake is not None:
            self._mirror_vertex(self._drake, name)

    def _template(self, vp: VertexProgram, on_out_edges: bool) -> _Template:
        """The parsed program of ``vp``, once per program object (many vertices of a
        mode graph place the same program: each gets its own copy of the variables)."""
        from pydrake.geometry.optimization import HPolyhedron

        key = (id(vp.program), on_out_edges)  # the template holds the program: ids stay unique
        template = self._cache.templates.get(key)
        if template is not None:
            return template
        prog = vp.program
        A, b = _linear_rows(prog, bounds_only=on_out_edges)
        index = prog.FindDecisionVariableIndices
        constraints = []
        for getter in _CONIC + (("linear_constraints", "linear_equality_constraints") if on_out_edges else ()):
            constraints += [(binding.evaluator(), index(binding.variables())) for binding in getattr(prog, getter)()]
        costs = [(binding.evaluator(), index(binding.variables())) for binding in prog.GetAllCosts()]
        template = _Template(prog, HPolyhedron(A, b), constraints, costs)
        self._cache.templates[key] = template
        return template

    def _affine_ports(self, vp: VertexProgram) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The ports of ``vp`` as affine maps (M, m) of x, once per ``VertexProgram``."""
        cached = self._cache.port_maps.get(id(vp))  # the cache holds vp: ids stay unique
        if cached is None:
            cached = (vp, {port: _affine_map(vp.program, exprs) for port, exprs in vp.ports.items()})
            self._cache.port_maps[id(vp)] = cached
        return cached[1]

    def add_edge(self, u: str, v: str, port_u: str = "last", port_v: str = "first") -> None:
        """Edge u → v with the continuity constraint port_u(x_u) = port_v(x_v)."""
        for endpoint in (u, v):
            if endpoint not in self.vertices:
                raise InputError(f"unknown vertex {endpoint!r} in edge {u!r} -> {v!r}")
        pu = self._ports[u].get(port_u, self._ports[u].get("state"))
        pv = self._ports[v].get(port_v, self._ports[v].get("state"))
        if pu is None or pv is None or pu[0].shape[0] != pv[0].shape[0]:
            raise InputError(f"edge {u!r} -> {v!r}: ports {port_u!r}/{port_v!r} do not match")
        # port_u(x_u) = port_v(x_v): M_u x_u − M_v x_v = m_v − m_u, one equation block on
        # the columns that enter; rows between two constants hold by construction.
        cols_u, cols_v = np.flatnonzero(np.any(pu[0], axis=0)), np.flatnonzero(np.any(pv[0], axis=0))
        A = np.hstack([pu[0][:, cols_u], -pv[0][:, cols_v]])
        rhs = pv[1] - pu[1]
        rows = np.any(A, axis=1)
        if not np.allclose(rhs[~rows], 0.0, atol=1e-9):
            raise InputError(f"edge {u!r} -> {v!r}: the fixed parts of ports {port_u!r}/{port_v!r} differ")
        self._edge_rows[(u, v)] = (A[rows], rhs[rows], cols_u, cols_v)
        if self._drake is not None:
            self._mirror_edge(self._drake, u, v)

    def drake(self) -> DrakeMirror:
        """The graph as a pydrake ``GraphOfConvexSets`` (built on the first call, with the
        φ constraints of :attr:`forbidden`; kept up to date after)."""
        with self._drake_lock:
            if self._drake is None:
                from pydrake.geometry.optimization import GraphOfConvexSets

                mirror = DrakeMirror(GraphOfConvexSets())
                for name in self.vertices:
                    self._mirror_vertex(mirror, name)
                for u, v in self.edges:
                    self._mirror_edge(mirror, u, v)
                for key in self.forbidden:
                    mirror.edges[key].AddPhiConstraint(False)
                self._drake = mirror
            return self._drake

    def _mirror_vertex(self, mirror: DrakeMirror, name: str) -> None:
        from pydrake.geometry.optimization import Point
        from pydrake.solvers import Binding, Constraint, Cost

        if name in self._points:
            mirror.vertices[name] = mirror.gcs.AddVertex(Point(self._points[name]), name)
            return
        template = self._parts[name]
        vertex = mirror.vertices[name] = mirror.gcs.AddVertex(template.set, name)
        if name in self._on_out_edges:
            return
        x = vertex.x()
        for evaluator, idx in template.constraints:
            vertex.AddConstraint(Binding[Constraint](evaluator, x[idx]))
        if not self.costs_on_edges:
            for evaluator, idx in template.costs:
                vertex.AddCost(Binding[Cost](evaluator, x[idx]))

    def _mirror_edge(self, mirror: DrakeMirror, u: str, v: str) -> None:
        from pydrake.solvers import Binding, Constraint, Cost, LinearEqualityConstraint

        edge = mirror.edges[(u, v)] = mirror.gcs.AddEdge(mirror.vertices[u], mirror.vertices[v], f"{u}->{v}")
        A, rhs, cols_u, cols_v = self._edge_rows[(u, v)]
        if len(rhs):
            variables = np.concatenate([edge.xu()[cols_u], edge.xv()[cols_v]])
            edge.AddConstraint(Binding[Constraint](LinearEqualityConstraint(A, rhs), variables))
        for evaluator, index in self._costs.get(v, []):
            edge.AddCost(Binding[Cost](evaluator, edge.xv()[index]))
        constraints, costs = self._on_out_edges.get(u, ((), ()))
        for evaluator, index in constraints:
            edge.AddConstraint(Binding[Constraint](evaluator, edge.xu()[index]))
        for evaluator, index in costs:
            edge.AddCost(Binding[Cost](evaluator, edge.xu()[index]))

    def restriction(self, path: tuple[str, ...]):
        """The convex restriction to ``path`` as its own ``MathematicalProgram``: each
        vertex's program once (set, constraints, costs), on its own copy of the variables,
        and the port equations of each edge -- the program Drake's
        ``SolveConvexRestriction`` solves, built here so that several can be solved at
        once (Drake's ``SolveInParallel``). Returns (program, {vertex name: its variables
        or, for a point, its value})."""
        from pydrake.solvers import Binding, Constraint, Cost, MathematicalProgram

        prog = MathematicalProgram()
        xs: dict[str, np.ndarray] = {}
        for name in path:
            if name in self._points:
                xs[name] = self._points[name]
                continue
            part = self._parts[name]
            x = prog.NewContinuousVariables(part.program.num_vars(), name)
            prog.AddLinearConstraint(part.set.A(), np.full(part.set.b().shape, -np.inf), part.set.b(), x)
            for evaluator, index in part.constraints:
                prog.AddConstraint(Binding[Constraint](evaluator, x[index]))
            for evaluator, index in part.costs:
                prog.AddCost(Binding[Cost](evaluator, x[index]))
            xs[name] = x
        for u, v in zip(path, path[1:]):
            A, rhs, cols_u, cols_v = self._edge_rows[(u, v)]
            if not len(rhs):
                continue
            # Columns of a point are constants: move them to the right-hand side.
            parts, offset, constant = [], 0, np.zeros(len(rhs))
            for name, cols in ((u, cols_u), (v, cols_v)):
                block = A[:, offset : offset + len(cols)]
                offset += len(cols)
                if name in self._points:
                    constant += block @ self._points[name][cols]
                else:
                    parts.append((block, xs[name][cols]))
            if parts:
                prog.AddLinearEqualityConstraint(np.hstack([b for b, _ in parts]), rhs - constant, np.concatenate([x for _, x in parts]))
        return prog, xs

    @property
    def edges(self):
        """The edges (u, v) in the order they were added (a view of :attr:`edge_rows`'s keys)."""
        return self._edge_rows.keys()

    @property
    def points(self) -> dict[str, np.ndarray]:
        """The fixed vertices (source, target) and their values."""
        return self._points

    @property
    def on_out_edges(self) -> set[str]:
        """Vertices placed with ``on_out_edges``."""
        return set(self._on_out_edges)

    @property
    def edge_rows(self) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Per edge (u, v) the port equations A [x_u[cols_u]; x_v[cols_v]] = rhs as
        (A, rhs, cols_u, cols_v)."""
        return self._edge_rows

    def copy_data(self, name: str):
        """The parsed program of vertex ``name`` (:class:`~contactplan.gcs.blocks.CopyData`),
        once per program object for every graph sharing this graph's cache."""
        from contactplan.gcs.blocks import copy_data
        from contactplan.gcs.cost_bounds import refine_cost_bound

        program = self._parts[name].program
        cached = self._cache.copies.get(id(program))  # the entry holds the program: ids stay unique
        if cached is None:
            cached = self._cache.copies[id(program)] = (program, refine_cost_bound(copy_data(program)))
        return cached[1]

    def vertex_values(self, name: str, result) -> np.ndarray:
        """Values of the program variables of vertex ``name`` in a result of :meth:`drake`'s graph."""
        return np.asarray(self.drake().vertices[name].GetSolution(result), dtype=float)

    def forbid_entering(self, name: str) -> None:
        """Fix φ_e = 0 on every edge into vertex ``name`` (until :meth:`allow_all`)."""
        for key in self.edges:
            if key[1] == name and key not in self.forbidden:
                self.forbidden.add(key)
                if self._drake is not None:
                    self._drake.edges[key].AddPhiConstraint(False)

    def allow_all(self) -> None:
        """Remove every φ constraint set by :meth:`forbid_entering`."""
        if self._drake is not None:
            for key in self.forbidden:
                self._drake.edges[key].ClearPhiConstraints()
        self.forbidden.clear()

    def program_copies(self, name: str) -> int:
        """Edges whose copy of x_v carries the program of vertex ``name`` in the relaxation."""
        out_only = name in self._on_out_edges
        return sum(u == name or (v == name and not out_only) for u, v in self.edges)

    @property
    def size(self) -> dict[str, int]:
        return {"vertices": len(self.vertices), "edges": len(self.edges)}
