"""How tight a relaxation was, measured at its solution.

* Eigenvalue ratio λ₂/λ₁ of every moment block: 0 means the block is rank one, i.e.
  the relaxation is exact on that block.
* Violation |xᵀQx + bᵀx + c| of every quadratic equality of the original QCQP at the
  read-back point ξ = X e₁.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np


def moment_eigenvalue_ratios(result, moment_blocks: Iterable[np.ndarray]) -> list[float]:
    """λ₂/λ₁ of each moment block (eigenvalues in decreasing order).

    Args:
        result: a pydrake result, or any callable mapping an array of decision
            variables to their values.
        moment_blocks: symbolic moment matrices.
    """
    getter = result.GetSolution if hasattr(result, "GetSolution") else result
    ratios = []
    for block in moment_blocks:
        values = np.asarray(getter(block), dtype=float).reshape(block.shape)
        values = 0.5 * (values + values.T)
        eig = np.sort(np.linalg.eigvalsh(values))[::-1]
        ratios.append(float(max(eig[1], 0.0) / eig[0]) if eig[0] > 0 and len(eig) > 1 else 0.0)
    return ratios


def quadratic_equality_violations(
    prog,
    values: Callable[[np.ndarray], np.ndarray],
    family: Callable[[str], str] = lambda description: description or "quadratic",
) -> dict[str, float]:
    """Worst violation of each family of quadratic equalities of ``prog``.

    Args:
        prog: the original QCQP.
        values: maps an array of decision variables to their values at the point.
        family: maps a constraint's description to its family name (constraints are
            named when built, e.g. ``"so2"``, ``"torque"``, ``"complementarity"``).

    Returns:
        {family: max |residual|} over equality-constrained quadratic constraints.
    """
    worst: dict[str, float] = {}
    for binding in prog.quadratic_constraints():
        evaluator = binding.evaluator()
        lb, ub = evaluator.lower_bound(), evaluator.upper_bound()
        if not np.allclose(lb, ub):
            continue
        x = values(binding.variables())
        residual = float(np.max(np.abs(evaluator.Eval(x) - lb)))
        name = family(evaluator.get_description())
        worst[name] = max(worst.get(name, 0.0), residual)
    return worst
