r"""A lower bound on every path's cost from any dual vector, and infeasibility proofs.

The relaxation (:mod:`~contactplan.gcs.relaxation`) is  min qᵀx  s.t.  A x + s = b,
s ∈ K. For any z ∈ K* and any x with A x + s = b, s ∈ K, the Lagrangian satisfies

    L(x, z) = qᵀx + zᵀ(A x − b) = qᵀx − zᵀs ≤ qᵀx          (zᵀs ≥ 0 for z ∈ K*, s ∈ K).

Let B be a set that contains every path of the graph written in the relaxation's
variables (φ_e = 1 on the path's edges, 0 elsewhere; copies y_e = x_u, z_e = x_v on the
path, 0 elsewhere; epigraph variables at their costs). B here is a product over edges e
of {(φ_e, x_e): φ_e ∈ [0, 1], x_e ∈ φ_e [l_e, u_e]} with [l, u] the box of the vertex
programs (:mod:`~contactplan.gcs.bounds`: it holds every feasible point of each program,
so it holds every path). Then with r = q + Aᵀz,

    cost(path) ≥ min_{x ∈ B} L(x, z) = −bᵀz + Σ_e min(0, r_φe + Σ_{i ∈ e} min(r_i l_i, r_i u_i))   (★)

for *every* z, accurate or not: after projecting the solver's z onto K*
(:func:`~contactplan.gcs.conic.project_dual`) the right-hand side is a valid lower bound
on the cost of every path, whatever the solver's status. At an exact optimum r = 0 and
(★) is the dual objective; otherwise the sum is the correction, −(dual objective − bound).

Infinite box ends. Where u_i = ∞ the term is −∞ if r_i < 0. Variables that carry a
positive linear cost a_i (the non-collision modes' t ≥ 1/φ(q)) are bounded by the cost:
on a path of cost ≤ C, a_i x_i ≤ C + S − (the rest of v's cost bounded below), with S the
sum of the negative parts of all vertices' cost lower bounds (any other vertex on the
path costs at least its lower bound), so u_i(C) is affine in C and (★) becomes a concave
nonincreasing D(C). Every path then costs at least min(C, D(C)) for each C (a path costs
more than C, or its cost is ≤ C and at least D(C)), and the bound is the fixed point
C* = D(C*) of that maximin (bisection). A still infinite end with a wrong-signed reduced
cost leaves the bound at −∞: the solution is then flagged, not certified.

Infeasibility. If z ∈ K* satisfies min_{x ∈ B} (Aᵀz)ᵀx − bᵀz > 0, no x ∈ B satisfies
A x + s = b with s ∈ K (for such x the left side is −zᵀs ≤ 0): no path is feasible.
Where cost-implied bounds enter, B = B(C) and the proof covers the paths of cost ≤ C:
:func:`infeasibility_floor` returns the largest such C. This is how a solver's claim of
infeasibility is checked before a branch is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contactplan.gcs.conic import project_dual
from contactplan.gcs.relaxation import Box, RelaxationProgram


@dataclass(frozen=True)
class Certificate:
    """A certified lower bound and what it took.

    Attributes:
        bound: the lower bound on every path's cost (−inf where none holds).
        dual_objective: −bᵀz of the projected z.
        correction: dual_objective − bound (≥ 0; what the inexact z costs).
        projection: ‖z − Π_K*(z)‖∞, how far the solver's z lay outside K*.
        cost_cap: the fixed point C* where cost-implied bounds entered (else None).
    """

    bound: float
    dual_objective: float
    correction: float
    projection: float
    cost_cap: float | None


def _group_terms(box: Box, r: np.ndarray, cap: float | None):
    """Per edge r_φ + Σ min(r_i l_i, r_i u_i(cap)) (without the min with 0)."""
    upper = box.upper.copy()
    if cap is not None:
        scaled = box.offset + box.slope * (cap + box.shift)
        upper = np.where(np.isfinite(upper), upper, np.where(box.slope > 0, scaled, np.inf))
    with np.errstate(invalid="ignore"):
        low, high = r * box.lower, r * upper
    low = np.where(r == 0, 0.0, low)
    high = np.where(r == 0, 0.0, high)
    term = np.minimum(low, high)
    copies = box.group >= 0
    totals = np.bincount(box.group[copies], term[copies], len(box.phi)) + r[box.phi]
    totals[box.dead] = 0.0
    return totals


def _value(box: Box, r: np.ndarray, constant: float, cap: float | None) -> float:
    totals = _group_terms(box, r, cap)
    with np.errstate(invalid="ignore"):
        return float(constant + np.sum(np.minimum(totals, 0.0)))


def dual_bound(relaxation: RelaxationProgram, z: np.ndarray) -> Certificate:
    """The bound (★) of the module docstring for the dual vector ``z``."""
    program, box = relaxation.program, relaxation.box
    projected = project_dual(program, z)
    projection = float(np.max(np.abs(projected - z), initial=0.0))
    r = program.q + program.A.T @ projected
    dual_objective = float(-program.b @ projected)
    plain = _value(box, r, dual_objective, None)
    if np.isfinite(plain) or not np.isfinite(box.shift):
        return Certificate(plain, dual_objective, dual_objective - plain, projection, None)
    cap = _fixed_point(lambda c: _value(box, r, dual_objective, c), dual_objective)
    bound = _value(box, r, dual_objective, cap) if cap is not None else -np.inf
    bound = min(cap, bound) if cap is not None else bound
    return Certificate(bound, dual_objective, dual_objective - bound, projection, cap)


def _fixed_point(D, start: float) -> float | None:
    """C with C = D(C) for D concave nonincreasing (bisection; None if D(0) = −inf)."""
    top = D(0.0)
    if not np.isfinite(top):
        return None
    if top <= 0.0:
        return top
    lo, hi = 0.0, top  # C − D(C) is increasing: ≤ 0 at 0, ≥ 0 at D(0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid - D(mid) > 0:
            hi = mid
        else:
            lo = mid
    return lo


def infeasibility_floor(relaxation: RelaxationProgram, z: np.ndarray) -> float:
    """The cost C* below which ``z`` (a solver's certificate of primal infeasibility)
    proves that no path exists: min_{x ∈ B(C)} (Aᵀz)ᵀx − bᵀz > 0 for every C < C*, with z
    projected onto K* (module docstring). inf: no path at all; 0: nothing is proved."""
    program, box = relaxation.program, relaxation.box
    if not np.all(np.isfinite(z)):
        return 0.0
    projected = project_dual(program, z)
    scale = float(np.max(np.abs(projected), initial=0.0))
    if scale == 0.0:
        return 0.0
    projected /= scale
    r = program.A.T @ projected
    constant = float(-program.b @ projected)
    if _value(box, r, constant, None) > 0.0:
        return np.inf
    if not np.isfinite(box.shift) or _value(box, r, constant, 0.0) <= 0.0:
        return 0.0
    lo, hi = 0.0, 1.0
    while hi < 1e300 and _value(box, r, constant, hi) > 0.0:
        lo, hi = hi, hi * 1e3
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _value(box, r, constant, mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return lo
