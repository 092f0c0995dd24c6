"""Edges that can lie on a source–target path, as Drake's GCS preprocessing finds them
(Marcucci et al., "Motion planning around obstacles with convex optimization", App. A.2).

Edge (u, v) is kept if there are flows f from the source to u and g from v to the target,
each of one unit with 0 ≤ f, g ≤ 1, such that no vertex receives more than one unit of
f + g and v receives none: a linear feasibility program per edge (HiGHS, through
``scipy.optimize.linprog``). Edges into the source or out of the target are dropped. On an
acyclic graph this keeps exactly the edges with u reachable from the source and the
target reachable from v.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def usable_edges(edges: list[tuple[str, str]], source: str, target: str) -> list[tuple[str, str]]:
    """The edges of ``edges`` that pass the test of the module docstring, in order."""
    from scipy.optimize import linprog

    candidates = [(u, v) for u, v in edges if v != source and u != target]
    names = sorted({n for e in candidates for n in e})
    at = {n: i for i, n in enumerate(names)}
    m, n = len(candidates), len(names)
    out_i = np.array([at[u] for u, _ in candidates], dtype=int)
    in_i = np.array([at[v] for _, v in candidates], dtype=int)
    cols = np.arange(m)
    # Σ_out − Σ_in per vertex, for f (columns 0..m−1) and g (m..2m−1).
    flow = sp.csr_matrix((np.r_[np.ones(m), -np.ones(m)], (np.r_[out_i, in_i], np.r_[cols, cols])), shape=(n, m))
    incoming = sp.csr_matrix((np.ones(m), (in_i, cols)), shape=(n, m))
    A_eq = sp.vstack([sp.hstack([flow, sp.csr_matrix((n, m))]), sp.hstack([sp.csr_matrix((n, m)), flow])]).tocsr()
    A_ub = sp.hstack([incoming, incoming]).tocsr()
    kept = []
    for u, v in candidates:
        b_f, b_g = np.zeros(n), np.zeros(n)
        if u != source:
            b_f[at[source]], b_f[at[u]] = 1.0, -1.0
        if v != target:
            b_g[at[v]], b_g[at[target]] = 1.0, -1.0
        bounds = [(0.0, 0.0 if u == source else 1.0)] * m + [(0.0, 0.0 if v == target else 1.0)] * m
        b_ub = np.ones(n)
        b_ub[at[v]] = 0.0
        result = linprog(np.zeros(2 * m), A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=np.r_[b_f, b_g], bounds=bounds, method="highs")
        if result.status == 0:
            kept.append((u, v))
    return kept
