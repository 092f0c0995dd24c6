"""Encoders: contact facts → linear inequalities and quadratic equalities.

A complementarity constraint 0 ≤ f ⊥ g ≥ 0 (f, g affine) is written as

    f ≥ 0,   g ≥ 0   (linear inequalities),     f · g = 0   (one quadratic equality),

which is exact, and whose product structure the RLT relaxation exploits. Per contact:

* normal:   0 ≤ φ ⊥ λ_n ≥ 0;
* friction (polyhedral cone with generators ±t, e = [1, 1]):
      0 ≤ γ e + D v_rel ⊥ λ_f ≥ 0,    D = [+1, −1]ᵀ,  λ_f = (λ_f⁺, λ_f⁻),
      0 ≤ μ λ_n − eᵀ λ_f ⊥ γ ≥ 0,
  so the friction force is λ_t = λ_f⁺ − λ_f⁻: sticking (v_rel = 0, |λ_t| ≤ μλ_n) or
  sliding (λ_t = −μ λ_n sign(v_rel), γ = |v_rel|).

Every quadratic equality carries a description naming its family ("complementarity",
"so2", "torque", "rotation") so that tightness is reported per family. Given a
*pattern* (which side of each pair is zero, read from a relaxation), the same encoder
writes the linear equality of that side instead of the product.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Mapping

import numpy as np

from contactplan.errors import InputError

PairKey = tuple[str, int, str]
"""(contact name, knot index, role) of one complementarity pair; role is
``"normal"``, ``"friction+"``, ``"friction-"`` or ``"cone"``."""

Side = Literal["f", "g"]
"""Which factor of a pair is zero in a complementarity pattern."""

Pattern = Mapping[PairKey, Side]


@dataclass(frozen=True)
class ComplementarityPair:
    """One pair 0 ≤ f ⊥ g ≥ 0 of a program (f, g symbolic affine expressions)."""

    key: PairKey
    f: object
    g: object


def as_expression(value):
    """``value`` (float, Variable or Expression) as a pydrake ``Expression``."""
    from pydrake.symbolic import Expression, Variable

    if isinstance(value, Expression):
        return value
    if isinstance(value, Variable):
        return Expression(value)
    return Expression(float(value))


def _is_constant(expr) -> bool:
    return expr.GetVariables().empty()


def _degree(expr) -> int:
    from pydrake.symbolic import Polynomial

    return 0 if _is_constant(expr) else Polynomial(expr).TotalDegree()


def add_constraint(prog, expr, lower: float, upper: float, description: str) -> None:
    """Add ``lower ≤ expr ≤ upper`` as a linear or (named) quadratic constraint.

    Affine ``expr`` gives a linear (equality) constraint, quadratic ``expr`` a
    ``QuadraticConstraint``; both carry ``description``. A constant ``expr`` adds nothing
    if it satisfies the bounds.

    Raises:
        InputError: a constant outside the bounds (a contradiction in the model), or a
            degree above two.
    """
    expr = as_expression(expr).Expand()
    degree = _degree(expr)
    if degree == 0:
        value = expr.Evaluate()
        if not lower - 1e-12 <= value <= upper + 1e-12:
            raise InputError(f"{description}: the constant {value:.6g} is outside [{lower:g}, {upper:g}]")
        return
    if degree == 1:
        if lower == upper:
            binding = prog.AddLinearEqualityConstraint(expr, lower)
        else:
            binding = prog.AddLinearConstraint(expr, lower, upper)
    elif degree == 2:
        binding = prog.AddQuadraticConstraint(expr, lower, upper)
    else:
        raise InputError(f"{description} has degree {degree}; only quadratic programs can be relaxed")
    binding.evaluator().set_description(description)


def add_equality(prog, expr, description: str) -> None:
    """Add ``expr = 0`` (see :func:`add_constraint`)."""
    add_constraint(prog, expr, 0.0, 0.0, description)


def add_nonnegative(prog, expr, description: str) -> None:
    """Add the linear inequality ``expr ≥ 0`` (see :func:`add_constraint`)."""
    add_constraint(prog, expr, 0.0, np.inf, description)


def add_complementarity(
    prog, pair: ComplementarityPair, pattern: Pattern | None = None, tolerance: float = 0.0
) -> None:
    """Encode 0 ≤ f ⊥ g ≥ 0: both factors non-negative and f·g = 0.

    With ``pattern`` containing ``pair.key`` the product is replaced by the linear
    equality of the chosen side (f = 0 or g = 0). With ``tolerance`` ε > 0 the product is
    only bounded, f·g ≤ ε (Scholtes' regularization, for homotopy rounding). Constant
    factors are simplified: a zero factor leaves only the other's sign constraint, a
    positive one forces the other to 0.
    """
    f, g = as_expression(pair.f), as_expression(pair.g)
    name = f"{pair.key[0]} {pair.key[2]} at knot {pair.key[1]}"
    add_nonnegative(prog, f, f"{name}: first factor")
    add_nonnegative(prog, g, f"{name}: second factor")
    for constant, other in ((f, g), (g, f)):
        if _is_constant(constant):
            if constant.Evaluate() > 1e-12:
                add_equality(prog, other, "complementarity")
            return
    side = None if pattern is None else pattern.get(pair.key)
    if side is None:
        add_constraint(prog, f * g, -np.inf if tolerance > 0.0 else 0.0, tolerance, "complementarity")
    else:
        add_equality(prog, f if side == "f" else g, "complementarity")


def normal_pairs(contact: str, knot: int, phi, lambda_n) -> list[ComplementarityPair]:
    """0 ≤ φ ⊥ λ_n ≥ 0 (contact or non-contact)."""
    return [ComplementarityPair((contact, knot, "normal"), phi, lambda_n)]


def friction_pairs(
    contact: str, knot: int, mu: float, lambda_n, lambda_f: np.ndarray, gamma, v_rel
) -> list[ComplementarityPair]:
    """The polyhedral Coulomb friction LCP of one 2-D contact (sticking / sliding ±)."""
    plus, minus = lambda_f
    return [
        ComplementarityPair((contact, knot, "friction+"), gamma + v_rel, plus),
        ComplementarityPair((contact, knot, "friction-"), gamma - v_rel, minus),
        ComplementarityPair((contact, knot, "cone"), mu * lambda_n - plus - minus, gamma),
    ]
