"""contactplan: planning through contact with convex optimization.

Two planners share one QCQP -> SDP relaxation layer (:mod:`contactplan.relax`):

* :mod:`contactplan.pushing` -- planar pushing as a shortest path in a graph of
  convex sets (one vertex per contact mode, each relaxed to a spectrahedron);
* :mod:`contactplan.implicit` -- contact-implicit planning, where contact modes are
  complementarity constraints inside one QCQP relaxed to one SDP.

Heavy dependencies (pydrake, matplotlib) are imported by the submodules that need
them, so ``import contactplan`` stays fast.
"""

from contactplan.errors import (
    ContactPlanError,
    GeometryError,
    InfeasibleProblemError,
    InputError,
    SolverError,
)

__all__ = [
    "ContactPlanError",
    "GeometryError",
    "InfeasibleProblemError",
    "InputError",
    "SolverError",
]
__version__ = "0.1.0"
