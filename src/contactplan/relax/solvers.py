"""Solver choice and one status vocabulary for convex (conic) solves.

Free solvers only by default: Clarabel for SDPs. MOSEK is used only when asked for and
licensed. Solver failures become :class:`~contactplan.errors.SolverError` /
:class:`~contactplan.errors.InfeasibleProblemError` naming the solver and its status.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Literal

from contactplan.errors import InfeasibleProblemError, InputError, SolverError

log = logging.getLogger(__name__)

ConicSolverName = Literal["clarabel", "scs", "csdp", "mosek"]

INFEASIBLE_STATUSES = ("InfeasibleConstraints", "InfeasibleOrUnbounded")
"""Statuses (of :func:`status_name`) by which a solver proves a program infeasible."""


@dataclass(frozen=True)
class SolverChoice:
    """Which conic solver to use and its tolerances.

    Attributes:
        name: ``"clarabel"`` (default, free), ``"scs"``, ``"csdp"`` or ``"mosek"``
            (licence needed).
        tolerance: relative/absolute gap and feasibility tolerance passed to the solver.
        extra_options: further solver-specific options as (name, value) pairs, passed
            through verbatim, e.g. ``(("static_regularization_constant", 1e-7),)``.
    """

    name: ConicSolverName = "clarabel"
    tolerance: float = 1e-6
    extra_options: tuple[tuple[str, float | int | str], ...] = ()

    def __post_init__(self) -> None:
        if self.name not in ("clarabel", "scs", "csdp", "mosek"):
            raise InputError(
                f"solver must be one of clarabel, scs, csdp, mosek; got {self.name!r}."
            )
        if not (self.tolerance > 0):
            raise InputError(f"solver tolerance must be positive; got {self.tolerance!r}.")

    def sets(self, name: str) -> bool:
        """Whether ``extra_options`` sets the solver option ``name``."""
        return name in dict(self.extra_options)

    def with_option(self, name: str, value: float | int | str) -> SolverChoice:
        """A copy with the solver option ``name`` set to ``value`` (replacing an earlier value)."""
        options = dict(self.extra_options)
        options[name] = value
        return replace(self, extra_options=tuple(options.items()))

    def make(self):
        """Return a pydrake solver instance, checking it can run here."""
        from pydrake.solvers import ClarabelSolver, CsdpSolver, MosekSolver, ScsSolver

        solver = {
            "clarabel": ClarabelSolver,
            "scs": ScsSolver,
            "csdp": CsdpSolver,
            "mosek": MosekSolver,
        }[self.name]()
        if not (solver.available() and solver.enabled()):
            hint = " (MOSEK needs a licence: set MOSEKLM_LICENSE_FILE)" if self.name == "mosek" else ""
            raise InputError(f"solver {self.name!r} is not available or not enabled here{hint}.")
        return solver

    def options(self):
        from pydrake.solvers import ClarabelSolver, CsdpSolver, MosekSolver, ScsSolver, SolverOptions

        opts = SolverOptions()
        if self.name == "clarabel":
            sid = ClarabelSolver.id()
            for key in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
                opts.SetOption(sid, key, self.tolerance)
        sid = {"clarabel": ClarabelSolver, "scs": ScsSolver, "csdp": CsdpSolver, "mosek": MosekSolver}[self.name].id()
        for key, value in self.extra_options:
            opts.SetOption(sid, key, value)
        return opts


def status_name(result) -> str:
    """Short lower-case status of a pydrake ``MathematicalProgramResult``."""
    return str(result.get_solution_result()).split(".")[-1].removeprefix("k")


def solve_convex(prog, choice: SolverChoice = SolverChoice(), what: str = "relaxation"):
    """Solve a convex program; raise a named error unless a solution was found.

    Returns:
        The pydrake ``MathematicalProgramResult``.

    Raises:
        InfeasibleProblemError: the solver proved (primal) infeasibility.
        SolverError: any other failure (numerical error, iteration limit...).
    """
    solver = choice.make()
    result = solver.Solve(prog, None, choice.options())
    status = status_name(result)
    if result.is_success():
        return result
    if status in INFEASIBLE_STATUSES:
        raise InfeasibleProblemError(
            f"the {what} is infeasible ({choice.name} status {status})", status=status
        )
    raise SolverError(
        f"{choice.name} failed on the {what} with status {status}", solver=choice.name, status=status
    )
