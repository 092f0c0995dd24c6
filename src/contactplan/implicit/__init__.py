"""Contact-rich planning without mode enumeration (seed 001).

Every contact's mode (non-contact, sticking, sliding left/right) is written implicitly as
linear complementarity constraints, encoded as linear inequalities and quadratic
equalities; the whole trajectory is one QCQP, relaxed to one SDP by the shared layer
:mod:`contactplan.relax`, whose solution gives a lower bound and a point to round from.

Modules, one job each:

* :mod:`~contactplan.implicit.system` -- bodies, point fingers, contact pairs, costs, tasks
  (dataclasses with validation); :mod:`~contactplan.implicit.link` -- the one-link finger;
  :mod:`~contactplan.implicit.task_io` -- their JSON round trip;
* :mod:`~contactplan.implicit.bounds` -- heading and joint arcs implied by the step limits;
* :mod:`~contactplan.implicit.complementarity` -- contact → linear inequalities +
  quadratic equalities;
* :mod:`~contactplan.implicit.transcription` -- the whole-trajectory QCQP, variables
  grouped per knot for band sparsity;
* :mod:`~contactplan.implicit.tasks` -- push, flipup, flipup-in-place, two-finger, push-1d,
  push-link;
* :mod:`~contactplan.implicit.planner` -- relax, solve, round; :class:`ImplicitResult`;
* :mod:`~contactplan.implicit.reference` -- best of local solves from random starts (splits
  a gap into the bound's and the rounding's part);
* :mod:`~contactplan.implicit.plan_io` / :mod:`~contactplan.implicit.checker` -- plan
  files and their independent checker;
* :mod:`contactplan.cli.implicit` (above this package) -- the ``contactplan implicit`` subcommand.

Example::

    from contactplan.implicit import PlannerOptions, make_task, plan
    result = plan(make_task("push-1d"))
    result.lower_bound, result.cost, result.gap, result.tightness.rank_one
"""

from contactplan.implicit.checker import Violation, check_plan, check_plan_file
from contactplan.implicit.plan_io import plan_to_dict, read_plan, write_plan
from contactplan.implicit.planner import (
    ImplicitResult,
    PlannerOptions,
    RelaxedSolution,
    Tightness,
    plan,
    round_solution,
    solve_relaxation,
)
from contactplan.implicit.system import (
    BodyTarget,
    Box,
    Costs,
    Finger,
    FingerContact,
    FingerTarget,
    TableContact,
    Task,
)
from contactplan.implicit.link import LinkFinger
from contactplan.implicit.task_io import task_from_dict, task_to_dict
from contactplan.implicit.tasks import TASKS, make_task

__all__ = [
    "TASKS",
    "BodyTarget",
    "Box",
    "Costs",
    "Finger",
    "FingerContact",
    "FingerTarget",
    "ImplicitResult",
    "LinkFinger",
    "PlannerOptions",
    "RelaxedSolution",
    "TableContact",
    "Task",
    "Tightness",
    "Violation",
    "check_plan",
    "check_plan_file",
    "make_task",
    "plan",
    "plan_to_dict",
    "read_plan",
    "round_solution",
    "solve_relaxation",
    "task_from_dict",
    "task_to_dict",
    "write_plan",
]
