"""The planner in a child process, so that a solver that aborts its process becomes an error.

Drake 1.58 bundles Clarabel 0.11.1, which on rare problems panics inside its PSD cone
("Eigval error", psdtrianglecone.rs) and aborts the whole process: no Python exception
is raised, the program just dies. :func:`plan_in_child` runs the planner in a child
interpreter instead (``python -m contactplan.isolation``, the problem in and the
plan out as pickles on its stdin/stdout; its log lines, and anything else it prints, go
to the same stderr). If the child dies, the plan is tried once more with Clarabel's
iterative refinement switched on (it is off by default for speed; with it on, the panic
did not occur on the instances where we could reproduce it); if that child dies too, the
failure is a :class:`~contactplan.errors.SolverError` that says so.

A fresh interpreter rather than a fork: Drake's ``SolveInParallel`` runs on OpenMP
(libgomp), which is not fork-safe (a child forked from a process that has already solved
in parallel hangs in its first parallel solve), and rather than ``multiprocessing``'s
spawn, which would re-import the caller's main script.
"""

from __future__ import annotations

import logging
import os
import pickle
import subprocess
import sys
import traceback
from dataclasses import replace
from typing import Callable

from contactplan.errors import ContactPlanError, SolverError
from contactplan.pushing.config import PushingConfig
from contactplan.pushing.plan import Plan
from contactplan.pushing.planner import PushingPlanner
from contactplan.pushing.problem import PushingProblem

log = logging.getLogger(__name__)


def plan_document(problem: PushingProblem) -> dict:
    """The plan document of ``PushingPlanner().plan(problem)``."""
    return PushingPlanner().plan(problem).document


def with_iterative_refinement(config: PushingConfig) -> PushingConfig:
    """``config`` with Clarabel's iterative refinement switched on."""
    return replace(config, solver=config.solver.with_option("iterative_refinement_enable", 1))


def _logging_setup() -> dict:
    """The caller's log level and format, for the child to log the same way."""
    root = logging.getLogger()
    formatter = next((h.formatter for h in root.handlers if h.formatter is not None), None)
    return {
        "configured": bool(root.handlers),
        "level": logging.getLogger("contactplan").getEffectiveLevel(),
        "format": formatter._fmt if formatter is not None else None,
        "datefmt": formatter.datefmt if formatter is not None else None,
        "drake": logging.getLogger("drake").getEffectiveLevel(),
    }


def run_in_child(plan: Callable, problem: object) -> tuple[str, object] | None:
    """Run ``plan(problem)`` (a picklable module-level function and its argument) in a child
    interpreter: ``("plan", its value)``, ``("error", the ContactPlanError it raised)`` or
    ``("bug", the trace of another exception)``; None if the child died."""
    call = pickle.dumps((plan, problem))  # unpickled by the child once it has the caller's sys.path
    payload = pickle.dumps({"path": list(sys.path), "logging": _logging_setup(), "call": call})
    child = subprocess.run(
        [sys.executable, "-m", "contactplan.isolation"], input=payload, stdout=subprocess.PIPE, check=False
    )
    if child.returncode != 0:
        log.warning("the planner's process died (exit code %s), most likely in the conic solver", child.returncode)
        return None
    return pickle.loads(child.stdout)


def plan_in_child(problem: PushingProblem, plan: Callable[[PushingProblem], dict] = plan_document) -> Plan:
    """``plan(problem)`` (by default the planner's), run in a child interpreter (see module
    docstring); ``plan`` must be picklable, i.e. a module-level function.

    Raises:
        InputError, InfeasibleProblemError, SolverError: as the planner does; SolverError
            (status ``"solver_crashed"``) also when the planner's process died every time.
        RuntimeError: the planner failed with an unexpected exception (its trace attached).
    """
    attempts = [problem]
    if problem.config.solver.name == "clarabel":
        attempts.append(replace(problem, config=with_iterative_refinement(problem.config)))
    for attempt in attempts:
        outcome = run_in_child(plan, attempt)
        if outcome is None:
            continue
        kind, value = outcome
        if kind == "plan":
            return Plan(value)
        if kind == "error":
            raise value
        raise RuntimeError(f"the planner failed unexpectedly:\n{value}")
    raise SolverError(
        f"the planner's process was aborted {len(attempts)} time(s): the conic solver crashed "
        f"({problem.config.solver.name}; Clarabel 0.11 in Drake panics on rare problems). "
        "Try another start, --solver scs, or a licensed --solver mosek.",
        solver=problem.config.solver.name,
        status="solver_crashed",
    )


def _child_main() -> None:
    """The child's side: read the pickled call from stdin, write the pickled outcome to stdout.

    Anything else written to stdout while planning (a solver's banner from C++, a print) is
    sent to stderr instead, so that it cannot corrupt the outcome."""
    request = pickle.loads(sys.stdin.buffer.read())
    result = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    sys.stdout.flush()
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    sys.path[:] = request["path"]
    setup = request["logging"]
    if setup["configured"]:
        logging.basicConfig(level=setup["level"], format=setup["format"], datefmt=setup["datefmt"])
    logging.getLogger("contactplan").setLevel(setup["level"])
    import pydrake.common  # noqa: F401  (configures the "drake" logger on import; set its level after)

    logging.getLogger("drake").setLevel(setup["drake"])
    try:
        plan, problem = pickle.loads(request["call"])
        outcome = ("plan", plan(problem))
    except ContactPlanError as exc:
        outcome = ("error", exc)
    except Exception:  # a bug: its trace goes to the parent, which raises it
        outcome = ("bug", traceback.format_exc())
    with result:
        result.write(pickle.dumps(outcome))


if __name__ == "__main__":
    _child_main()
