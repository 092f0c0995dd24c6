"""The shipped tasks: configurations of :class:`~contactplan.implicit.system.Task`.

All use a 0.2 m × 0.3 m, 1 kg box standing on a table (centre at y = 0.15 m), table
friction 0.5, except the 1-D problem which uses a 0.2 m cube that only slides along x.

* ``push``: the finger comes from the left, pushes the box 0.3 m to the right and backs
  off again (finger: non-contact → contact → non-contact; corners: stick → slide → stick).
* ``flipup``: the finger tips the box 90° clockwise onto its right side, pivoting about
  the bottom-right corner (which may slide); the top-right corner lands on the table.
* ``flipup-in-place``: the same, but the pivot corner must not slide.
* ``two-finger``: the flip-up with two frictionless fingers: one on the left face tips
  the box, one on the top face brakes the fall once the centre of mass has passed over
  the pivot (without friction a single finger could not do both).
* ``push-1d``: the smallest case, a finger pushing a box along a line (horizon 10).
* ``push-link``: the push done by a one-link finger, a 1.1 m pendulum on a revolute joint
  1.2 m above the table whose tip sweeps a shallow arc 0.1–0.16 m above it: the joint
  angle is the finger's variable (:class:`~contactplan.implicit.link.LinkFinger`). (A
  one-link finger cannot follow the left face through a whole flip-up: for the box of
  these tasks no joint position and length keep the tip circle on the face at every
  heading from 0 to −90° with a margin above 6 mm.)
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable

from contactplan.errors import InputError
from contactplan.implicit.link import LinkFinger
from contactplan.implicit.system import (
    Box,
    BodyTarget,
    Costs,
    Finger,
    FingerContact,
    FingerTarget,
    TableContact,
    Task,
)

TABLE_FRICTION = 0.5
FINGER_FRICTION = 0.8


def _box() -> Box:
    return Box(name="box", width=0.2, height=0.3, mass=1.0, pose=(0.0, 0.15, 0.0))


def _corners(no_slip_pivot: bool, landing: bool) -> tuple[TableContact, ...]:
    contacts = [
        TableContact("box", "bottom_left", TABLE_FRICTION),
        TableContact("box", "bottom_right", TABLE_FRICTION, no_slip=no_slip_pivot),
    ]
    if landing:
        contacts.append(TableContact("box", "top_right", TABLE_FRICTION))
    return tuple(contacts)


def push(horizon: int = 10) -> Task:
    """Push the box 0.3 m to the right; the finger starts and ends away from it."""
    return Task(
        name="push",
        description="finger pushes the box 0.3 m along the table and backs off",
        bodies=(_box(),),
        fingers=(Finger("finger", position=(-0.3, 0.06), max_step=0.2),),
        contacts=(FingerContact("finger", "box", "left", FINGER_FRICTION),) + _corners(False, False),
        body_targets=(BodyTarget("box", x=0.3, y=0.15, theta=0.0),),
        finger_targets=(FingerTarget("finger", x=0.0, y=0.06),),
        horizon=horizon,
        workspace=(-0.5, 0.6, 0.6),
        max_body_step=0.15,
        max_rotation_step=0.3,
        costs=Costs(finger_motion=1.0, body_motion=1.0, force=0.01, slack=0.001),
    )


def _flip(name: str, description: str, horizon: int, in_place: bool, second_finger: bool) -> Task:
    fingers = [Finger("finger", position=(-0.15, 0.25), max_step=0.15)]
    contacts: list = [FingerContact("finger", "box", "left", FINGER_FRICTION)]
    if second_finger:
        # Both fingers frictionless: the left one tips, the top one brakes the fall.
        contacts = [FingerContact("finger", "box", "left", 0.0)]
        fingers.append(Finger("finger2", position=(0.0, 0.35), max_step=0.15))
        contacts.append(FingerContact("finger2", "box", "top", 0.0))
    return Task(
        name=name,
        description=description,
        bodies=(_box(),),
        fingers=tuple(fingers),
        contacts=tuple(contacts) + _corners(in_place, True),
        body_targets=(BodyTarget("box", y=0.1, theta=-0.5 * math.pi),),
        horizon=horizon,
        workspace=(-0.5, 0.6, 0.6),
        max_body_step=0.1,
        max_rotation_step=0.45,
        costs=Costs(finger_motion=1.0, body_motion=1.0, force=0.01, slack=0.001),
    )


def flipup(horizon: int = 10) -> Task:
    """Tip the box 90° onto its side about its bottom-right corner (which may slide)."""
    return _flip("flipup", "finger tips the box 90° onto its side about a corner", horizon, False, False)


def flipup_in_place(horizon: int = 10) -> Task:
    """Tip the box 90° onto its side; the pivot corner must not slide."""
    return _flip("flipup-in-place", "flip-up with a pivot corner that must not slide", horizon, True, False)


def two_finger(horizon: int = 10) -> Task:
    """Flip-up with two point fingers (left face and top face)."""
    return _flip("two-finger", "two fingers tip the box 90° onto its side", horizon, False, True)


def push_link(horizon: int = 10) -> Task:
    """The push with a one-link (pendulum) finger whose tip pushes the left face."""
    base, length = (0.05, 1.2), 1.1
    start = -0.5 * math.pi - math.asin(0.35 / length)  # the tip at x = −0.3 m
    task = push(horizon)
    return replace(
        task,
        name="push-link",
        description="a one-link finger pushes the box 0.3 m along the table and backs off",
        fingers=(LinkFinger("finger", base=base, length=length, angle=start, max_joint_step=0.15 / length),),
        finger_targets=(FingerTarget("finger", x=0.0),),
    )


def push_1d(horizon: int = 10) -> Task:
    """A finger sliding along a line pushes a box 0.3 m (the smallest case).

    The box only slides along x (``slide_x``) on a single table contact at the middle of
    its bottom face; the finger is frictionless and starts 0.1 m left of the box.
    """
    box = Box(name="box", width=0.2, height=0.2, mass=1.0, pose=(0.0, 0.1, 0.0), motion="slide_x")
    return Task(
        name="push-1d",
        description="1-D: a finger pushes a box 0.3 m along a line",
        bodies=(box,),
        fingers=(Finger("finger", position=(-0.2, 0.1), max_step=0.1, motion="slide_x"),),
        contacts=(FingerContact("finger", "box", "left", 0.0), TableContact("box", "bottom", TABLE_FRICTION)),
        body_targets=(BodyTarget("box", x=0.3),),
        horizon=horizon,
        workspace=(-0.5, 0.6, 0.6),
        max_body_step=0.1,
        costs=Costs(finger_motion=1.0, body_motion=1.0, force=0.01, slack=0.01),
    )


TASKS: dict[str, Callable[..., Task]] = {
    "push": push,
    "flipup": flipup,
    "flipup-in-place": flipup_in_place,
    "two-finger": two_finger,
    "push-1d": push_1d,
    "push-link": push_link,
}
"""Shipped tasks by name; each factory takes the horizon (number of knots)."""


def make_task(name: str, horizon: int | None = None) -> Task:
    """The shipped task ``name`` with its default or the given horizon.

    Raises:
        InputError: unknown task name, or a horizon the task cannot be planned in.
    """
    if name not in TASKS:
        raise InputError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}.")
    return TASKS[name]() if horizon is None else TASKS[name](horizon)
