"""The ``contactplan`` command line: ``push``, ``implicit``, ``check``, ``simulate``, ``generate``,
``dataset``, ``doctor``.

Exit codes (:data:`EXIT_CODES`): 0 success; 1 the planner or the simulator failed (a solver
failure, a crashed solver process, an internal error; for ``check``: a plan with
violations); 2 the input is wrong (a bad option, value or file, an output folder that
cannot be written, a problem proven to have no plan, a plan that fails the checker given to
``simulate``); 130 stopped by SIGINT (Ctrl-C), 143 by SIGTERM. Every error is one line on
stderr; ``-v`` adds the traceback of an internal error. A signal stops the child processes
(:func:`contactplan.isolation.stop_children`) and leaves no partial output files.

Verbosity: ``-q`` warnings only, default stage lines and progress bars, ``-v`` every INFO
record, ``-vv`` debug (see :mod:`contactplan.logs`); each run that writes an output folder
appends its full log to ``contactplan.log`` there.
"""

from __future__ import annotations

import argparse
import logging
import re
import signal
import sys
import threading
from contextlib import contextmanager

from contactplan import isolation, logs
from contactplan.cli import check, dataset, doctor, generate, implicit, push, simulate
from contactplan.errors import ContactPlanError, InfeasibleProblemError, InputError

log = logging.getLogger("contactplan.cli")

COMMANDS = {
    "push": push, "check": check, "simulate": simulate, "implicit": implicit, "generate": generate, "dataset": dataset,
    "doctor": doctor,
}
"""Subcommand name -> module with ``add_parser(subparsers)`` and ``run(args) -> exit code``."""

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_SIGINT, EXIT_SIGTERM = 0, 1, 2, 130, 143
EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_FAILED: "the planner or simulator failed (or check found violations)",
    EXIT_INPUT: "bad input",
    EXIT_SIGINT: "stopped by SIGINT (Ctrl-C)",
    EXIT_SIGTERM: "stopped by SIGTERM",
}

_VALUE_OPTIONS = ("--start", "--goal", "--pusher-start", "--pusher-goal", "--start-offset")


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM (as SIGINT raises KeyboardInterrupt)."""


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line (an InputError), not usage + message."""

    def error(self, message: str):
        raise InputError(f"{message} (see: {self.prog} --help)")


def _join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--start -0.1,0,1`` work: argparse would read the value as an option."""
    out, k = [], 0
    while k < len(argv):
        if argv[k] in _VALUE_OPTIONS and k + 1 < len(argv) and re.match(r"^-[\d.]", argv[k + 1]):
            out.append(f"{argv[k]}={argv[k + 1]}")
            k += 2
        else:
            out.append(argv[k])
            k += 1
    return out


def _add_verbosity(parser: argparse.ArgumentParser, default) -> None:
    parser.add_argument("-v", "--verbose", action="count", default=default,
                        help="more output: -v every log line and tracebacks, -vv debug")
    parser.add_argument("-q", "--quiet", action="store_true", default=default,
                        help="warnings and errors only, no progress bars")


def build_parser() -> argparse.ArgumentParser:
    from contactplan import __version__

    parser = _Parser(prog="contactplan", description="Global planning through contact with convex optimization.")
    parser.add_argument("--version", action="version", version=f"contactplan {__version__}")
    _add_verbosity(parser, None)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, command in COMMANDS.items():
        command.add_parser(sub)
        _add_verbosity(sub.choices[name], argparse.SUPPRESS)  # -v / -q after the subcommand too
    return parser


def verbosity(args: argparse.Namespace) -> int:
    """The logs verbosity level of parsed arguments."""
    if args.quiet:
        return logs.QUIET
    return min(logs.DEBUG, args.verbose or 0)


@contextmanager
def _signals_stop_children():
    """SIGINT and SIGTERM kill the child processes and raise KeyboardInterrupt / Terminated
    in the main thread; later signals are ignored while it unwinds."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        for name in (signal.SIGINT, signal.SIGTERM):
            signal.signal(name, signal.SIG_IGN)
        isolation.stop_children()
        raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated()

    previous = {name: signal.signal(name, handler) for name in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for name, old in previous.items():
            signal.signal(name, old)
        isolation.allow_children()


def _fail(prefix: str, message: str, code: int, detail: BaseException | None = None, trace: str = "") -> int:
    """Print the one error line (plus, with -v, the traceback) and log it to the log file."""
    from tqdm import tqdm

    line = f"{prefix}: {message}"
    log_file = logs.current_log_file()
    if code == EXIT_FAILED and detail is not None and logs.verbosity() < logs.VERBOSE:
        line += " (run with -v for the traceback" + (f"; log: {log_file})" if log_file else ")")
    tqdm.write(line, file=sys.stderr)
    if detail is not None and logs.verbosity() >= logs.VERBOSE:
        import traceback

        sys.stderr.write(trace or "".join(traceback.format_exception(detail)))
    if log_file is not None:
        log.error("%s (exit %d)", line, code, exc_info=detail if not trace else None, extra={"console": False})
        if trace:
            log.error("the child's traceback:\n%s", trace, extra={"console": False})
    return code


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (see the module docstring)."""
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    prefix = "contactplan"
    try:
        with _signals_stop_children():
            args = build_parser().parse_args(argv)
            args.argv = argv
            prefix = f"contactplan {args.command}"
            logs.configure(verbosity(args))
            return COMMANDS[args.command].run(args)
    except KeyboardInterrupt:
        return _fail(prefix, "interrupted (SIGINT); child processes stopped, no partial files left", EXIT_SIGINT)
    except Terminated:
        return _fail(prefix, "terminated (SIGTERM); child processes stopped, no partial files left", EXIT_SIGTERM)
    except isolation.Stopped:
        return _fail(prefix, "stopped; child processes stopped", EXIT_SIGTERM)
    except InputError as exc:
        return _fail(prefix, f"error: {exc}", EXIT_INPUT)
    except InfeasibleProblemError as exc:
        return _fail(prefix, f"no plan exists: {exc}", EXIT_INPUT)
    except ContactPlanError as exc:
        return _fail(prefix, f"planning failed: {exc}", EXIT_FAILED)
    except isolation.ChildBug as exc:
        return _fail(prefix, f"internal error: {exc}", EXIT_FAILED, exc, exc.trace)
    except Exception as exc:  # noqa: BLE001 -- a bug: one line, the traceback with -v and in the log
        return _fail(prefix, f"internal error: {type(exc).__name__}: {exc}", EXIT_FAILED, exc)
    finally:
        logs.reset()
