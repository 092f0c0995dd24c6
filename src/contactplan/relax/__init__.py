"""QCQP -> SDP relaxation layer shared by every planner.

A planner writes its problem as a pydrake ``MathematicalProgram`` with linear and
quadratic costs/constraints over variables grouped by knot point; this layer lifts it
(:mod:`~contactplan.relax.relaxation`), optionally tightens it with localizing matrices
(:mod:`~contactplan.relax.localizing`), solves it with a free conic solver
(:mod:`~contactplan.relax.solvers`) and measures how tight it was
(:mod:`~contactplan.relax.tightness`).
"""

from contactplan.relax.localizing import localize_bounded
from contactplan.relax.relaxation import Relaxation, RelaxationOptions, relax
from contactplan.relax.solvers import SolverChoice, solve_convex
from contactplan.relax.tightness import (
    moment_eigenvalue_ratios,
    quadratic_equality_violations,
)

__all__ = [
    "Relaxation",
    "RelaxationOptions",
    "SolverChoice",
    "localize_bounded",
    "moment_eigenvalue_ratios",
    "quadratic_equality_violations",
    "relax",
    "solve_convex",
]
