"""The pushing instance file: many planning queries and the sliders they name.

Instance file (``benchmarks/instances/pushing_public.json`` is one)::

    {"sliders": {"box": [[x, y], ...], "tee": [[x, y], ...] | {"parts": [...]}, ...},
     "instances": [{"slider": "box", "start": [x, y, θ], "goal": [x, y, θ],
                    "pusher_start": [x, y], "pusher_goal": [x, y]}, ...]}

A slider name that is one of the shipped sliders uses the shipped geometry (the T is
a union of two convex parts; its outline in the file is only informative).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from contactplan.errors import InputError
from contactplan.pushing.geometry import STANDARD_SLIDERS, Slider, slider_from_json, standard_slider


@dataclass(frozen=True)
class Instance:
    """One planning query of an instance file."""

    index: int
    slider_name: str
    start: list[float]
    goal: list[float]
    pusher_start: list[float]
    pusher_goal: list[float]


def load_instances(path: str | Path) -> tuple[dict[str, object], list[Instance]]:
    """Read an instance file; returns ({slider name: slider description}, instances)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read instance file {str(path)!r}: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("instances"), list):
        raise InputError(f"instance file {str(path)!r} needs a list under 'instances'.")
    sliders = data.get("sliders", {})
    instances = []
    for k, raw in enumerate(data["instances"]):
        try:
            instances.append(
                Instance(
                    k,
                    str(raw["slider"]),
                    list(raw["start"]),
                    list(raw.get("goal", [0.0, 0.0, 0.0])),
                    list(raw.get("pusher_start", [-0.3, 0.0])),
                    list(raw.get("pusher_goal", raw.get("pusher_start", [-0.3, 0.0]))),
                )
            )
        except (KeyError, TypeError) as exc:
            raise InputError(f"instance {k} of {str(path)!r} is malformed: missing {exc}") from None
    return sliders, instances


def resolve_slider(name: str, description: object | None) -> Slider:
    """The shipped slider ``name``, or one built from the file's description."""
    if name in STANDARD_SLIDERS:
        return standard_slider(name)
    if description is None:
        raise InputError(f"unknown slider {name!r}: not shipped and not described in the instance file.")
    if isinstance(description, dict):
        return slider_from_json(description, name)
    return Slider.convex(name, description)


def select_instances(instances: list[Instance], sliders: list[str] | None = None, limit: int | None = None) -> list[Instance]:
    """The instances of the named sliders (all if None), at most ``limit`` per slider, in file order."""
    kept, counts = [], {}
    for inst in instances:
        if sliders and inst.slider_name not in sliders:
            continue
        counts[inst.slider_name] = counts.get(inst.slider_name, 0) + 1
        if limit is None or counts[inst.slider_name] <= limit:
            kept.append(inst)
    return kept
