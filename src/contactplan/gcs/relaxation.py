"""The convex relaxation of the shortest path problem in a graph of convex sets, as one
sparse conic program (the perspective formulation of Marcucci, Umenberger, Parrilo and
Tedrake, "Shortest paths in graphs of convex sets", in the form Drake's
``GraphOfConvexSets.SolveShortestPath`` builds with ``convex_relaxation``).

For every edge e = (u, v) on a source–target walk: a flow φ_e ∈ [0, 1] and copies
y_e ∈ φ_e X_u, z_e ∈ φ_e X_v (points enter as y_e = φ_e x_u); then

* the vertex sets X_v (box and linear rows; only the box for a vertex placed
  ``on_out_edges``) on every copy;
* the other constraints of v on the copies of its outgoing edges (of its incoming edges
  for the target), the constraints of an ``on_out_edges`` vertex there too;
* v's cost on the copies of its incoming edges (``costs_on_edges``) or of its outgoing
  ones (``on_out_edges``, or without ``costs_on_edges``; incoming ones for the target);
* the ports of e: P_u y_e − P_v z_e = (p_v − p_u) φ_e;
* flow conservation Σ_out φ − Σ_in φ = δ_s(v) − δ_t(v), the degree Σ_out φ ≤ 1 − δ_t(v),
  and spatial conservation Σ_in z_e = Σ_out y_e at every other vertex;
* at a vertex v with edges (v, w) and (w, v) (w neither source nor target), Drake's
  two-cycle cuts: Σ_out φ − φ_vw − φ_wv ∈ [0, 1] and Σ_out y − y_vw − z_wv in that
  multiple of X_v's set (a path through v leaves by (v, w) or by another edge, and then
  did not come from w).

Edges fixed to φ = 0 (:meth:`~contactplan.gcs.graph.ConvexGraph.forbid_entering`) are
left out, and so are edges on no source–target walk and edges next to a vertex whose
program interval propagation proves infeasible (none of them carries a path). Every variable
is a column of one edge (its flow, a copy, an epigraph variable): :class:`Box` records
the box of each for the certificate (:mod:`~contactplan.gcs.certificate`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from contactplan.gcs.blocks import FAMILIES, Block, CopyData, copy_data
from contactplan.gcs.conic import ConicProgram


@dataclass(frozen=True)
class Box:
    """Where every path of the graph lies, embedded in the relaxation's variables: edge
    g's columns satisfy φ_g ∈ [0, 1] and x_i ∈ φ_g [lower_i, upper_i(C)], with
    upper_i(C) = upper_i where finite, else offset_i + slope_i (C + shift) for a path of
    cost at most C (inf where slope_i = 0).

    Attributes:
        group: the edge of every column (−1 for the flow columns).
        lower, upper, slope, offset: per column.
        phi: the flow column of every edge.
        dead: edges next to a vertex whose program is infeasible (no path uses them).
        shift: Σ_v max(0, −(lower bound of v's cost)); inf if one is unbounded below.
    """

    group: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    slope: np.ndarray
    offset: np.ndarray
    phi: np.ndarray
    dead: np.ndarray
    shift: float


@dataclass(frozen=True)
class RelaxationProgram:
    """The relaxation of one graph as a :class:`~contactplan.gcs.conic.ConicProgram`.

    Attributes:
        program: the conic data.
        edges: the edges kept, (u, v) names, in the order of ``box.phi``.
        copies: per edge, the columns of (y_e, z_e) (None for a point).
        box: the box of every column (:class:`Box`).
    """

    program: ConicProgram
    edges: tuple[tuple[str, str], ...]
    copies: dict[tuple[str, str], tuple[np.ndarray | None, np.ndarray | None]]
    box: Box


class _Rows:
    """Rows per cone family, as COO triplets of −L (A = −L, b) in global columns."""

    def __init__(self) -> None:
        self.parts = {f: [] for f in FAMILIES}
        self.count = {f: 0 for f in FAMILIES}
        self.sizes = {f: [] for f in FAMILIES}

    def block(self, block: Block, columns: np.ndarray) -> None:
        for family, (L, sizes) in block.parts.items():
            self.add(family, L.row, columns[L.col], -L.data, np.zeros(L.shape[0]), sizes)

    def add(self, family, rows, cols, vals, rhs, sizes=None) -> None:
        self.parts[family].append((np.asarray(rows) + self.count[family], np.asarray(cols), np.asarray(vals, dtype=float), np.asarray(rhs, dtype=float)))
        self.count[family] += len(rhs)
        self.sizes[family] += sizes if sizes is not None else [len(rhs)]

    def program(self, q: np.ndarray) -> ConicProgram:
        rows, cols, vals, rhs, cones, offset = [], [], [], [], [], 0
        for family in FAMILIES:
            for r, c, v, b in self.parts[family]:
                rows.append(r + offset)
                cols.append(c)
                vals.append(v)
                rhs.append(b)
            offset += self.count[family]
            if family in ("zero", "nonneg"):
                cones.append((family, self.count[family]))
            else:
                cones += [(family, size) for size in self.sizes[family]]
        A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(offset, len(q)))
        return ConicProgram(q, A, np.concatenate(rhs), tuple(cones))


def _walk_edges(graph, source: str, target: str, empty: set[str], preprocessing: bool) -> list[tuple[str, str]]:
    """Edges not forbidden, not next to a vertex whose program is infeasible (``empty``),
    that lie on a source–target walk (with ``preprocessing``, on a graph with cycles:
    that pass :func:`~contactplan.gcs.preprocess.usable_edges`), in insertion order."""
    edges = [e for e in graph.edges if e not in graph.forbidden and e[0] not in empty and e[1] not in empty]
    out, into = {}, {}
    for u, v in edges:
        out.setdefault(u, []).append(v)
        into.setdefault(v, []).append(u)

    def reach(start, nxt):
        seen, stack = {start}, [start]
        while stack:
            for w in nxt.get(stack.pop(), ()):
                if w not in seen:
                    seen.add(w)
                    stack.append(w)
        return seen

    ahead, behind = reach(source, out), reach(target, into)
    kept = [(u, v) for u, v in edges if u in ahead and v in behind]
    if preprocessing and _has_cycle(kept):
        from contactplan.gcs.preprocess import usable_edges

        kept = usable_edges(kept, source, target)
    return kept


def _has_cycle(edges: list[tuple[str, str]]) -> bool:
    """Whether the directed graph of ``edges`` has a cycle (Kahn's algorithm)."""
    indegree: dict[str, int] = {}
    out: dict[str, list[str]] = {}
    for u, v in edges:
        out.setdefault(u, []).append(v)
        indegree[v] = indegree.get(v, 0) + 1
        indegree.setdefault(u, 0)
    ready = [n for n, d in indegree.items() if d == 0]
    seen = 0
    while ready:
        seen += 1
        for w in out.get(ready.pop(), ()):
            indegree[w] -= 1
            if indegree[w] == 0:
                ready.append(w)
    return seen < len(indegree)


def _roles(graph, name: str, side: str, target: str) -> tuple[bool, bool]:
    """(constraints, cost) carried by the copy of vertex ``name`` on the ``side`` ("out":
    y of an outgoing edge, "in": z of an incoming one)."""
    on_out = name in graph.on_out_edges
    if side == "out":
        return (True, on_out or not graph.costs_on_edges) if name != target else (False, False)
    if on_out:
        return False, False
    return name == target, graph.costs_on_edges or name == target


def assemble(graph, source: str, target: str, preprocessing: bool = False) -> RelaxationProgram:
    """The relaxation of ``graph`` from ``source`` to ``target`` (module docstring);
    ``preprocessing`` as Drake's (:mod:`~contactplan.gcs.preprocess`)."""
    data: dict[str, CopyData] = {name: graph.copy_data(name) for name in graph.vertices if name not in graph.points}
    edges = _walk_edges(graph, source, target, {name for name, d in data.items() if d.bounds.empty}, preprocessing)
    rows = _Rows()
    q, box_cols = [], []  # objective pieces; (columns, group, lower, upper, slope, offset)
    next_col = 0
    copies, phi = {}, np.zeros(len(edges), dtype=int)
    dead = np.zeros(len(edges), dtype=bool)

    def new(count):
        nonlocal next_col
        cols = np.arange(next_col, next_col + count)
        next_col += count
        return cols

    for g, (u, v) in enumerate(edges):
        phi[g] = new(1)[0]
        box_cols.append((phi[g : g + 1], -1, np.zeros(1), np.ones(1), np.zeros(1), np.full(1, np.inf)))
        q.append((phi[g : g + 1], np.zeros(1)))
        pair = []
        for name, side in ((u, "out"), (v, "in")):
            if name in graph.points:
                pair.append(None)
                continue
            d = data[name]
            constraints, cost = _roles(graph, name, side, target)
            x = new(d.form.num_vars)
            local = np.concatenate([[phi[g]], x] + ([new(1)] if cost and d.form.cost_factor is not None else []))
            rows.block(d.box, local)
            if name not in graph.on_out_edges or constraints:
                rows.block(d.linear, local)
            if constraints:
                rows.block(d.cones, local)
            b = d.bounds
            box_cols.append((x, g, b.lower, b.upper, b.slope, b.offset))
            if cost:
                q.append((local[: 1 + d.form.num_vars], d.objective))
                if d.form.cost_factor is not None:
                    rows.block(d.cost, local)
                    q.append((local[-1:], np.ones(1)))
                    upper = d.epigraph_upper
                    box_cols.append((local[-1:], g, np.zeros(1), np.full(1, upper), np.full(1, 0.0 if np.isfinite(upper) else 1.0), np.zeros(1)))
            dead[g] |= b.empty
            pair.append(x)
        copies[(u, v)] = tuple(pair)
        _ports(graph, rows, u, v, phi[g], pair)
    _flows(graph, rows, edges, phi, copies, source, target, data)
    objective = np.zeros(next_col)
    for cols, values in q:
        np.add.at(objective, cols, values)
    program = rows.program(objective)
    lower_costs = [data[n].bounds.cost_lower for n in data if not data[n].bounds.empty]
    shift = float(sum(max(0.0, -c) for c in lower_costs)) if all(np.isfinite(lower_costs)) else np.inf
    return RelaxationProgram(program, tuple(edges), copies, _box(box_cols, next_col, phi, dead, shift))


def _box(parts, n, phi, dead, shift) -> Box:
    group, lower, upper, slope, offset = np.full(n, -1), np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, np.inf)
    for cols, g, lo, hi, s, o in parts:
        group[cols], lower[cols], upper[cols], slope[cols], offset[cols] = g, lo, hi, s, o
    return Box(group, lower, upper, slope, offset, phi, dead, shift)


def _ports(graph, rows: _Rows, u: str, v: str, phi: int, pair) -> None:
    """P_u y_e − P_v z_e − (p_v − p_u) φ_e = 0 (a point's copy is its value times φ_e)."""
    A, rhs, cols_u, cols_v = graph.edge_rows[(u, v)]
    if not len(rhs):
        return
    constant = -rhs.copy()
    blocks = []
    offset = 0
    for name, cols, copy in ((u, cols_u, pair[0]), (v, cols_v, pair[1])):
        block = A[:, offset : offset + len(cols)]
        offset += len(cols)
        if copy is None:
            constant += block @ graph.points[name][cols]
        else:
            blocks.append((block, copy[cols]))
    r, c, val = [], [], []
    for block, columns in blocks + [(constant.reshape(-1, 1), np.array([phi]))]:
        nz = np.nonzero(block)
        r.append(nz[0])
        c.append(columns[nz[1]])
        val.append(block[nz])
    rows.add("zero", np.concatenate(r), np.concatenate(c), np.concatenate(val), np.zeros(len(rhs)))


def _flows(graph, rows: _Rows, edges, phi, copies, source, target, data) -> None:
    """Conservation of flow, degrees, spatial conservation and two-cycle cuts."""
    out, into = {}, {}
    for g, (u, v) in enumerate(edges):
        out.setdefault(u, []).append(g)
        into.setdefault(v, []).append(g)
    for name in graph.vertices:
        o, i = out.get(name, []), into.get(name, [])
        if not o and not i:
            continue
        delta = (name == source) - (name == target)
        rows.add("zero", np.zeros(len(o) + len(i), dtype=int), phi[o + i], [1.0] * len(o) + [-1.0] * len(i), [delta])
        if o:
            rows.add("nonneg", np.zeros(len(o), dtype=int), phi[o], np.ones(len(o)), [0.0 if name == target else 1.0])
        if name in (source, target) or name in graph.points:
            continue
        n = data[name].form.num_vars
        cols = [copies[edges[g]][1] for g in i] + [copies[edges[g]][0] for g in o]
        signs = [1.0] * len(i) + [-1.0] * len(o)
        rows.add(
            "zero",
            np.tile(np.arange(n), len(cols)),
            np.concatenate(cols),
            np.repeat(signs, n),
            np.zeros(n),
        )
        _two_cycles(graph, rows, name, edges, phi, copies, o, i, source, target, data[name])
    # 0 ≤ φ ≤ 1
    m = len(edges)
    rows.add("nonneg", np.arange(m), phi, -np.ones(m), np.zeros(m))
    rows.add("nonneg", np.arange(m), phi, np.ones(m), np.ones(m))


def _two_cycles(graph, rows, name, edges, phi, copies, o, i, source, target, d: CopyData) -> None:
    """Drake's cuts at ``name`` for every pair of edges (name, w), (w, name)."""
    back = {edges[g][0]: g for g in i}
    for g_out in o:
        w = edges[g_out][1]
        if w in (source, target) or w not in back:
            continue
        g_in = back[w]
        others = [g for g in o if g != g_out]
        scale_cols = np.concatenate([phi[others], [phi[g_in]]]).astype(int)
        scale_vals = np.concatenate([np.ones(len(others)), [-1.0]])
        # 0 ≤ Σ_out φ − φ_vw − φ_wv ≤ 1
        rows.add("nonneg", np.zeros(len(scale_cols), dtype=int), scale_cols, -scale_vals, [0.0])
        rows.add("nonneg", np.zeros(len(scale_cols), dtype=int), scale_cols, scale_vals, [1.0])
        # Σ_out y − y_vw − z_wv ∈ (Σ_out φ − φ_vw − φ_wv) X (the set's rows on combined columns)
        n = d.form.num_vars
        ys = [(copies[edges[g]][0], 1.0) for g in others] + [(copies[edges[g_in]][1], -1.0)]
        set_block = d.box if name in graph.on_out_edges else _merged(d.box, d.linear)
        for family, (L, _) in set_block.parts.items():
            rr, cc, vv = [], [], []
            phi_part = L.col == 0
            for sc_col, sc_val in zip(scale_cols, scale_vals):
                rr.append(L.row[phi_part])
                cc.append(np.full(phi_part.sum(), sc_col))
                vv.append(-L.data[phi_part] * sc_val)
            x_part = (L.col >= 1) & (L.col <= n)
            for cols, sign in ys:
                rr.append(L.row[x_part])
                cc.append(cols[L.col[x_part] - 1])
                vv.append(-L.data[x_part] * sign)
            rows.add(family, np.concatenate(rr), np.concatenate(cc), np.concatenate(vv), np.zeros(L.shape[0]))


def _merged(a: Block, b: Block) -> Block:
    out = Block()
    for block in (a, b):
        for family, (L, sizes) in block.parts.items():
            out.add(family, L, sizes)
    return out
