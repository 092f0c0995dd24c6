"""Semidefinite relaxation of a QCQP written as a pydrake ``MathematicalProgram``.

For a QCQP in x = [1; y]

    min xᵀQ₀x  s.t.  xᵀQᵢx ≥ 0 (equalities as pairs),  A x ≥ 0,  B x = 0,

the lift X = x xᵀ is replaced by the moment matrix X = [[1, yᵀ], [y, Y]] ⪰ 0 (Shor).
Redundant products tighten it:

* ``eq``  -- products of the linear equalities with every variable, B X = 0;
* ``rlt`` -- additionally the pairwise products of linear inequalities, A X Aᵀ ≥ 0
  (reformulation-linearization), and A X e₁ ≥ 0.

With ``sparsity="band"`` the caller groups the variables (one group per pair of
consecutive knot points); each group gets its own moment block and blocks agree on
their overlaps. The trajectory is read back as the first moment ξ = X e₁, i.e. the
values of the original variables.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np

from contactplan.errors import InputError

Variant = Literal["shor", "eq", "rlt"]
Sparsity = Literal["band", "dense"]


@dataclass(frozen=True)
class RelaxationOptions:
    """Which redundant products to add and how to split the moment matrix.

    Attributes:
        variant: ``"shor"`` (moment matrix only), ``"eq"`` (+ products of linear
            equalities with the variables), ``"rlt"`` (+ pairwise products of linear
            inequalities; the strongest and the default).
        sparsity: ``"band"`` for one PSD block per variable group (consecutive knot
            pairs), ``"dense"`` for one block over all variables.
    """

    variant: Variant = "rlt"
    sparsity: Sparsity = "band"

    def __post_init__(self) -> None:
        if self.variant not in ("shor", "eq", "rlt"):
            raise InputError(
                f"RelaxationOptions.variant must be one of 'shor', 'eq', 'rlt'; got {self.variant!r}."
            )
        if self.sparsity not in ("band", "dense"):
            raise InputError(
                f"RelaxationOptions.sparsity must be 'band' or 'dense'; got {self.sparsity!r}."
            )


@dataclass
class Relaxation:
    """A relaxed program together with what is needed to read it back.

    Attributes:
        program: the convex (SDP) ``MathematicalProgram``.
        original: the QCQP it relaxes (kept for tightness metrics and rounding).
        moment_blocks: one symbolic matrix of decision variables per PSD block.
    """

    program: object
    original: object
    moment_blocks: list[np.ndarray] = field(default_factory=list)

    def second_moment(self, u, v):
        """The moment variable standing for u·v, from a block holding both variables.

        Blocks are laid out as Drake builds them, [[Y, y], [yᵀ, 1]]: the last row holds
        the first moments y of the block's variables.
        """
        for block in self.moment_blocks:
            ids = [x.get_id() for x in block[-1, :-1]]
            if u.get_id() in ids and v.get_id() in ids:
                return block[ids.index(u.get_id()), ids.index(v.get_id())]
        raise InputError(f"no moment block holds both {u.get_name()} and {v.get_name()}.")

    @property
    def num_psd_blocks(self) -> int:
        """PSD constraints of the relaxed program (two per localized moment block)."""
        return len(self.program.positive_semidefinite_constraints())

    @property
    def num_variables(self) -> int:
        return int(self.program.num_vars())


def _drake_options(variant: Variant):
    from pydrake.solvers import SemidefiniteRelaxationOptions

    opts = SemidefiniteRelaxationOptions()
    # Drake names these after what they add (their docstrings are swapped in 1.58).
    opts.add_implied_linear_equality_constraints = variant in ("eq", "rlt")
    opts.add_implied_linear_constraints = variant == "rlt"
    return opts


def relax(
    prog,
    variable_groups: Sequence[Sequence[object]] | None = None,
    options: RelaxationOptions = RelaxationOptions(),
) -> Relaxation:
    """Relax the QCQP ``prog`` into an SDP.

    Args:
        prog: pydrake ``MathematicalProgram`` with only linear/quadratic costs and
            constraints.
        variable_groups: variables of each PSD block (``sparsity="band"``). Every
            non-convex term must lie inside one group. Ignored for ``"dense"``.
        options: products to add and sparsity.

    Returns:
        The :class:`Relaxation`; its program contains the original variables as the
        first moments, so ``result.GetSolution(y)`` reads the trajectory back.
    """
    from pydrake.solvers import MakeSemidefiniteRelaxation
    from pydrake.symbolic import Variables

    drake_opts = _drake_options(options.variant)
    if options.sparsity == "band" and variable_groups:
        groups = [Variables(list(g)) for g in variable_groups]
        relaxed = MakeSemidefiniteRelaxation(prog, groups, drake_opts)
    else:
        relaxed = MakeSemidefiniteRelaxation(prog, drake_opts)
    blocks = []
    for binding in relaxed.positive_semidefinite_constraints():
        n = binding.evaluator().matrix_rows()
        blocks.append(np.asarray(binding.variables()).reshape(n, n))
    return Relaxation(program=relaxed, original=prog, moment_blocks=blocks)
