"""Validation helpers shared by the task description modules: each raises an
:class:`~contactplan.errors.InputError` naming the owner, the field and the value."""

from __future__ import annotations

import math
from typing import Any

from contactplan.errors import InputError


def fail(owner: str, name: str, value: Any, requirement: str) -> InputError:
    return InputError(f"{owner}.{name} must be {requirement}; got {value!r}.")


def finite(owner: str, name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise fail(owner, name, value, "a finite number") from None
    if not math.isfinite(number):
        raise fail(owner, name, value, "a finite number")
    return number


def positive(owner: str, name: str, value: Any) -> float:
    number = finite(owner, name, value)
    if number <= 0.0:
        raise fail(owner, name, value, "positive")
    return number


def non_negative(owner: str, name: str, value: Any) -> float:
    number = finite(owner, name, value)
    if number < 0.0:
        raise fail(owner, name, value, "non-negative")
    return number


def vector(owner: str, name: str, value: Any, size: int) -> tuple[float, ...]:
    try:
        items = tuple(value)
    except TypeError:
        raise fail(owner, name, value, f"a sequence of {size} finite numbers") from None
    if len(items) != size:
        raise fail(owner, name, value, f"a sequence of {size} finite numbers")
    return tuple(finite(owner, f"{name}[{i}]", v) for i, v in enumerate(items))


def choice(owner: str, name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise fail(owner, name, value, "one of " + ", ".join(repr(a) for a in allowed))
    return value
