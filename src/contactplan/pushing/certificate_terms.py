"""The vocabulary of certificates: kinds of lower bounds and the statuses of what certifies them.

A lower bound L certifies every plan of the problem class it was computed for: cost ≥ L. How
far L can be trusted depends on how it was obtained (:class:`BoundKind`) and on the statuses
of the solves behind it (:func:`status_label`, :func:`is_exact`).
"""

from __future__ import annotations

from contactplan.gcs.shortest_path import BoundKind

__all__ = ["BoundKind", "bound_kind_of", "is_exact", "status_label", "weakest"]


def bound_kind_of(solution) -> BoundKind:
    """The kind of the bound of a relaxed solution; of anything that states none (a path
    bound: primal restriction objectives), ``PRIMAL``."""
    return getattr(solution, "bound_kind", None) or BoundKind.PRIMAL


def weakest(kinds) -> BoundKind:
    """The kind of a least bound over parts of these kinds: the least trustworthy one, in
    the order primal (to the solver's tolerance) < path (restriction objectives as
    reported) < dual (valid at any tolerance); dual for no parts."""
    kinds = set(kinds)
    return next((k for k in (BoundKind.PRIMAL, BoundKind.PATH, BoundKind.DUAL) if k in kinds), BoundKind.DUAL)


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
