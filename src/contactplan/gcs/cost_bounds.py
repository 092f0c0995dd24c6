"""A certified lower bound on one vertex program's cost, where the box gives a poor one.

The shift S of :mod:`~contactplan.gcs.certificate` adds up the negative parts of the
vertices' cost lower bounds. The box alone bounds a cost that is linear in moment
variables far below its true minimum (a sum of squares in the original variables is
⟨Q, X⟩ ≥ 0 only because X ⪰ 0), so the program min f(x) s.t. x feasible is solved once
per program at a loose tolerance, and the dual bound (★) of that one-copy program (one
"edge" with φ = 1) is taken: valid for any dual iterate.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from contactplan.gcs.blocks import CopyData
from contactplan.gcs.certificate import dual_bound
from contactplan.gcs.conic import ConicProgram, solve
from contactplan.gcs.relaxation import Box, RelaxationProgram, _Rows

TOLERANCE = 1e-3
"""Solver tolerance of the one-copy programs (the bound is valid at any tolerance)."""

MAX_ITERATIONS = 50
"""Iteration limit of the one-copy programs (likewise)."""


def one_copy_program(data: CopyData) -> tuple[ConicProgram, Box]:
    """min f(x) s.t. x in the program's set as a conic program on the local columns
    [φ, x, ℓ] with φ = 1 (one "edge"), and its box (cost-implied ends left out)."""
    n, width, b = data.form.num_vars, data.width, data.bounds
    rows = _Rows()
    for block in (data.box, data.linear, data.cones, data.cost):
        rows.block(block, np.arange(width))
    rows.add("zero", np.zeros(1, dtype=int), np.zeros(1, dtype=int), np.ones(1), np.ones(1))  # φ = 1
    q = np.zeros(width)
    q[: 1 + n] = data.objective
    if width > 1 + n:
        q[-1] = 1.0
    group = np.zeros(width, dtype=int)
    group[0] = -1
    lower = np.concatenate([[0.0], b.lower, [0.0] * (width - 1 - n)])
    upper = np.concatenate([[1.0], b.upper, [data.epigraph_upper] * (width - 1 - n)])
    box = Box(group, lower, upper, np.zeros(width), np.full(width, np.inf), np.zeros(1, dtype=int), np.zeros(1, dtype=bool), 0.0)
    return rows.program(q), box


def refine_cost_bound(data: CopyData) -> CopyData:
    """``data`` with ``bounds.cost_lower`` raised by the one-copy program where the box's
    bound is negative and every variable is bounded (else unchanged)."""
    b = data.bounds
    if b.empty or b.cost_lower >= 0 or not (np.all(np.isfinite(b.lower)) and np.all(np.isfinite(b.upper))):
        return data
    program, box = one_copy_program(data)
    solution = solve(program, TOLERANCE, max_iter=MAX_ITERATIONS)
    if not solution.status.usable:
        return data
    bound = dual_bound(RelaxationProgram(program, (), {}, box), solution.z).bound
    if not np.isfinite(bound) or bound <= b.cost_lower:
        return data
    return replace(data, bounds=replace(b, cost_lower=float(bound)))
