"""Validation of the mode-free system description: every bad input names field and value."""

import dataclasses
import json
import math

import pytest

from contactplan.errors import InputError
from contactplan.implicit import (
    BodyTarget,
    Box,
    Finger,
    FingerContact,
    TableContact,
    Task,
    make_task,
    task_from_dict,
    task_to_dict,
)
from contactplan.implicit.tasks import TASKS


def _box(**kw):
    base = dict(name="box", width=0.2, height=0.3, mass=1.0, pose=(0.0, 0.15, 0.0))
    base.update(kw)
    return Box(**base)


def _task(**kw):
    base = dict(
        name="t",
        bodies=(_box(),),
        fingers=(Finger("f", position=(-0.2, 0.1), max_step=0.1),),
        contacts=(FingerContact("f", "box", "left", 0.5), TableContact("box", "bottom_left", 0.5),
                  TableContact("box", "bottom_right", 0.5)),
        horizon=5,
    )
    base.update(kw)
    return Task(**base)


@pytest.mark.parametrize("name", sorted(TASKS))
def test_shipped_tasks_round_trip_through_json(name):
    task = make_task(name)
    again = task_from_dict(json.loads(json.dumps(task_to_dict(task))))
    assert again == task


def test_more_fingers_are_configuration():
    task = make_task("two-finger")
    assert {f.name for f in task.fingers} == {"finger", "finger2"}
    assert {c.name for c in task.contacts} >= {"finger/box:left", "finger2/box:top"}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(width=-0.2), r"Box 'box'\.width must be positive; got -0\.2"),
        (dict(mass=float("nan")), r"Box 'box'\.mass must be a finite number; got nan"),
        (dict(pose=(0.0, 0.15)), r"Box 'box'\.pose must be a sequence of 3 finite numbers"),
        (dict(motion="fly"), r"Box 'box'\.motion must be one of 'planar', 'translate', 'slide_x'; got 'fly'"),
    ],
)
def test_box_validation(kwargs, match):
    with pytest.raises(InputError, match=match):
        _box(**kwargs)


def test_contact_and_finger_field_validation():
    with pytest.raises(InputError, match=r"FingerContact 'f'/'box'\.face must be one of .*got 'front'"):
        FingerContact("f", "box", "front", 0.5)
    with pytest.raises(InputError, match=r"TableContact 'box'\.friction must be non-negative; got -0\.1"):
        TableContact("box", "bottom_left", -0.1)
    with pytest.raises(InputError, match=r"Finger 'f'\.max_step must be positive; got 0"):
        Finger("f", position=(0.0, 0.0), max_step=0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(contacts=(FingerContact("g", "box", "left", 0.5),)), r"contacts\[g/box:left\]\.finger must be one of f; got 'g'"),
        (dict(contacts=(TableContact("crate", "bottom_left", 0.5),)), r"\.body must be one of box; got 'crate'"),
        (dict(contacts=(FingerContact("f", "box", "left", 0.5), FingerContact("f", "box", "top", 0.5))),
         r"the only face of 'box' touched by 'f' \(it already touches face 'left'\)"),
        (dict(contacts=(TableContact("box", (0.0, 0.0), 0.5),)), r"a point on the boundary of 'box'"),
        (dict(fingers=(Finger("f", position=(0.0, 0.1), max_step=0.1),)),
         r"fingers\[f\]\.position must be in front of face 'left' of 'box'"),
        (dict(bodies=(_box(pose=(0.0, 0.1, 0.0)),)), r"every corner on or above the table"),
        (dict(horizon=1), r"Task 't'\.horizon must be an integer ≥ 2; got 1"),
        (dict(fingers=(Finger("box", position=(-0.2, 0.1), max_step=0.1),)), r"named differently from every body"),
    ],
)
def test_inconsistent_task_config(kwargs, match):
    with pytest.raises(InputError, match=match):
        _task(**kwargs)


def test_unreachable_targets_are_rejected_before_solving():
    with pytest.raises(InputError, match=r"body_targets\[box\]\.x must be reachable in 4 steps of at most 0\.1 m"):
        _task(body_targets=(BodyTarget("box", x=0.5),))
    with pytest.raises(InputError, match=r"body_targets\[box\]\.theta must be reachable in 4 steps of at most 0\.4 rad"):
        _task(body_targets=(BodyTarget("box", theta=-math.pi),))
    with pytest.raises(InputError, match=r"a pose above the table \(its lowest corner would be at y = -0\.05 m\)"):
        _task(body_targets=(BodyTarget("box", y=0.1, theta=0.0),))
    with pytest.raises(InputError, match=r"Task 'push'\.body_targets\[box\]\.x must be reachable in 2 steps"):
        dataclasses.replace(make_task("push"), horizon=3, max_body_step=0.1)


def test_task_from_dict_names_unknown_keys_and_types():
    data = task_to_dict(make_task("push-1d"))
    data["costs"]["speed"] = 1.0
    with pytest.raises(InputError, match=r"task\.costs has unknown keys \['speed'\]"):
        task_from_dict(data)
    data = task_to_dict(make_task("push-1d"))
    data["contacts"][0]["type"] = "glue"
    with pytest.raises(InputError, match=r"task\.contacts\[0\] must be an object with \"type\""):
        task_from_dict(data)
    with pytest.raises(InputError, match=r"unknown task 'juggle'; choose one of push, flipup"):
        make_task("juggle")
