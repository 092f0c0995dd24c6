"""Bounds on every feasible point of a vertex program, by interval propagation.

For a :class:`~contactplan.gcs.program_form.ProgramForm` the box [lo, hi] ⊇ {x feasible}
is tightened in rounds (feasibility-based bound tightening). Each affine row w = aᵀx + m
has an interval [w⁻, w⁺] from the box and an allowed interval [L, U]:

* linear rows: their bounds; equalities L = U;
* second-order cone w₀ ≥ ‖w₁..‖: w₀ ≥ 0 and |w_k| ≤ w₀⁺;
* rotated cone w₀ w₁ ≥ ‖w₂..‖²: w₀, w₁ ≥ 0 and |w_k| ≤ √(w₀⁺ w₁⁺);
* PSD matrix W ⪰ 0: W_ii ≥ 0 and |W_ij| ≤ √(W_ii⁺ W_jj⁺) (the 2 × 2 minors).

Then for every term of a row, a_j x_j ∈ [L − m − Σ_{k≠j} (a_k x_k)⁺, U − m − Σ_{k≠j} (a_k x_k)⁻]
bounds x_j. Every step holds for every feasible x, so the box after any number of rounds
contains the feasible set. Derived bounds are widened by a relative 1e-12 of the
magnitudes involved (outward rounding of the floating-point sums).

Variables left unbounded above that carry a positive linear cost are bounded in terms of
an upper bound U on the optimal cost (:class:`CostBound`): see
:mod:`~contactplan.gcs.certificate`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from contactplan.gcs.program_form import ProgramForm
from contactplan.gcs.triplets import Coo

_ROUND = 1e-12


@dataclass(frozen=True)
class ProgramBounds:
    """A box containing every feasible point of a vertex program.

    Attributes:
        lower, upper: the box (±inf where no bound was found).
        empty: the propagation proved the program infeasible (lower > upper somewhere).
        cost_lower: a lower bound on the program's cost over its feasible set (−inf if
            none: a cost term on a variable unbounded the wrong way).
        slope, offset: for variables whose ``upper`` is infinite but that carry a
            positive linear cost a_j: x_j ≤ offset_j + slope_j · C for every feasible
            point whose cost is at most C (slope 0 elsewhere).
    """

    lower: np.ndarray
    upper: np.ndarray
    empty: bool
    cost_lower: float
    slope: np.ndarray
    offset: np.ndarray


def _rows(form: ProgramForm) -> tuple[Coo, np.ndarray, list[tuple[str, int, int, int]]]:
    """Every affine row of ``form`` (equalities, inequalities, cones) stacked: (M, m,
    [(kind, first row, rows, matrix size)]) with kind ``"fixed"`` for linear rows."""
    blocks, consts, parts, row = [form.eq, form.ineq], [np.zeros(form.eq.shape[0]), np.zeros(form.ineq.shape[0])], [], form.eq.shape[0] + form.ineq.shape[0]
    for cone in form.cones:
        blocks.append(cone.M)
        consts.append(cone.m)
        parts.append((cone.kind, row, cone.M.shape[0], cone.size))
        row += cone.M.shape[0]
    return Coo.stack(blocks, form.num_vars), np.concatenate(consts), parts


def _intervals(M: Coo, m: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Per nonzero the term interval, and per row the finite sums and the counts of
    infinite ends of its terms."""
    a, xl, xh = M.data, lo[M.col], hi[M.col]
    with np.errstate(invalid="ignore"):
        tmin = np.where(a > 0, a * xl, a * xh)
        tmax = np.where(a > 0, a * xh, a * xl)
    n = M.shape[0]
    fin_min, fin_max = np.isfinite(tmin), np.isfinite(tmax)
    smin = np.bincount(M.row, np.where(fin_min, tmin, 0.0), n) + m
    smax = np.bincount(M.row, np.where(fin_max, tmax, 0.0), n) + m
    cmin = np.bincount(M.row, ~fin_min, n)
    cmax = np.bincount(M.row, ~fin_max, n)
    mag = np.bincount(M.row, np.where(fin_min, np.abs(tmin), 0.0) + np.where(fin_max, np.abs(tmax), 0.0), n) + np.abs(m)
    return tmin, tmax, smin, smax, cmin, cmax, mag


def _row_limits(parts, L, U, wmax):
    """Tighten the allowed intervals [L, U] of the conic rows from the current row maxima."""
    for kind, first, count, size in parts:
        rows = slice(first, first + count)
        if kind == "soc":
            L[first] = max(L[first], 0.0)
            r = wmax[first]
            L[first + 1 : first + count] = np.maximum(L[first + 1 : first + count], -r)
            U[first + 1 : first + count] = np.minimum(U[first + 1 : first + count], r)
        elif kind == "rsoc":
            L[first : first + 2] = np.maximum(L[first : first + 2], 0.0)
            r = np.sqrt(max(wmax[first], 0.0) * max(wmax[first + 1], 0.0))
            L[first + 2 : first + count] = np.maximum(L[first + 2 : first + count], -r)
            U[first + 2 : first + count] = np.minimum(U[first + 2 : first + count], r)
        else:  # psd, svec column by column: entry (i, j), i ≤ j; off-diagonal rows carry √2
            j, i = np.nonzero(np.tril(np.ones((size, size), dtype=bool)))
            diag = np.flatnonzero(i == j)
            Lr, Ur, w = L[rows], U[rows], wmax[rows]
            Lr[diag] = np.maximum(Lr[diag], 0.0)
            top = np.maximum(w[diag], 0.0)  # W_ii⁺ for i = 0..size−1
            off = np.flatnonzero(i != j)
            r = np.sqrt(2.0 * top[i[off]] * top[j[off]])
            Lr[off] = np.maximum(Lr[off], -r)
            Ur[off] = np.minimum(Ur[off], r)
            L[rows], U[rows] = Lr, Ur


def tighten(form: ProgramForm, rounds: int = 30) -> ProgramBounds:
    """The box of :class:`ProgramBounds` for ``form`` (see the module docstring)."""
    lo, hi = form.lower.copy(), form.upper.copy()
    M, m, parts = _rows(form)
    nrow = M.shape[0]
    L0 = np.concatenate([form.eq_rhs, form.ineq_lb, np.full(nrow - len(form.eq_rhs) - len(form.ineq_lb), -np.inf)])
    U0 = np.concatenate([form.eq_rhs, form.ineq_ub, np.full(nrow - len(form.eq_rhs) - len(form.ineq_ub), np.inf)])
    for _ in range(rounds):
        tmin, tmax, smin, smax, cmin, cmax, mag = _intervals(M, m, lo, hi)
        wmax = np.where(cmax > 0, np.inf, smax)
        L, U = L0.copy(), U0.copy()
        _row_limits(parts, L, U, wmax)
        r, a = M.row, M.data
        with np.errstate(invalid="ignore", over="ignore"):
            # a_j x_j ≤ U − (Σ_{k≠j} min terms), finite where no other term is −inf.
            rest_min = smin[r] - np.where(np.isfinite(tmin), tmin, 0.0)
            rest_min_inf = cmin[r] - ~np.isfinite(tmin)
            rest_max = smax[r] - np.where(np.isfinite(tmax), tmax, 0.0)
            rest_max_inf = cmax[r] - ~np.isfinite(tmax)
            top = np.where(rest_min_inf == 0, U[r] - rest_min + _ROUND * (mag[r] + np.abs(U[r])), np.inf)
            bottom = np.where(rest_max_inf == 0, L[r] - rest_max - _ROUND * (mag[r] + np.abs(L[r])), -np.inf)
            new_hi = np.where(a > 0, top / a, bottom / a)
            new_lo = np.where(a > 0, bottom / a, top / a)
        new_hi = np.where(np.isnan(new_hi), np.inf, new_hi)
        new_lo = np.where(np.isnan(new_lo), -np.inf, new_lo)
        old_lo, old_hi = lo.copy(), hi.copy()
        np.minimum.at(hi, M.col, new_hi)
        np.maximum.at(lo, M.col, new_lo)
        with np.errstate(invalid="ignore"):
            width = np.where(np.isfinite(old_hi - old_lo), np.abs(old_hi - old_lo), 1.0)
            changed = (np.isfinite(hi) & ~np.isfinite(old_hi)) | (np.isfinite(lo) & ~np.isfinite(old_lo))
            changed |= np.isfinite(old_hi) & (old_hi - hi > 1e-9 * (1 + width))
            changed |= np.isfinite(old_lo) & (lo - old_lo > 1e-9 * (1 + width))
        if np.any(lo > hi):
            return ProgramBounds(lo, hi, True, np.inf, np.zeros(form.num_vars), np.full(form.num_vars, np.inf))
        if not np.any(changed):
            break
    return _with_cost(form, lo, hi)


def _with_cost(form: ProgramForm, lo: np.ndarray, hi: np.ndarray) -> ProgramBounds:
    """Add the cost's lower bound and the cost-implied bounds of :class:`ProgramBounds`."""
    a = form.cost_linear if form.cost_linear is not None else np.zeros(form.num_vars)
    with np.errstate(invalid="ignore"):
        tmin = np.where(a > 0, a * lo, np.where(a < 0, a * hi, 0.0))
    finite = np.isfinite(tmin)
    base = form.cost_constant + tmin[finite].sum()  # ‖R x‖² ≥ 0 adds nothing below
    cost_lower = base if finite.all() else -np.inf
    slope, offset = np.zeros(form.num_vars), np.full(form.num_vars, np.inf)
    if np.isfinite(cost_lower):
        # a_j x_j ≤ C − a₀ − Σ_{k≠j} (a_k x_k)⁻ for x_j unbounded above with a_j > 0.
        for j in np.flatnonzero((a > 0) & ~np.isfinite(hi)):
            rest = base - tmin[j]
            slope[j] = 1.0 / a[j]
            offset[j] = (-rest + _ROUND * (abs(rest) + abs(tmin[j]))) / a[j]
    return ProgramBounds(lo, hi, False, cost_lower, slope, offset)
