"""Solver choice and one status vocabulary for convex (conic) solves.

Free solvers only by default: Clarabel for SDPs. MOSEK is used only when asked for and
licensed. Every solver's own status words are mapped onto :class:`SolveStatus` by one
table per solver (:data:`CLARABEL_STATUS` for the ``clarabel`` wheel,
:data:`DRAKE_RESULT` for pydrake's ``SolutionResult``, refined by
:data:`DRAKE_DETAILS` where a solver's details say more). Infeasibility is a status;
an inexact solve is the flagged status ``INACCURATE`` with :func:`advice`; a numerical
failure becomes :class:`~contactplan.errors.SolverError` naming the solver and its word.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Literal

from contactplan.errors import InfeasibleProblemError, InputError, SolverError

log = logging.getLogger(__name__)

ConicSolverName = Literal["clarabel", "scs", "csdp", "mosek"]


class SolveStatus(StrEnum):
    """What a convex solve established (a ``str``: JSON writes its value).

    * ``OPTIMAL`` -- converged to the requested tolerance;
    * ``INACCURATE`` -- stopped short of it (Clarabel's AlmostSolved, an iteration or
      time limit): the iterate is usable, its objective is not certified by itself;
    * ``INFEASIBLE`` -- the solver returned a certificate of primal infeasibility;
    * ``INFEASIBLE_INACCURATE`` -- an infeasibility certificate short of tolerance;
    * ``UNBOUNDED`` -- a certificate of dual infeasibility (the primal is unbounded or
      infeasible);
    * ``NUMERICAL_ERROR`` -- the solver failed (no usable iterate);
    * ``CUTOFF`` -- stopped on purpose once its certified bound passed the caller's cutoff:
      the bound holds, the iterate is not a solution.
    """

    OPTIMAL = "optimal"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    INFEASIBLE_INACCURATE = "infeasible_inaccurate"
    UNBOUNDED = "unbounded"
    NUMERICAL_ERROR = "numerical_error"
    CUTOFF = "cutoff"

    @property
    def usable(self) -> bool:
        """Whether the solve returned a primal-dual iterate worth reading."""
        return self in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE)

    @property
    def infeasible(self) -> bool:
        """Whether the solver claims primal infeasibility (certified or not)."""
        return self in (SolveStatus.INFEASIBLE, SolveStatus.INFEASIBLE_INACCURATE)


CLARABEL_STATUS: dict[str, SolveStatus] = {
    "Solved": SolveStatus.OPTIMAL,
    "AlmostSolved": SolveStatus.INACCURATE,
    "MaxIterations": SolveStatus.INACCURATE,
    "MaxTime": SolveStatus.INACCURATE,
    "PrimalInfeasible": SolveStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": SolveStatus.INFEASIBLE_INACCURATE,
    "DualInfeasible": SolveStatus.UNBOUNDED,
    "AlmostDualInfeasible": SolveStatus.UNBOUNDED,
    "NumericalError": SolveStatus.NUMERICAL_ERROR,
    "InsufficientProgress": SolveStatus.NUMERICAL_ERROR,
    "CallbackTerminated": SolveStatus.CUTOFF,
    "Unsolved": SolveStatus.NUMERICAL_ERROR,
}
"""The ``clarabel`` wheel's ``SolverStatus`` names."""

DRAKE_RESULT: dict[str, SolveStatus] = {
    "SolutionFound": SolveStatus.OPTIMAL,
    "IterationLimit": SolveStatus.INACCURATE,
    "InfeasibleConstraints": SolveStatus.INFEASIBLE,
    "InfeasibleOrUnbounded": SolveStatus.INFEASIBLE,
    "Unbounded": SolveStatus.UNBOUNDED,
    "DualInfeasible": SolveStatus.UNBOUNDED,
    "SolverSpecificError": SolveStatus.NUMERICAL_ERROR,
    "InvalidInput": SolveStatus.NUMERICAL_ERROR,
    "UnknownError": SolveStatus.NUMERICAL_ERROR,
    "SolutionResultNotSet": SolveStatus.NUMERICAL_ERROR,
}
"""pydrake ``SolutionResult`` names (without the ``k``)."""

DRAKE_DETAILS: dict[str, SolveStatus] = {
    "AlmostSolved": SolveStatus.INACCURATE,
    "AlmostPrimalInfeasible": SolveStatus.INFEASIBLE_INACCURATE,
}
"""Solver-details status words that refine a pydrake result (Drake's Clarabel reports
AlmostSolved as ``SolutionFound``)."""

INFEASIBLE_STATUSES = ("InfeasibleConstraints", "InfeasibleOrUnbounded", SolveStatus.INFEASIBLE.value)
"""Status words by which a solver proves a program infeasible (pydrake's and ours)."""

_ADVICE = {
    SolveStatus.INACCURATE: "the solve stopped short of its tolerance; its dual bound stays valid but may be loose: "
    "tighten SolverChoice.tolerance or raise the iteration limit",
    SolveStatus.INFEASIBLE_INACCURATE: "infeasibility was not certified to tolerance: the program is re-checked before it is dropped",
    SolveStatus.NUMERICAL_ERROR: "rescale the problem or try SolverChoice(extra_options=(('static_regularization_constant', 1e-7),))",
}


def advice(status: SolveStatus) -> str:
    """What to do about ``status`` (empty where nothing is to be done)."""
    return _ADVICE.get(status, "")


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
        """pydrake ``SolverOptions`` of this choice."""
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
    """pydrake's status word of a ``MathematicalProgramResult`` (e.g. ``"SolutionFound"``)."""
    return str(result.get_solution_result()).split(".")[-1].removeprefix("k")


def drake_status(result) -> SolveStatus:
    """:class:`SolveStatus` of a pydrake result: :data:`DRAKE_RESULT`, refined by the
    solver details' own word (:data:`DRAKE_DETAILS`) where they expose one."""
    status = DRAKE_RESULT.get(status_name(result), SolveStatus.NUMERICAL_ERROR)
    try:
        word = str(result.get_solver_details().status)
    except (AttributeError, RuntimeError, TypeError):
        return status
    return DRAKE_DETAILS.get(word, status)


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
