"""``contactplan check``: verify a plan file with the independent checker."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from contactplan.errors import InputError

log = logging.getLogger("contactplan")


def add_parser(sub) -> None:
    p = sub.add_parser("check", help="independently check a plan file; non-zero exit on a violation")
    p.add_argument("plan", type=Path)


def run(args) -> int:
    try:
        fmt = json.loads(args.plan.read_text()).get("format", "")
    except (OSError, json.JSONDecodeError, AttributeError) as exc:
        raise InputError(f"cannot read plan file {str(args.plan)!r}: {exc}") from None
    if fmt == "contactplan.implicit.plan/1":
        from contactplan.implicit.checker import check_plan_file
    else:
        from contactplan.pushing.checker import check_plan_file
    violations = check_plan_file(args.plan)
    for v in violations:
        where = getattr(v, "knot", getattr(v, "step", None))
        print(f"VIOLATION [{v.check}] at {where}: {v.message}")
    print(f"{args.plan}: {'OK' if not violations else f'{len(violations)} violation(s)'}")
    return 0 if not violations else 1
