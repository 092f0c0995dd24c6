"""Localizing blocks of a bounded variable: a degree-3 tightening of a band relaxation.

For a variable a ∈ [lo, hi] of the QCQP and a moment block X = E[m mᵀ], m = [y; 1]
(:class:`~contactplan.relax.relaxation.Relaxation`, Drake's layout [[Y, y], [yᵀ, 1]]) that
holds a, let W = E[a m mᵀ]. Its entries are moments of degree ≤ 3: E[a] and E[a y_i] are
already in X, the degree-3 ones E[a y_i y_j] are new variables, one per monomial, shared
by every block that holds the three variables. Since (a − lo) m mᵀ ⪰ 0 and
(hi − a) m mᵀ ⪰ 0 for every point of the QCQP,

    W − lo X ⪰ 0,   hi X − W ⪰ 0        (the localizing matrices of a's bounds)

are valid. They imply X ⪰ 0 (their sum is (hi − lo) X), which is removed. Every equality
h(y) = 0 of the QCQP whose variables lie in the block is multiplied by a, E[a h] = 0; by each
y_j as well, E[y_j h] = 0, when every quadratic term of h contains a; and a linear one by
each a y_j, E[a y_j h] = 0. So the new moments obey the constraints.

Why a: in a face-contact mode the contact point a enters every bilinear term of the torque,
so the degree-2 relaxation may pair each force with a different contact point. The
localizing matrices split the moment matrix into two PSD parts weighted by (a − lo) and
(hi − a), on each of which the dynamics hold. On one push of the box with both end poses
fixed the bound rises from 5.10 to 6.18 against the optimum 6.19; on two pushes in a row
(benchmarks/moment_study.py) the gap falls from 19.4 % to 8.9 %, for two blocks of the same
size instead of one.
"""

from __future__ import annotations

import numpy as np

from contactplan.errors import InputError


def localize_bounded(relaxation, a, lower: float, upper: float) -> int:
    """Add the localizing matrices of ``lower ≤ a ≤ upper`` to every block of ``relaxation``
    that holds ``a`` (see the module docstring). Returns the number of blocks tightened.

    Each localizing matrix is a new symmetric matrix of variables with a PSD constraint
    (``GraphOfConvexSets`` takes PSD constraints on variables, not LMIs): L_lo = W − lo X,
    L_hi = hi X − W, tied by L_lo + L_hi = (hi − lo) X; W = L_lo + lo X is then linear in
    them, and its entries of degree ≤ 2 (last row and column) are equated to those of X.

    Raises:
        InputError: the bounds are not finite with lower < upper.
    """
    if not (np.isfinite(lower) and np.isfinite(upper) and lower < upper):
        raise InputError(f"localizing needs finite bounds lower < upper; got [{lower}, {upper}].")
    prog = relaxation.program
    a_id = a.get_id()
    cubic: dict[tuple[int, ...], object] = {}
    equalities = _equalities(relaxation.original)
    tightened = 0
    for X in relaxation.moment_blocks:
        ids = [v.get_id() for v in X[-1, :-1]]
        if a_id not in ids:
            continue
        n, ia = len(ids), ids.index(a_id)
        L_lo = prog.NewSymmetricContinuousVariables(n + 1, "loc_lo")
        L_hi = prog.NewSymmetricContinuousVariables(n + 1, "loc_hi")
        _remove_psd(prog, X)
        prog.AddPositiveSemidefiniteConstraint(L_lo)
        prog.AddPositiveSemidefiniteConstraint(L_hi)
        W = np.array([[L_lo[i, j] + float(lower) * X[i, j] for j in range(n + 1)] for i in range(n + 1)])
        rows = []
        for i in range(n + 1):
            for j in range(i, n + 1):
                rows.append(L_lo[i, j] + L_hi[i, j] - (upper - lower) * X[i, j])
                if j == n:
                    rows.append(W[i, n] - X[ia, i])
                    continue
                key = tuple(sorted((a_id, ids[i], ids[j])))
                if key in cubic:
                    rows.append(W[i, j] - cubic[key])
                else:
                    cubic[key] = W[i, j]
        prog.AddLinearEqualityConstraint(np.array(rows), np.zeros(len(rows)))
        _multiply_equalities(prog, equalities, ids, X, W, a_id)
        tightened += 1
    return tightened


def _equalities(original) -> list[tuple[list[int], np.ndarray, np.ndarray, float]]:
    """Every equality of the QCQP as (variable ids, Q, b, rhs): ½ xᵀQx + bᵀx = rhs (Q = 0
    for linear ones)."""
    out = []
    for binding in original.quadratic_constraints():
        e = binding.evaluator()
        if e.lower_bound()[0] != e.upper_bound()[0]:
            continue
        Q = e.Q()
        Q = Q.toarray() if hasattr(Q, "toarray") else np.asarray(Q)
        out.append(([v.get_id() for v in binding.variables()], Q, np.asarray(e.b()), float(e.lower_bound()[0])))
    for binding in original.linear_equality_constraints():
        e = binding.evaluator()
        var_ids = [v.get_id() for v in binding.variables()]
        zero = np.zeros((len(var_ids), len(var_ids)))
        for row, rhs in zip(e.GetDenseA(), e.lower_bound()):
            out.append((var_ids, zero, row, float(rhs)))
    return out


def _multiply_equalities(prog, equalities, ids: list[int], X: np.ndarray, W: np.ndarray, a_id: int) -> None:
    """Multiply the block's equalities h into the degree-3 moments.

    For quadratic h: E[a h] = 0, and E[y_j h] = 0 when each of its quadratic terms contains a
    (then y_j h has only moments of X and W). For linear h: E[a y_j h] = 0 (the relaxation
    already has E[y_j h] = 0, a being one of the y_j). With m = [y; 1],
    X = E[m mᵀ] and W = E[a m mᵀ]: a x_i x_j → W[i, j], a x_i → W[i, n], a → W[n, n].
    """
    n = len(ids)
    position = {key: k for k, key in enumerate(ids)}
    ia = position[a_id]
    for var_ids, Q, b, rhs in equalities:
        if not all(v in position for v in var_ids):
            continue
        idx = [position[v] for v in var_ids]
        quadratic = [(idx[r], idx[c], 0.5 * Q[r, c]) for r, c in zip(*np.nonzero(Q))]
        linear = [(i, b[r]) for r, i in enumerate(idx) if b[r] != 0]
        if not quadratic:
            for j in range(n):
                # E[a y_j h]
                prog.AddLinearEqualityConstraint(-rhs * W[j, n] + sum(v * W[j, i] for i, v in linear), 0.0)
            continue
        # E[a h]
        expr = -rhs * W[n, n] + sum(q * W[i, j] for i, j, q in quadratic) + sum(v * W[i, n] for i, v in linear)
        prog.AddLinearEqualityConstraint(expr, 0.0)
        if all(ia in (i, j) for i, j, _ in quadratic):
            for j in range(n):
                # E[y_j h]: y_j a x → W[j, x]; y_j x_i → X[j, i]; y_j → X[j, n].
                terms = -rhs * X[j, n] + sum(v * X[j, i] for i, v in linear)
                for r, c, q in quadratic:
                    other = c if r == ia else r
                    terms = terms + q * W[j, other]
                prog.AddLinearEqualityConstraint(terms, 0.0)


def _remove_psd(prog, X: np.ndarray) -> None:
    """Remove the PSD constraint on the block ``X`` (implied by its localizing matrices)."""
    ids = [v.get_id() for v in np.ravel(X)]
    for binding in prog.positive_semidefinite_constraints():
        if [v.get_id() for v in binding.variables()] == ids:
            prog.RemoveConstraint(binding)
            return
