"""The vocabulary of certificates: kinds of lower bounds and the statuses of what certifies them.

A lower bound L certifies every plan of the problem class it was computed for: cost ≥ L. How
far L can be trusted depends on how it was obtained (:class:`BoundKind`) and on the statuses
of the solves behind it (:func:`status_label`, :func:`is_exact`).
"""

from __future__ import annotations

from enum import Enum


class BoundKind(Enum):
    """How a lower bound was obtained.

    ``DUAL``: the objective of the relaxation's dual iterate, corrected for its residuals over
    the bounded variables (:mod:`contactplan.gcs.certificate`): valid at any solver tolerance.
    ``PATH``: the least convex-restriction cost over every path of the graph. ``PRIMAL``: a
    primal objective as the solver reports it (a solver other than Clarabel, or the
    restrictions of a path bound), valid only to the solver's tolerance.
    """

    DUAL = "dual"
    PATH = "path"
    PRIMAL = "primal"

    @property
    def rigorous(self) -> bool:
        """Valid whatever the solver's tolerance."""
        return self is BoundKind.DUAL


def bound_kind_of(solution) -> BoundKind:
    """The kind of the bound of a relaxed solution (:class:`contactplan.gcs.BoundKind`); of
    anything that states none (a path bound: primal restriction objectives), ``PRIMAL``."""
    from contactplan.gcs.shortest_path import BoundKind as RelaxationBound

    kind = getattr(solution, "bound_kind", None)
    return BoundKind.DUAL if kind is RelaxationBound.DUAL else BoundKind.PRIMAL


def weakest(kinds) -> BoundKind:
    """The kind of a least bound over parts of these kinds (the least trustworthy one)."""
    kinds = set(kinds)
    return next((k for k in (BoundKind.PRIMAL, BoundKind.DUAL) if k in kinds), BoundKind.DUAL)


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
