"""JSON round trip of a :class:`~contactplan.implicit.system.Task` (``--config TASK.json``).

Contacts carry ``"type": "finger" | "table"``; fingers are point fingers unless they carry
``"type": "link"`` (a :class:`~contactplan.implicit.link.LinkFinger`).
"""

from __future__ import annotations

from dataclasses import asdict, fields
from typing import Any, Mapping

from contactplan.errors import InputError
from contactplan.implicit.link import LinkFinger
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


def task_to_dict(task: Task) -> dict[str, Any]:
    """A JSON-ready description of ``task`` (inverse of :func:`task_from_dict`)."""
    data = asdict(task)
    data["fingers"] = [{"type": "link", **asdict(f)} if isinstance(f, LinkFinger) else asdict(f) for f in task.fingers]
    data["contacts"] = [
        {"type": "finger", **asdict(c)} if isinstance(c, FingerContact) else {"type": "table", **asdict(c)}
        for c in task.contacts
    ]
    return data


def task_from_dict(data: Mapping[str, Any]) -> Task:
    """Build and validate a :class:`Task` from a (JSON) mapping.

    Raises:
        InputError: unknown or missing keys, or any invalid value.
    """
    if not isinstance(data, Mapping):
        raise InputError(f"a task description must be a JSON object; got {type(data).__name__}.")

    def build(cls, item: Any, where: str):
        if not isinstance(item, Mapping):
            raise InputError(f"{where} must be a JSON object; got {item!r}.")
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(item) - allowed)
        if unknown:
            raise InputError(f"{where} has unknown keys {unknown}; allowed: {sorted(allowed)}.")
        try:
            return cls(**item)
        except TypeError as exc:
            raise InputError(f"{where}: {exc}.") from None

    items = dict(data)
    for key, cls in (("bodies", Box), ("body_targets", BodyTarget), ("finger_targets", FingerTarget)):
        items[key] = tuple(build(cls, entry, f"task.{key}[{i}]") for i, entry in enumerate(items.get(key, ())))
    fingers = []
    for i, entry in enumerate(items.get("fingers", ())):
        kind = entry.get("type", "point") if isinstance(entry, Mapping) else None
        if kind not in ("point", "link"):
            raise InputError(f"task.fingers[{i}] must be an object with an optional \"type\": \"point\" or \"link\"; "
                             f"got {entry!r}.")
        fields_only = {k: v for k, v in entry.items() if k != "type"}
        for name in ("base", "joint_range", "position", "heading_range"):
            if isinstance(fields_only.get(name), list):
                fields_only[name] = tuple(fields_only[name])
        fingers.append(build(LinkFinger if kind == "link" else Finger, fields_only, f"task.fingers[{i}]"))
    items["fingers"] = tuple(fingers)
    contacts = []
    for i, entry in enumerate(items.get("contacts", ())):
        if not isinstance(entry, Mapping) or entry.get("type") not in ("finger", "table"):
            raise InputError(f"task.contacts[{i}] must be an object with \"type\": \"finger\" or \"table\"; got {entry!r}.")
        body = {k: v for k, v in entry.items() if k != "type"}
        if entry["type"] == "table" and isinstance(body.get("point"), list):
            body["point"] = tuple(body["point"])
        contacts.append(build(FingerContact if entry["type"] == "finger" else TableContact, body, f"task.contacts[{i}]"))
    items["contacts"] = tuple(contacts)
    if "costs" in items:
        items["costs"] = build(Costs, items["costs"], "task.costs")
    return build(Task, items, "task")
