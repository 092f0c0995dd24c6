"""All exceptions raised by contactplan, in one place.

Every error a user can cause subclasses both :class:`ContactPlanError` and the builtin
it refines (bad input is a ``ValueError``), so callers can catch either.
"""

from __future__ import annotations


class ContactPlanError(Exception):
    """Base class of every contactplan error."""


class InputError(ContactPlanError, ValueError):
    """A parameter or input value is invalid (NaN, out of range, unknown name...)."""


class GeometryError(InputError):
    """A polygon is degenerate, self-intersecting, or not convex where it must be."""


class InfeasibleProblemError(ContactPlanError, RuntimeError):
    """The (relaxed) planning problem has no solution, e.g. an unreachable goal."""

    def __init__(self, message: str, status: str = "infeasible") -> None:
        super().__init__(message)
        self.status = status


class SolverError(ContactPlanError, RuntimeError):
    """A numerical solver failed; ``solver`` and ``status`` name what happened."""

    def __init__(self, message: str, solver: str = "", status: str = "") -> None:
        super().__init__(message)
        self.solver = solver
        self.status = status


def check_finite(name: str, values, owner: str = "") -> None:
    """Raise :class:`InputError` if ``values`` contains NaN or infinity.

    The message names the input (``"start pose of push"``) and the bad value.
    """
    import numpy as np

    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        where = f" of {owner}" if owner else ""
        raise InputError(f"Input {name}{where} contains NaN or infinity: {arr.tolist()}.")
