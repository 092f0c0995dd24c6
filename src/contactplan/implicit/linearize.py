"""Rotations written around a reference: the linear parts a relaxation can multiply.

:class:`Tightening` says which redundant facts the transcription writes;
:class:`Linearizer` is the part of the transcription's builder that writes a rotated
vector R(c, s) v as R̄ v + ε with a bounded correction ε (see :class:`Tightening`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contactplan.implicit.complementarity import add_equality, add_nonnegative
from contactplan.implicit.knots import BodyKnot, Knot


@dataclass(frozen=True)
class Tightening:
    """Redundant facts written into the QCQP for its relaxation; none changes the feasible set.

    Attributes:
        heading_arcs: bound (c, s) of every box (and a link finger's joint) at every knot
            by its reachable arc (:func:`~contactplan.implicit.bounds.heading_arcs`): the
            arc's box as variable bounds and its chord's half-plane as a linear row.
        linear_link: write every rotation of a body-frame vector v at knot k as
            R v = R̄ v + ε, with R̄ the rotation of the arc's middle and ε a variable defined
            by ε = (R − R̄) v (a "rotation" equality). The rest becomes linear (the finger's
            world/body link p_WF = p_WB + R p_BF, the finger forces in the force balance,
            the table arms in the torque balance), and linear equalities are what the
            relaxation multiplies by every variable of a block; products of the quadratic
            ones would need degree-3 moments. Since ‖R − R̄‖ = 2|sin((θ − θ̄)/2)| ≤ κ =
            2 sin(w/2) on an arc of half-width w, ε obeys the implied linear rows
            |ε_i| ≤ κ (n_Bᵀ p_BF + half face) for the link (‖p_BF‖ ≤ |φ + d| + |τ|),
            |ε_i| ≤ κ √(1 + μ²) λ_n for a finger force (friction cone) and
            |δ| ≤ κ ‖r‖ √(1 + μ²) λ_n for a table torque. Exact at w = 0 (the planar push
            with the heading pinned relaxes as tightly as the ``translate`` push), weaker as
            the arcs widen.
    """

    heading_arcs: bool = True
    linear_link: bool = True


class Linearizer:
    """Mixin of the transcription builder: needs ``self.prog``, ``self.arcs``,
    ``self.tightening`` and ``self.variable``."""

    def linearized(self, knot: Knot, k: int, body: str) -> bool:
        """Whether rotations of ``body`` at knot k are written around the arc's middle."""
        arc = self.arcs[body][k]
        return k > 0 and self.tightening.linear_link and self.tightening.heading_arcs and arc.restricts

    def correction(self, knot: Knot, k: int, name: str, exact, approx, limit: float, scale=None,
                   interface: bool = False):
        """A variable ε = exact − approx ("rotation") returned as ``approx + ε``: the linear
        part a relaxation multiplies by every variable. |ε| ≤ ``limit``, and if ``scale``
        (an affine expression ≥ 0 that bounds ‖v‖ of the rotated vector) is given, also the
        linear rows |ε| ≤ κ · scale with κ = limit / (the bound on scale's value) folded in
        by the caller: |ε| ≤ ``scale``."""
        eps = self.variable(knot, f"{name}[{k}]", -limit, limit, interface)
        add_equality(self.prog, eps - (exact - approx), "rotation")
        if scale is not None:
            add_nonnegative(self.prog, scale - eps, f"{name} correction at knot {k}")
            add_nonnegative(self.prog, scale + eps, f"{name} correction at knot {k}")
        return approx + eps

    def kappa(self, body: str, k: int) -> float:
        """‖R − R̄‖ on the arc of ``body`` at knot k: 2 sin(w/2)."""
        return 2.0 * math.sin(0.5 * min(self.arcs[body][k].half_width, math.pi))

    def rotated(self, knot: Knot, k: int, body: str, pose: BodyKnot, v, norm: float, name: str,
                norm_expr=None, interface: bool = False):
        """R(c, s) v, exactly or (``linear_link``) as R̄ v + ε with R̄ the rotation of the
        arc's middle and |ε_i| ≤ ‖R − R̄‖ ‖v‖ ≤ κ ``norm`` (``norm`` bounds ‖v‖; the affine
        ``norm_expr`` ≥ ‖v‖, if given, adds the rows |ε_i| ≤ κ ``norm_expr``)."""
        exact = pose.rotate(v)
        if not self.linearized(knot, k, body):
            return exact
        arc = self.arcs[body][k]
        approx = BodyKnot(0.0, 0.0, math.cos(arc.middle), math.sin(arc.middle)).rotate(v)
        kappa = self.kappa(body, k)
        scale = None if norm_expr is None else kappa * norm_expr
        return np.array([self.correction(knot, k, f"{name}.{axis}", exact[i], approx[i], kappa * norm, scale, interface)
                         for i, axis in enumerate("xy")], dtype=object)
