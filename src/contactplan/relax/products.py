"""Selected products of linear inequalities (a chosen part of RLT) on a band relaxation.

For linear inequalities g_i(y) = a_iᵀ y + b_i ≥ 0 of a QCQP and a moment block
M = E[m mᵀ], m = [y; 1] (Drake's layout), every product g_i g_j ≥ 0 holds at each point
of the QCQP, so

    E[g_i g_j] = ĝ_iᵀ M ĝ_j ≥ 0,    ĝ = [a; b],

is a valid linear constraint of the relaxation (reformulation-linearization). Drake's
``add_implied_linear_constraints`` adds it for *every* pair of inequalities in a block,
which is most of the solve time on the mode-free planner's programs; :func:`add_products`
adds it only for the pairs a predicate selects, vectorized per block (one dense
``AddLinearConstraint`` per block).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Inequality:
    """g(y) = Σ coefficients[v] y_v + constant ≥ 0 with its origin ``tag``."""

    coefficients: dict[int, float]
    constant: float
    tag: str


def linear_inequalities(prog, tag: Callable[[str], str] = lambda description: description) -> list[Inequality]:
    """Every finite side of the linear inequalities and bounding boxes of ``prog`` as g ≥ 0.

    Bounding boxes are tagged ``"bound"``; linear constraints by ``tag(description)``.
    """
    out: list[Inequality] = []
    for binding in prog.bounding_box_constraints():
        e = binding.evaluator()
        for var, lo, hi in zip(binding.variables(), e.lower_bound(), e.upper_bound()):
            if np.isfinite(lo):
                out.append(Inequality({var.get_id(): 1.0}, -float(lo), "bound"))
            if np.isfinite(hi):
                out.append(Inequality({var.get_id(): -1.0}, float(hi), "bound"))
    for binding in prog.linear_constraints():
        e = binding.evaluator()
        ids = [v.get_id() for v in binding.variables()]
        label = tag(e.get_description())
        for row, lo, hi in zip(e.GetDenseA(), e.lower_bound(), e.upper_bound()):
            coefficients = {i: float(a) for i, a in zip(ids, row) if a != 0.0}
            if np.isfinite(lo):
                out.append(Inequality(coefficients, -float(lo), label))
            if np.isfinite(hi):
                out.append(Inequality({i: -a for i, a in coefficients.items()}, float(hi), label))
    return out


def add_products(relaxation, inequalities: list[Inequality], select: Callable[[Inequality, Inequality], bool]) -> int:
    """Add E[g_i g_j] ≥ 0 for every selected pair of ``inequalities`` inside each moment
    block of ``relaxation`` (a pair is used once, in the first block holding both).
    Returns the number of rows added."""
    prog = relaxation.program
    done: set[tuple[int, int]] = set()
    added = 0
    for M in relaxation.moment_blocks:
        ids = [v.get_id() for v in M[-1, :-1]]
        position = {v: i for i, v in enumerate(ids)}
        n = len(ids) + 1
        inside = [k for k, g in enumerate(inequalities) if all(v in position for v in g.coefficients)]
        if not inside:
            continue
        G = np.zeros((len(inside), n))
        for row, k in enumerate(inside):
            for v, a in inequalities[k].coefficients.items():
                G[row, position[v]] = a
            G[row, -1] = inequalities[k].constant
        pairs = [(r, s) for r in range(len(inside)) for s in range(r, len(inside))
                 if (inside[r], inside[s]) not in done and select(inequalities[inside[r]], inequalities[inside[s]])]
        if not pairs:
            continue
        done.update((inside[r], inside[s]) for r, s in pairs)
        rows, cols = np.triu_indices(n)
        left, right = G[[r for r, _ in pairs]], G[[s for _, s in pairs]]
        # ĝ_iᵀ M ĝ_j over the upper triangle of the symmetric M
        A = left[:, rows] * right[:, cols] + np.where(rows != cols, left[:, cols] * right[:, rows], 0.0)
        variables = np.array([M[r, c] for r, c in zip(rows, cols)])
        keep = np.any(A != 0.0, axis=0)
        prog.AddLinearConstraint(A[:, keep], np.zeros(len(pairs)), np.full(len(pairs), np.inf), variables[keep])
        added += len(pairs)
    return added
