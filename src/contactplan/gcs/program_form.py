"""A convex vertex program read once into sparse affine data.

Every constraint of a ``MathematicalProgram`` in x ∈ ℝⁿ becomes rows of an affine map
w = M x + m (M as :class:`~contactplan.gcs.triplets.Coo`) and a cone that w must lie in:

* the box lo ≤ x ≤ hi (bounding-box constraints),
* linear rows lb ≤ M x ≤ ub and equalities M x = m,
* second-order cones w₀ ≥ ‖w₁..‖ (Lorentz), rotated cones w₀ w₁ ≥ ‖w₂..‖², w₀, w₁ ≥ 0,
* PSD matrices W(x) ⪰ 0 given by their upper triangle, column by column,

and the costs aᵀx + a₀ + ½ xᵀQx (Q ⪰ 0, every quadratic cost summed into one; ½Q = RᵀR).
The perspective of a row at scale φ ≥ 0 is M y + m φ: each part below is homogenized by
:mod:`~contactplan.gcs.relaxation`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from contactplan.errors import InputError
from contactplan.gcs.triplets import Coo


@dataclass(frozen=True)
class Cone:
    """w = M x + m in a cone: ``kind`` ``"soc"`` (w₀ ≥ ‖w₁..‖), ``"rsoc"`` (w₀ w₁ ≥
    ‖w₂..‖², w₀, w₁ ≥ 0) or ``"psd"`` (the svec of an ``size`` × ``size`` symmetric
    matrix: its upper triangle column by column, off-diagonal entries times √2)."""

    kind: str
    M: Coo
    m: np.ndarray
    size: int = 0


@dataclass(frozen=True)
class ProgramForm:
    """The parsed program (see the module docstring).

    Attributes:
        num_vars: n.
        lower, upper: the bounding-box constraints (±inf where none).
        ineq, ineq_lb, ineq_ub: linear rows lb ≤ M x ≤ ub (one side may be infinite).
        eq, eq_rhs: linear equalities M x = rhs.
        cones: conic constraints.
        cost_linear, cost_constant: aᵀx + a₀ (all linear costs summed).
        cost_factor: R with ½ xᵀQx = ‖R x‖² (all quadratic costs summed; None if none).
    """

    num_vars: int
    lower: np.ndarray
    upper: np.ndarray
    ineq: Coo
    ineq_lb: np.ndarray
    ineq_ub: np.ndarray
    eq: Coo
    eq_rhs: np.ndarray
    cones: list[Cone] = field(default_factory=list)
    cost_linear: np.ndarray | None = None
    cost_constant: float = 0.0
    cost_factor: np.ndarray | None = None


def _local(binding, index, n: int, A) -> Coo:
    """A (rows × binding vars) placed in the columns of the program's variables."""
    return Coo.dense(A, index(binding.variables()), n)


def _svec_rows(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row i, column j, weight) of each svec entry of a k × k matrix, i ≤ j, column by column."""
    j, i = np.nonzero(np.tril(np.ones((k, k), dtype=bool)))  # (j, i) with i ≤ j, ordered by j then i
    weight = np.where(i == j, 1.0, np.sqrt(2.0))
    return i, j, weight


def _psd_cone(binding, index, n: int) -> Cone:
    k = binding.evaluator().matrix_rows()
    cols = np.asarray(index(binding.variables()), dtype=int).reshape(k, k, order="F")
    i, j, w = _svec_rows(k)
    # svec of (X + Xᵀ)/2: half the weight on X_ij and on X_ji (the same variable when symmetric).
    rows = np.concatenate([np.arange(len(i))] * 2)
    M = Coo(rows, np.concatenate([cols[i, j], cols[j, i]]), np.concatenate([w / 2, w / 2]), (len(i), n)).summed()
    return Cone("psd", M, np.zeros(len(i)), k)


def _lmi_cone(binding, index, n: int) -> Cone:
    F = [np.asarray(f) for f in binding.evaluator().F()]
    k = F[0].shape[0]
    i, j, w = _svec_rows(k)
    dense = np.stack([w * f[i, j] for f in F[1:]], axis=1)  # (svec rows, binding vars)
    return Cone("psd", _local(binding, index, n, dense), w * F[0][i, j], k)


def parse_program(prog) -> ProgramForm:
    """Read ``prog`` (linear, Lorentz, rotated Lorentz, PSD and LMI constraints; linear
    and convex quadratic costs) into a :class:`ProgramForm`.

    Raises:
        InputError: a constraint or cost of another kind, or a non-convex quadratic cost.
    """
    n = prog.num_vars()
    index = prog.FindDecisionVariableIndices
    lower, upper = np.full(n, -np.inf), np.full(n, np.inf)
    for b in prog.bounding_box_constraints():
        idx = np.asarray(index(b.variables()), dtype=int)
        np.maximum.at(lower, idx, b.evaluator().lower_bound())
        np.minimum.at(upper, idx, b.evaluator().upper_bound())
    ineq, ineq_lb, ineq_ub, eq, eq_rhs = [], [], [], [], []
    for b in prog.linear_constraints():
        e = b.evaluator()
        ineq.append(_local(b, index, n, e.GetDenseA()))
        ineq_lb.append(e.lower_bound())
        ineq_ub.append(e.upper_bound())
    for b in prog.linear_equality_constraints():
        e = b.evaluator()
        eq.append(_local(b, index, n, e.GetDenseA()))
        eq_rhs.append(e.upper_bound())
    cones = []
    for kind, getter in (("soc", prog.lorentz_cone_constraints), ("rsoc", prog.rotated_lorentz_cone_constraints)):
        for b in getter():
            e = b.evaluator()
            cones.append(Cone(kind, _local(b, index, n, e.A().toarray()), np.asarray(e.b(), dtype=float)))
    cones += [_psd_cone(b, index, n) for b in prog.positive_semidefinite_constraints()]
    cones += [_lmi_cone(b, index, n) for b in prog.linear_matrix_inequality_constraints()]
    supported = {
        "bounding_box_constraints", "linear_constraints", "linear_equality_constraints", "lorentz_cone_constraints",
        "rotated_lorentz_cone_constraints", "positive_semidefinite_constraints", "linear_matrix_inequality_constraints",
    }
    if len(prog.GetAllConstraints()) != sum(len(getattr(prog, name)()) for name in supported):
        raise InputError("a vertex program holds a constraint that is not linear, a (rotated) Lorentz cone, PSD or an LMI")
    linear, constant = np.zeros(n), 0.0
    for b in prog.linear_costs():
        np.add.at(linear, np.asarray(index(b.variables()), dtype=int), b.evaluator().a())
        constant += float(b.evaluator().b())
    Q = np.zeros((n, n))
    for b in prog.quadratic_costs():
        e, idx = b.evaluator(), np.asarray(index(b.variables()), dtype=int)
        Qb, bb = np.asarray(e.Q()), np.asarray(e.b())
        Q[np.ix_(idx, idx)] += Qb
        np.add.at(linear, idx, bb)
        constant += float(e.c())
        w = np.linalg.eigvalsh(0.5 * (Qb + Qb.T))
        if w.min(initial=0.0) < -1e-9 * max(1.0, abs(w).max(initial=0.0)):
            raise InputError(f"a vertex program's quadratic cost is not convex (eigenvalue {w.min():.3g})")
    if len(prog.GetAllCosts()) != len(prog.linear_costs()) + len(prog.quadratic_costs()):
        raise InputError("a vertex program holds a cost that is neither linear nor quadratic")
    factor = _factor(Q) if np.any(Q) else None

    cat = lambda parts: np.concatenate(parts) if parts else np.zeros(0)  # noqa: E731
    return ProgramForm(n, lower, upper, Coo.stack(ineq, n), cat(ineq_lb), cat(ineq_ub), Coo.stack(eq, n), cat(eq_rhs), cones, linear, constant, factor)


def _factor(Q: np.ndarray) -> np.ndarray:
    """R with RᵀR = ½Q (rows of the positive eigenvalues only)."""
    Q = 0.5 * (Q + Q.T)
    w, V = np.linalg.eigh(0.5 * Q)
    keep = w > 1e-12 * max(1.0, w.max())
    return (V[:, keep] * np.sqrt(w[keep])).T
