"""The ``contactplan implicit`` subcommand.

    contactplan implicit --task push|flipup|flipup-in-place|two-finger|push-1d
                         [--config TASK.json] [--horizon N] [--relaxation shor|eq|rlt]
                         [--dense] [--rounding nlp|pattern] [--no-tightening]
                         [--reference STARTS] [--no-media] --out DIR

writes ``DIR/plan.json`` (checked by the independent checker before it is written),
``DIR/plan.png`` (forces and contact-mode schedule), ``DIR/plan.gif`` and ``DIR/plan.mp4``
(every file atomically; the folder is checked before planning; the log goes to
``DIR/contactplan.log``), and prints a one-line JSON summary. ``--reference STARTS`` also runs the
random-start search of :mod:`contactplan.implicit.reference` and records its best cost as
``stats.reference_cost`` in ``plan.json`` (and ``reference_cost`` in the summary). Exit codes: 0 success, 1 planning
failed (solver failure, or a rounded plan rejected by the checker), 2 bad input or an
infeasible task (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from contactplan import logs, outputs
from contactplan.cli.output import media_written, open_output, percent
from contactplan.errors import InfeasibleProblemError, InputError, SolverError

log = logging.getLogger(__name__)

TASK_CHOICES = ("push", "flipup", "flipup-in-place", "two-finger", "push-1d", "push-link")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``implicit`` subcommand on an argparse ``subparsers`` object."""
    parser = subparsers.add_parser(
        "implicit",
        help="mode-free planning: complementarity contact in one QCQP, one SDP relaxation",
        description="Plan a box/finger task with contact modes written as complementarity constraints.",
    )
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--task", choices=TASK_CHOICES, help="a shipped task")
    what.add_argument("--config", type=Path, help="a task description in JSON (see contactplan.implicit.system)")
    parser.add_argument("--horizon", type=int, default=None, help="number of knot points N (default: the task's)")
    parser.add_argument("--relaxation", choices=("shor", "eq", "rlt"), default="rlt",
                        help="shor, + equality products (eq), + RLT products (rlt, default)")
    parser.add_argument("--dense", action="store_true", help="one dense PSD block instead of band sparsity")
    parser.add_argument("--rounding", choices=("nlp", "pattern"), default="nlp",
                        help="local NLP from the relaxation (default) or fixed complementarity pattern")
    parser.add_argument("--no-tightening", action="store_true",
                        help="relax the plain transcription (no heading arcs, no linearized rotations)")
    parser.add_argument("--reference", type=int, default=0, metavar="STARTS",
                        help="also run STARTS local solves from random starts; plan.json gains stats.reference_cost")
    parser.add_argument("--no-media", action="store_true", help="skip the PNG and the animation")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    return parser


def _load_task(args):
    from contactplan.implicit.task_io import task_from_dict
    from contactplan.implicit.tasks import make_task

    if args.task is not None:
        return make_task(args.task, args.horizon)
    try:
        data = json.loads(args.config.read_text())
    except OSError as exc:
        raise InputError(f"cannot read task file {str(args.config)!r}: {exc.strerror}.") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"task file {str(args.config)!r} is not valid JSON: {exc.msg} at line {exc.lineno}.") from None
    task = task_from_dict(data)
    return task if args.horizon is None else task.with_horizon(args.horizon)


def _plan(args) -> int:
    from contactplan.implicit.checker import check_plan
    from contactplan.implicit.plan_io import plan_to_dict
    from contactplan.implicit.planner import PlannerOptions, plan
    from contactplan.implicit.reference import reference_search
    from contactplan.implicit.transcription import Tightening
    from contactplan.relax import RelaxationOptions

    if args.horizon is not None and args.horizon < 2:
        raise InputError(f"--horizon must be an integer ≥ 2; got {args.horizon}.")
    if args.reference < 0:
        raise InputError(f"--reference must be a number of starts ≥ 0; got {args.reference}.")
    task = _load_task(args)
    out = open_output(args.out, args, ("plan.json",) if args.no_media else ("plan.json", "plan.png", "plan.gif", "plan.mp4"))
    logs.stage(log, "planning the %r task; log: %s", task.name, logs.current_log_file())
    options = PlannerOptions(
        relaxation=RelaxationOptions(variant=args.relaxation, sparsity="dense" if args.dense else "band"),
        rounding=args.rounding,
        tightening=Tightening(False, False) if args.no_tightening else Tightening(),
    )
    result = plan(task, options)
    reference = reference_search(task, starts=args.reference) if args.reference else None
    document = plan_to_dict(result, reference)
    violations = check_plan(document)
    if violations:
        worst = max(violations, key=lambda v: v.value)
        raise SolverError(
            f"the rounded plan fails {len(violations)} check(s), worst [{worst.check}] at step {worst.step}: "
            f"{worst.message}; nothing was written"
        )
    path = outputs.write_json(out / "plan.json", document)
    logs.stage(log, "plan: cost %.4g, lower bound %.4g, gap %s -> %s", result.cost, result.lower_bound,
               percent(result.gap), path)
    if not args.no_media:
        from contactplan.viz.implicit import write_media

        media_written(log, lambda: write_media(document, out, progress=logs.show_progress()))
    summary = {
        "plan": str(path), "task": task.name, "lower_bound": result.lower_bound, "cost": result.cost,
        "gap": result.gap, "max_eigenvalue_ratio": result.tightness.max_eigenvalue_ratio,
        "violations": dict(result.tightness.violations), "times": dict(result.times),
    }
    if reference is not None:
        summary["reference_cost"] = reference.best_cost
    sys.stdout.write(json.dumps(summary) + "\n")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the ``implicit`` subcommand; returns the exit code (see the module docstring)."""
    try:
        return _plan(args)
    except InputError as exc:
        sys.stderr.write(f"contactplan implicit: error: {exc}\n")
        return 2
    except InfeasibleProblemError as exc:
        sys.stderr.write(f"contactplan implicit: infeasible: {exc}; the task has no plan "
                         "(check targets, horizon and step limits)\n")
        return 2
    except SolverError as exc:
        sys.stderr.write(f"contactplan implicit: planning failed: {exc}\n")
        return 1
