"""``plan.json`` of the mode-free planner, format ``"contactplan.implicit.plan/1"``.

SI units (m, rad, N, s); the cost, lower bound and tightness metrics are non-dimensional
(lengths / L, forces / m·g, one time step as the unit of time)::

    {
      "format": "contactplan.implicit.plan/1",
      "task": {...},                 # the full task description (task_to_dict)
      "relaxation": {"variant": "rlt", "sparsity": "band"},
      "rounding": "nlp",
      "lower_bound": 0.89, "cost": 0.89, "gap": 1e-5,
      "tightness": {"eigenvalue_ratios": [...], "max_eigenvalue_ratio": ..., "rank_one": true,
                    "violations": {"complementarity": ..., "so2": ..., ...}},
      "times": {"build": ..., "relax": ..., "sdp": ..., "round": ..., "total": ...},
      "statuses": {...}, "problem_size": {...},
      "stats": {"reference_cost": 0.89, "reference_starts": 20, "reference_feasible": 20},
                                     # only when the random-start reference was run
      "steps": [
        {"k": 0, "t": 0.0,
         "bodies": {"box": {"x": ..., "y": ..., "theta": ...}},
         "fingers": {"finger": [x, y]},
         "contacts": {"finger/box:left": {"lambda_n": ..., "lambda_t": ..., "lambda_f": [+, -],
                                          "gamma": ..., "phi": ..., "v_rel": ..., "point": [x, y],
                                          "mode": "sticking"}}},
        ...
      ]
    }

``lambda_t`` = λ_f⁺ − λ_f⁻ is the friction force along the contact tangent (table: +x;
finger contact: the face tangent t_B = (n_y, −n_x) turned into W), ``v_rel`` the velocity
of the box point relative to the other side along that tangent (backward difference).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from contactplan.errors import InputError
from contactplan.implicit.planner import ImplicitResult
from contactplan.implicit.reference import ReferenceResult
from contactplan.implicit.task_io import task_to_dict

FORMAT = "contactplan.implicit.plan/1"


def _number(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def plan_to_dict(result: ImplicitResult, reference: ReferenceResult | None = None) -> dict[str, Any]:
    """The JSON-ready plan of ``result``; with ``reference`` (the random-start search of
    :mod:`~contactplan.implicit.reference`) it gains ``stats.reference_cost``."""
    traj = result.trajectory
    steps = []
    for k, t in enumerate(traj.times):
        contacts = {}
        for contact in traj.contacts:
            contacts[contact.name] = {
                "lambda_n": float(contact.lambda_n[k]),
                "lambda_t": float(contact.lambda_t[k]),
                "lambda_f": [float(v) for v in contact.lambda_f[k]],
                "gamma": float(contact.gamma[k]),
                "phi": float(contact.phi[k]),
                "v_rel": float(contact.v_rel[k]),
                "point": [float(v) for v in contact.point_W[k]],
                "mode": result.modes[contact.name][k],
            }
        steps.append({
            "k": k,
            "t": float(t),
            "bodies": {name: dict(zip(("x", "y", "theta"), (float(v) for v in pose[k])))
                       for name, pose in traj.body_poses.items()},
            "fingers": {name: [float(v) for v in p[k]] for name, p in traj.fingers.items()},
            "contacts": contacts,
        })
    tightness = result.tightness
    return {
        "format": FORMAT,
        "task": task_to_dict(result.task),
        "relaxation": {"variant": result.options.relaxation.variant, "sparsity": result.options.relaxation.sparsity},
        "rounding": result.options.rounding,
        "lower_bound": _number(result.lower_bound),
        "cost": _number(result.cost),
        "gap": _number(result.gap),
        "tightness": {
            "eigenvalue_ratios": [float(r) for r in tightness.eigenvalue_ratios],
            "max_eigenvalue_ratio": float(tightness.max_eigenvalue_ratio),
            "rank_one": bool(tightness.rank_one),
            "violations": {k: float(v) for k, v in tightness.violations.items()},
        },
        "times": dict(result.times),
        "statuses": dict(result.statuses),
        "problem_size": dict(result.problem_size),
        **({"stats": {"reference_cost": None if reference.best_cost is None else float(reference.best_cost),
                      "reference_starts": reference.starts, "reference_feasible": reference.feasible,
                      "reference_seconds": float(reference.seconds)}} if reference is not None else {}),
        "steps": steps,
    }


def write_plan(plan: dict[str, Any], path: str | Path) -> Path:
    """Write a plan dictionary (see :func:`plan_to_dict`) as JSON; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(plan, indent=1) + "\n")
    return path


def read_plan(path: str | Path) -> dict[str, Any]:
    """Read and minimally validate a plan file.

    Raises:
        InputError: missing or unreadable file, not JSON, or another format.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"cannot read plan file {str(path)!r}: {exc.strerror}.") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"plan file {str(path)!r} is not valid JSON: {exc.msg} at line {exc.lineno}.") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise InputError(f"plan file {str(path)!r} has format {found!r}; expected {FORMAT!r}.")
    for key in ("task", "steps"):
        if key not in data:
            raise InputError(f"plan file {str(path)!r} has no {key!r} entry.")
    return data
