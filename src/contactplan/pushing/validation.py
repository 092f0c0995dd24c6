"""Validation of option values at the boundary, one message template for all of them.

Each check raises :class:`~contactplan.errors.InputError` naming the owner and the field,
what is allowed and the value received: ``"RoundOptions.num_paths must be an integer ≥ 1;
got 0."``
"""

from __future__ import annotations

import math

from contactplan.errors import InputError


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def positive(owner: str, name: str, value) -> None:
    """``value`` is a finite number > 0."""
    if not (_number(value) and value > 0):
        raise InputError(f"{owner}.{name} must be a positive finite number; got {value!r}.")


def non_negative(owner: str, name: str, value, optional: bool = False) -> None:
    """``value`` is a finite number ≥ 0 (or None, if ``optional``)."""
    if optional and value is None:
        return
    if not (_number(value) and value >= 0):
        what = "None or a non-negative finite number" if optional else "a non-negative finite number"
        raise InputError(f"{owner}.{name} must be {what}; got {value!r}.")


def integer_at_least(owner: str, name: str, value, low: int, optional: bool = False) -> None:
    """``value`` is an integer ≥ ``low`` (or None, if ``optional``)."""
    if optional and value is None:
        return
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= low):
        raise InputError(f"{owner}.{name} must be an integer ≥ {low}; got {value!r}.")


def one_of(owner: str, name: str, value, choices: tuple) -> None:
    """``value`` is one of ``choices``."""
    if value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise InputError(f"{owner}.{name} must be one of {allowed}; got {value!r}.")


def in_open_interval(owner: str, name: str, value, low: float, high: float, label: str) -> None:
    """``low`` < ``value`` < ``high`` (``label`` spells the interval in the message)."""
    if not (_number(value) and low < value < high):
        raise InputError(f"{owner}.{name} must lie in {label}; got {value!r}.")
