"""Parsing helpers shared by the subcommands."""

from __future__ import annotations

from contactplan.errors import InputError


def numbers(text: str, size: int, name: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{name} must be {size} comma-separated numbers; got {text!r}.") from None
    if len(values) != size:
        raise InputError(f"{name} must be {size} comma-separated numbers; got {text!r}.")
    return values
