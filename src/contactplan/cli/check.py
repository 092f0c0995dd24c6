"""``contactplan check``: verify plan files with the independent checkers.

Each file is read as JSON and dispatched on its ``"format"`` (a pushing or a mode-free plan);
anything else -- not JSON, a JSON list, an object without a known format -- is not a plan
file: one line naming the file and what it is, exit code 2. Exit code 1 when a plan has
violations, 0 when every plan passes.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from contactplan.errors import InputError

PUSHING_FORMAT = "contactplan.pushing.plan/1"
IMPLICIT_FORMAT = "contactplan.implicit.plan/1"


def add_parser(sub) -> None:
    p = sub.add_parser("check", help="independently check plan files; exit 1 on a violation, 2 on a file that is not a plan")
    p.add_argument("plans", type=Path, nargs="+", metavar="PLAN")


def _what(data: object) -> str:
    if isinstance(data, dict):
        return f"a JSON object with format {data['format']!r}" if "format" in data else "a JSON object without a \"format\""
    return f"a JSON {type(data).__name__.replace('dict', 'object').replace('str', 'string')}"


def load_plan(path: Path) -> dict:
    """The plan document in ``path``, of one of the two plan formats.

    Raises:
        InputError: the file cannot be read, is not JSON or is not a plan file (one line).
    """
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read plan file {str(path)!r}: {getattr(exc, 'strerror', None) or exc}.") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{str(path)!r} is not a plan file: not JSON ({exc.msg} at line {exc.lineno}).") from None
    if not isinstance(data, dict) or data.get("format") not in (PUSHING_FORMAT, IMPLICIT_FORMAT):
        raise InputError(
            f"{str(path)!r} is not a plan file: {_what(data)}, expected an object with "
            f"\"format\": {PUSHING_FORMAT!r} or {IMPLICIT_FORMAT!r}."
        )
    return data


def violations_of(document: dict) -> list:
    """The checker's violations of a plan document (either format)."""
    if document["format"] == IMPLICIT_FORMAT:
        from contactplan.implicit.checker import check_plan
    else:
        from contactplan.pushing.checker import check_plan
    return check_plan(document)


def describe(violation) -> str:
    where = getattr(violation, "knot", getattr(violation, "step", None))
    return f"[{violation.check}] at {where}: {violation.message}"


def run(args) -> int:
    worst = 0
    for path in args.plans:
        try:
            document = load_plan(path)
        except InputError as exc:
            print(f"contactplan check: error: {exc}", file=sys.stderr)
            worst = 2
            continue
        try:
            violations = [describe(v) for v in violations_of(document)]
        except (KeyError, TypeError, ValueError, IndexError) as exc:  # the checker could not read a field
            violations = [f"[format] at None: malformed plan: {type(exc).__name__}: {exc}"]
        for v in violations:
            print(f"VIOLATION {v}")
        print(f"{path}: {'OK' if not violations else f'{len(violations)} violation(s)'}")
        if violations:
            worst = max(worst, 1)
    return worst
