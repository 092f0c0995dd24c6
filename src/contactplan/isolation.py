"""The planner in a child process: a solver that aborts its process becomes an error, and a
run that is stopped stops its children.

Drake 1.58 bundles Clarabel 0.11.1, which on rare problems panics inside its PSD cone
("Eigval error", psdtrianglecone.rs) and aborts the whole process: no Python exception is
raised, the program just dies. :func:`run_in_child` runs a function in a child interpreter
(``python -m contactplan.isolation``) instead, and a child that dies is a
:class:`ChildDied` (:func:`run_planner`: a :class:`~contactplan.errors.SolverError` naming
the signal and the solver's last words). It is not run again: the planner's defaults keep
Clarabel's iterative refinement on (without it Clarabel 0.11 panics on some CPUs), so the
same problem with the same settings would die the same way, and a child killed from
outside (out of memory, a user's ``kill``) must not silently start the plan over.

Protocol: the request (the caller's ``sys.path``, its log level and the pickled call) on
the child's stdin; the outcome (value or exception, and the child's peak memory) pickled
on its stdout; the child's log records pickled, length-prefixed, on a pipe whose
descriptor it inherits, and handled by the caller's loggers (its console filter and log
file); whatever else the child writes to its stderr or stdout (a solver's banner, a
panic message) goes line by line to the caller's ``contactplan.child_output`` logger.

Processes: each child runs in its own process group, so a Ctrl-C at the terminal reaches
only the caller, which ends its children itself. While it runs a child is registered;
:func:`stop_children` kills every registered child's process group and refuses new ones
(the command line's signal handler calls it). A child whose caller is gone ends itself:
on Linux by ``PR_SET_PDEATHSIG``, elsewhere within 0.5 s by watching its parent's id, so
none is left running under PID 1 even when the caller is killed with SIGKILL.

A fresh interpreter rather than a fork: Drake's ``SolveInParallel`` runs on OpenMP
(libgomp), which is not fork-safe (a child forked from a process that has already solved
in parallel hangs in its first parallel solve), and rather than ``multiprocessing``'s
spawn, which would re-import the caller's main script.
"""

from __future__ import annotations

import logging
import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable

from contactplan.errors import ContactPlanError, SolverError

log = logging.getLogger(__name__)
_child_output = logging.getLogger("contactplan.child_output")

_HEADER = struct.Struct(">I")
_PARENT_POLL_S = 0.5
_live: dict[int, subprocess.Popen] = {}
_lock = threading.RLock()  # re-entrant: stop_children may run in a signal handler of a holder
_stopping = False


@dataclass(frozen=True)
class ChildRun:
    """What a child returned.

    Attributes:
        value: the function's return value.
        peak_memory_mb: the child's peak resident memory (MB).
        wall_time_s: from starting the child to its outcome (s).
    """

    value: Any
    peak_memory_mb: float
    wall_time_s: float


class ChildDied(RuntimeError):
    """The child ended without an outcome; ``returncode`` as :class:`subprocess.Popen` gives
    it (negative: killed by that signal), ``last_output`` its last line on stderr."""

    def __init__(self, returncode: int, last_output: str) -> None:
        self.returncode = returncode
        self.last_output = last_output
        super().__init__(f"the child process {describe_exit(returncode)}" + (f": {last_output}" if last_output else ""))


class ChildBug(RuntimeError):
    """The child's function raised an unexpected exception; ``trace`` is its traceback.
    The message is the exception's last line (``KeyError: 'x'``)."""

    def __init__(self, trace: str) -> None:
        self.trace = trace
        lines = [line for line in trace.strip().splitlines() if line.strip()]
        super().__init__(f"the planner failed unexpectedly: {lines[-1] if lines else 'unknown error'}")


class Stopped(BaseException):
    """The run is being stopped (:func:`stop_children` was called): no new child starts."""


def describe_exit(returncode: int) -> str:
    """``"was killed by SIGKILL"``, ``"exited with code 3"``."""
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        return f"was killed by {name}"
    return f"exited with code {returncode}"


def stop_children() -> None:
    """Kill every running child (its whole process group) and refuse to start new ones.
    Safe to call from a signal handler."""
    global _stopping
    with _lock:
        _stopping = True
        children = list(_live.values())
    for child in children:
        try:
            os.killpg(child.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def allow_children() -> None:
    """Undo :func:`stop_children` (for a caller that goes on after a stop, e.g. tests)."""
    global _stopping
    with _lock:
        _stopping = False


def running_children() -> list[int]:
    """The process ids of the children running now."""
    with _lock:
        return list(_live)


def _forward_records(fd: int, label: str, stages: bool) -> None:
    """Hand every record the child sends on ``fd`` to this process's loggers, until EOF."""
    with os.fdopen(fd, "rb") as pipe:
        while header := pipe.read(_HEADER.size):
            if len(header) < _HEADER.size:
                return
            data = pipe.read(_HEADER.unpack(header)[0])
            try:
                record = logging.makeLogRecord(pickle.loads(data))
            except Exception:  # noqa: BLE001 -- a truncated record from a killed child
                return
            if label:
                record.msg = f"{label}: {record.msg}"
            if not stages:
                record.stage = False
            logging.getLogger(record.name).handle(record)


def _start(fn: Callable, args: tuple, label: str, stages: bool) -> tuple[subprocess.Popen, bytes, threading.Thread]:
    read_fd, write_fd = os.pipe()
    request = pickle.dumps(
        {
            "path": list(sys.path),
            "level": logging.getLogger("contactplan").getEffectiveLevel(),
            "drake_level": logging.getLogger("drake").getEffectiveLevel(),
            "log_fd": write_fd,
            "parent": os.getpid(),
            "call": pickle.dumps((fn, args)),  # unpickled once the child has the caller's sys.path
        }
    )
    try:
        with _lock:
            if _stopping:
                raise Stopped()
            child = subprocess.Popen(
                [sys.executable, "-m", "contactplan.isolation"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                pass_fds=(write_fd,), process_group=0,
            )
            _live[child.pid] = child
    except BaseException:
        os.close(read_fd)
        raise
    finally:
        os.close(write_fd)
    reader = threading.Thread(target=_forward_records, args=(read_fd, label, stages), daemon=True)
    reader.start()
    log.debug("%schild process %d started", f"{label}: " if label else "", child.pid)
    return child, request, reader


def run_in_child(fn: Callable, *args, label: str = "", stages: bool = True) -> ChildRun:
    """``fn(*args)`` in a child interpreter (see the module docstring); ``fn`` and ``args``
    must be picklable (``fn`` a module-level function or a ``functools.partial`` of one).

    Args:
        label: prefixed to the child's log messages (e.g. the batch's instance).
        stages: False: the child's stage lines are ordinary INFO records here.

    Raises:
        ContactPlanError: as ``fn`` raised it in the child (with its type and attributes).
        ChildBug: ``fn`` raised another exception (its trace in ``.trace``).
        ChildDied: the child ended without an outcome (a crash, a signal).
        Stopped: :func:`stop_children` was called before or while it ran.
    """
    started = time.perf_counter()
    child, request, reader = _start(fn, args, label, stages)
    try:
        out, err = child.communicate(request)
    except BaseException:
        try:
            os.killpg(child.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        child.wait()
        raise
    finally:
        with _lock:
            _live.pop(child.pid, None)
            stopping = _stopping
        reader.join(timeout=5.0)
    lines = [line for line in err.decode(errors="replace").splitlines() if line.strip()]
    for line in lines:
        _child_output.info("%s%s", f"{label}: " if label else "", line)
    if stopping and child.returncode != 0:
        raise Stopped()
    if child.returncode != 0 or not out:
        raise ChildDied(child.returncode, lines[-1].strip() if lines else "")
    outcome = pickle.loads(out)
    if outcome["kind"] == "error":
        raise outcome["value"]
    if outcome["kind"] == "bug":
        log.debug("the child's traceback:\n%s", outcome["value"])
        raise ChildBug(outcome["value"])
    return ChildRun(outcome["value"], outcome["peak_kb"] / 1024.0, time.perf_counter() - started)


def with_iterative_refinement(config):
    """``config`` (a :class:`~contactplan.pushing.config.PushingConfig`) with Clarabel's
    iterative refinement switched on explicitly (it is on in the defaults already)."""
    from dataclasses import replace

    return replace(config, solver=config.solver.with_option("iterative_refinement_enable", 1))


def plan_document(problem) -> dict:
    """The plan document of ``PushingPlanner().plan(problem)``."""
    from contactplan.pushing.planner import PushingPlanner

    return PushingPlanner().plan(problem).document


def run_planner(problem, plan: Callable = plan_document, *args, label: str = "", stages: bool = True) -> ChildRun:
    """``plan(problem, *args)`` (by default the planner's document) in a child interpreter.

    Raises:
        InputError, InfeasibleProblemError, SolverError: as the planner does; SolverError
            (status ``"solver_crashed"``, or ``"killed"`` for SIGKILL/SIGTERM from outside)
            also when the planner's process died.
        ChildBug: the planner failed with an unexpected exception.
    """
    try:
        return run_in_child(plan, problem, *args, label=label, stages=stages)
    except ChildDied as died:
        solver = problem.config.solver.name
        killed = died.returncode in (-signal.SIGKILL, -signal.SIGTERM)
        reason = (
            "(out of memory, or killed from outside)" if killed
            else f", most likely in the conic solver ({solver}; Clarabel 0.11 in Drake panics on rare problems)"
        )
        advice = "" if killed else " Try another start, --solver scs, or a licensed --solver mosek."
        last = f"; its last output: {died.last_output}" if died.last_output else ""
        raise SolverError(
            f"the planner's process {describe_exit(died.returncode)}{' ' if killed else ''}{reason}{last}.{advice}",
            solver=solver,
            status="killed" if killed else "solver_crashed",
        ) from None


def plan_in_child(problem, plan: Callable = plan_document):
    """The :class:`~contactplan.pushing.plan.Plan` of :func:`run_planner`."""
    from contactplan.pushing.plan import Plan

    return Plan(run_planner(problem, plan).value)


# ----------------------------------------------------------------------------- child side


class _PipeHandler(logging.Handler):
    """Sends every record, pickled and length-prefixed, to the parent; Drake's only from
    ``drake_level`` (pydrake resets its logger's level when it is imported)."""

    def __init__(self, fd: int, drake_level: int) -> None:
        super().__init__()
        self.pipe = os.fdopen(fd, "wb")
        self.drake_level = drake_level

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno < self.drake_level and (record.name == "drake" or record.name.startswith("drake.")):
            return
        try:
            state = dict(record.__dict__)
            state["msg"] = record.getMessage()
            state["args"] = None
            if record.exc_info:
                state["exc_text"] = logging.Formatter().formatException(record.exc_info)
                state["exc_info"] = None
            data = pickle.dumps(state)
            self.pipe.write(_HEADER.pack(len(data)) + data)
            self.pipe.flush()
        except Exception:  # noqa: BLE001 -- the parent has gone; nothing to log to
            pass


def _end_with_parent(parent: int) -> None:
    """Die with the parent: PR_SET_PDEATHSIG on Linux, a watching thread everywhere."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:
        os._exit(129)

    def watch() -> None:
        while True:
            time.sleep(_PARENT_POLL_S)
            if os.getppid() != parent:
                os._exit(129)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def _child_main() -> None:
    """The child's side: read the pickled call from stdin, write the pickled outcome to stdout.

    Anything else written to stdout while running (a solver's banner from C++, a print) is
    sent to stderr instead, so that it cannot corrupt the outcome."""
    request = pickle.loads(sys.stdin.buffer.read())
    _end_with_parent(request["parent"])
    result = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    sys.stdout.flush()
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    sys.path[:] = request["path"]
    root = logging.getLogger()
    root.handlers[:] = [_PipeHandler(request["log_fd"], request["drake_level"])]
    root.setLevel(min(request["level"], logging.WARNING))
    logging.getLogger("contactplan").setLevel(request["level"])
    logging.getLogger("drake").setLevel(request["drake_level"])
    logging.captureWarnings(True)
    try:
        fn, args = pickle.loads(request["call"])
        outcome = {"kind": "value", "value": fn(*args)}
    except ContactPlanError as exc:
        outcome = {"kind": "error", "value": exc}
    except Exception:  # a bug: its trace goes to the parent, which raises it
        outcome = {"kind": "bug", "value": traceback.format_exc()}
    import resource

    outcome["peak_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with result:
        result.write(pickle.dumps(outcome))


if __name__ == "__main__":
    _child_main()
