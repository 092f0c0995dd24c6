"""The vocabulary of certificates: kinds of lower bounds and the statuses of what certifies them.

A lower bound L certifies every plan of the problem class it was computed for: cost ≥ L. How
far L can be trusted depends on how it was obtained (:class:`BoundKind`) and on the statuses
of the solves behind it (:func:`status_label`, :func:`is_exact`).
"""

from __future__ import annotations

from enum import Enum


class BoundKind(Enum):
    """How a lower bound was obtained.

    ``DUAL``: the objective of a dual feasible point of the relaxation (weak duality: valid at
    any solver tolerance). ``PRIMAL_CORRECTED``: the primal objective corrected by the
    solver's measured residuals over bounded variables (valid at any tolerance). ``PATH``:
    the least convex-restriction cost over every path of the graph. ``PRIMAL``: the
    relaxation's primal objective as the solver reports it, valid only to the solver's
    tolerance.
    """

    DUAL = "dual"
    PRIMAL_CORRECTED = "primal_corrected"
    PATH = "path"
    PRIMAL = "primal"

    @property
    def rigorous(self) -> bool:
        """Valid whatever the solver's tolerance."""
        return self is not BoundKind.PRIMAL


def bound_kind_of(solution) -> BoundKind:
    """The kind of the bound of a relaxed solution of :mod:`contactplan.gcs.shortest_path`:
    its ``bound_kind`` where it states one, else the primal objective."""
    kind = getattr(solution, "bound_kind", None)
    if kind is None:
        return BoundKind.PRIMAL
    name = str(getattr(kind, "value", kind)).lower().replace("-", "_")
    return next((k for k in BoundKind if k.value == name or k.name.lower() == name), BoundKind.PRIMAL)


def weakest(kinds) -> BoundKind:
    """The kind of a least bound over parts of these kinds (the least trustworthy one)."""
    order = (BoundKind.PRIMAL, BoundKind.PRIMAL_CORRECTED, BoundKind.DUAL, BoundKind.PATH)
    kinds = set(kinds)
    return next((k for k in order if k in kinds), BoundKind.DUAL)


_EXACT = {"success", "solved", "solutionfound", "optimal"}


def status_label(status) -> str:
    """A solver status (an enum member or a string) as a plain string for reports."""
    if status is None:
        return "infeasible"
    return str(getattr(status, "value", status))


def is_exact(status) -> bool:
    """Whether a solve with this status certifies its bound as solved (an "almost solved"
    or inaccurate stop does not)."""
    return status_label(status).lower().replace("_", "").replace(" ", "") in _EXACT
