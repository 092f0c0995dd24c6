"""The rows one perspective copy of a vertex program adds to the GCS relaxation.

A copy of vertex v on edge e is (φ_e, y) with y ∈ φ_e X_v: every affine row
w = M x + m of the program becomes w = M y + m φ_e (its perspective), written here on the
local columns [φ, y₀ … y_{n−1}, ℓ] (ℓ: the epigraph of the quadratic cost, if any) as
rows L with L [φ; y; ℓ] ∈ K, per cone family (``"zero"``, ``"nonneg"``, ``"soc"``,
``"psd"``). A rotated cone w₀ w₁ ≥ ‖w₂..‖² is the second-order cone
(w₀ + w₁, w₀ − w₁, 2 w₂, …). The quadratic cost ‖R x‖² becomes ℓ with φ ℓ ≥ ‖R y‖²
(the rotated cone (φ, ℓ, R y)), the linear cost aᵀx + a₀ the objective aᵀy + a₀ φ.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from contactplan.gcs.bounds import ProgramBounds, tighten
from contactplan.gcs.program_form import ProgramForm, parse_program
from contactplan.gcs.triplets import Coo

FAMILIES = ("zero", "nonneg", "soc", "psd")


@dataclass
class Block:
    """Rows per cone family: a :class:`~contactplan.gcs.triplets.Coo` on the local
    columns and the cone sizes."""

    parts: dict[str, tuple[Coo, list[int]]] = field(default_factory=dict)

    def add(self, family: str, L: Coo, sizes: list[int] | None = None) -> None:
        if L.shape[0] == 0:
            return
        old, old_sizes = self.parts.get(family, (None, []))
        merged = L if old is None else Coo.stack([old, L], L.shape[1])
        self.parts[family] = (merged, old_sizes + (sizes if sizes is not None else [L.shape[0]]))


@dataclass(frozen=True)
class CopyData:
    """Everything a copy of one program needs, parsed once per program.

    Attributes:
        form, bounds: the parsed program and its box (:mod:`~contactplan.gcs.bounds`).
        box, linear, cones, cost: the blocks of the bounds, of the linear rows, of the
            conic constraints and of the quadratic cost (local columns, see the module
            docstring); ``linear`` holds the equalities and inequalities.
        objective: the linear cost on [φ, y] (a₀, a).
        width: local columns (1 + n, plus 1 for ℓ if the program has a quadratic cost).
        epigraph_upper: an upper bound on ‖R x‖² over the box (inf if none).
    """

    form: ProgramForm
    bounds: ProgramBounds
    box: Block
    linear: Block
    cones: Block
    cost: Block
    objective: np.ndarray
    width: int
    epigraph_upper: float


def _interval_rows(M: Coo, lb: np.ndarray, ub: np.ndarray, width: int, block: Block) -> None:
    """lb φ ≤ M y ≤ ub φ: equalities where lb = ub, one nonnegative row per finite other side."""
    equal = np.isfinite(lb) & (lb == ub)
    if np.any(equal):
        block.add("zero", M.rows(equal).homogeneous(-lb[equal], width))
    low = np.isfinite(lb) & ~equal
    if np.any(low):
        block.add("nonneg", M.rows(low).homogeneous(-lb[low], width))
    high = np.isfinite(ub) & ~equal
    if np.any(high):
        block.add("nonneg", M.rows(high).scaled(-1.0).homogeneous(ub[high], width))


def _rsoc_as_soc(M: Coo, m: np.ndarray) -> tuple[Coo, np.ndarray]:
    """(w₀ + w₁, w₀ − w₁, 2 w₂, …) for the rotated cone w₀ w₁ ≥ ‖w₂..‖²."""
    k = M.shape[0]
    T = np.diag(np.r_[1.0, -1.0, np.full(k - 2, 2.0)])
    T[0, 1] = T[1, 0] = 1.0
    dense = T @ M.toarray()
    return Coo.dense(dense, np.arange(M.shape[1]), M.shape[1]), T @ m


def copy_data(prog) -> CopyData:
    """Parse ``prog`` and build its :class:`CopyData`."""
    form = parse_program(prog)
    bounds = tighten(form)
    n = form.num_vars
    width = 1 + n + (1 if form.cost_factor is not None else 0)
    box, linear, cones, cost = Block(), Block(), Block(), Block()
    _interval_rows(Coo(np.arange(n), np.arange(n), np.ones(n), (n, n)), form.lower, form.upper, width, box)
    _interval_rows(form.eq, form.eq_rhs, form.eq_rhs, width, linear)
    _interval_rows(form.ineq, form.ineq_lb, form.ineq_ub, width, linear)
    for cone in form.cones:
        M, m = (cone.M, cone.m) if cone.kind != "rsoc" else _rsoc_as_soc(cone.M, cone.m)
        family = "psd" if cone.kind == "psd" else "soc"
        cones.add(family, M.homogeneous(m, width), [cone.size if family == "psd" else M.shape[0]])
    epigraph_upper = 0.0
    if form.cost_factor is not None:
        R = form.cost_factor
        # φ ℓ ≥ ‖R y‖² as the cone (φ + ℓ, φ − ℓ, 2 R y).
        head = Coo(np.array([0, 0, 1, 1]), np.array([0, n + 1, 0, n + 1]), np.array([1.0, 1.0, 1.0, -1.0]), (2, width))
        tail = Coo.dense(2.0 * R, np.arange(1, n + 1), width)
        cost.add("soc", Coo.stack([head, tail], width), [2 + R.shape[0]])
        used = np.any(R != 0, axis=0)
        reach = np.where(used, np.maximum(np.abs(bounds.lower), np.abs(bounds.upper)), 0.0)
        epigraph_upper = float(np.sum((np.abs(R) @ reach) ** 2)) if np.all(np.isfinite(reach)) else np.inf
    objective = np.concatenate([[form.cost_constant], form.cost_linear])
    return CopyData(form, bounds, box, linear, cones, cost, objective, width, epigraph_upper)
