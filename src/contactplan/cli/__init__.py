"""The ``contactplan`` command line: ``push``, ``implicit``, ``check`` and ``simulate``.

Exit codes: 0 success, 1 planning failed (solver failure, infeasible problem, a plan
that fails the checker), 2 bad input (a one-line message naming the problem).
"""

from __future__ import annotations

import argparse
import logging
import re
import sys

from contactplan.cli import check, dataset, generate, implicit, push, simulate
from contactplan.errors import ContactPlanError, InputError

log = logging.getLogger("contactplan")

COMMANDS = {"push": push, "check": check, "simulate": simulate, "implicit": implicit, "generate": generate, "dataset": dataset}
"""Subcommand name -> module with ``add_parser(subparsers)`` and ``run(args) -> exit code``."""

_VALUE_OPTIONS = ("--start", "--goal", "--pusher-start", "--pusher-goal", "--start-offset")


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="contactplan", description="Global planning through contact with convex optimization."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument("-q", "--quiet", action="store_true", help="warnings only")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS.values():
        command.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("drake").setLevel(logging.WARNING)
    try:
        return COMMANDS[args.command].run(args)
    except InputError as exc:
        print(f"contactplan: error: {exc}", file=sys.stderr)
        return 2
    except ContactPlanError as exc:
        print(f"contactplan: planning failed: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
