"""Hand-built pushing plans that follow the plan format's model exactly (PLAN_FORMAT.md).

The slider is a 0.2 m square centred on its centroid; the pusher pushes on face 3, the
left face x = −0.1 (outward normal −x). Pushing knots are integrated forward from the
model: w_k = κ g_k with g_k on the limit surface. The helpers keep their own rotation (like
the checker, they do not share the planner's code).
"""

from __future__ import annotations

import math

import numpy as np

HALF = 0.1
SQUARE = [[-HALF, -HALF], [HALF, -HALF], [HALF, HALF], [-HALF, HALF]]
LEFT_FACE = 3
RADIUS = 0.015
MU_PUSHER = 0.1
F_MAX = 0.4905
TAU_MAX = 0.0375
RHO = TAU_MAX / F_MAX


def rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def knot(t: float, slider, pusher, force=(0.0, 0.0), face: int | None = None) -> dict:
    return {
        "t": float(t),
        "mode": "free" if face is None else f"face_{face}",
        "slider": [float(v) for v in slider],
        "pusher": [float(v) for v in pusher],
        "force": [float(v) for v in force],
        "contact_face": face,
    }


def push_knots(
    contact_y: float,
    force_angle: float,
    kappa: float,
    steps: int,
    t0: float = 0.0,
    force_scale: float = 1.0,
    rotation_sign: float = 1.0,
    integration: str = "euler",
) -> list[dict]:
    """Sticking contact on the left face at height ``contact_y``, from the pose (0, 0, 0).

    The force in S points at ``force_angle`` from +x, scaled onto the limit surface (times
    ``force_scale``); the slider follows w = κ g, with the rotation multiplied by
    ``rotation_sign`` (1 for the true model), stepped with ``integration`` ("euler":
    Δp = R_k v, "trapezoidal": Δp = ½ (R_k + R_{k+1}) v). The last knot has zero force.
    """
    contact = np.array([-HALF, contact_y])
    pusher_s = contact + np.array([-RADIUS, 0.0])
    direction = np.array([math.cos(force_angle), math.sin(force_angle)])
    unit_g = np.append(direction / F_MAX, (contact[0] * direction[1] - contact[1] * direction[0]) / TAU_MAX)
    magnitude = 1.0 / np.linalg.norm(unit_g)
    g = magnitude * unit_g
    position, theta = np.zeros(2), 0.0
    knots = []
    for k in range(steps + 1):
        R = rotation(theta)
        force = force_scale * magnitude * R @ direction if k < steps else np.zeros(2)
        knots.append(knot(t0 + k, [*position, theta], position + R @ pusher_s, force, LEFT_FACE))
        turned = theta + math.asin(rotation_sign * kappa * g[2])
        mean = R if integration == "euler" else 0.5 * (R + rotation(turned))
        position = position + mean @ (RHO * kappa * g[:2])
        theta = turned
    return knots


WEIGHTS = {"w_vertex": 1.0, "w_force": 1.0, "contact_cost": 1.0, "w_pusher": 1.0, "w_distance": 0.1}


def plan_document(knots: list[dict], vertices=SQUARE, parts=None, integration: str = "euler") -> dict:
    """A plan file of ``knots`` that claims no cost and no bound."""
    return {
        "format": "contactplan.pushing.plan/1",
        "slider": {"name": "box", "vertices": vertices, "parts": parts or [vertices]},
        "mass": 0.1,
        "pusher_radius": RADIUS,
        "friction": {"table": 0.5, "pusher": MU_PUSHER},
        "limit_surface": {"f_max": F_MAX, "tau_max": TAU_MAX},
        "integration": integration,
        "start": list(knots[0]["slider"]),
        "goal": list(knots[-1]["slider"]),
        "pusher_start": list(knots[0]["pusher"]),
        "pusher_goal": list(knots[-1]["pusher"]),
        "lower_bound": None,
        "cost": None,
        "gap": None,
        "modes": sorted({knot["mode"] for knot in knots}),
        "knots": knots,
        "stats": {},
    }




def with_claims(document: dict, cost: float, lower_bound: float | None, distance_faces: dict | None = None) -> dict:
    """``document`` claiming ``cost`` and ``lower_bound`` under :data:`WEIGHTS`, with the gaps
    that follow from them (PLAN_FORMAT.md)."""
    contacts = sum(
        1 for k, knot in enumerate(document["knots"])
        if knot["contact_face"] is not None and (k == 0 or document["knots"][k - 1]["mode"] != knot["mode"])
    )
    constant = WEIGHTS["contact_cost"] * contacts
    out = dict(document, cost=cost, lower_bound=lower_bound)
    out["gap"] = None if lower_bound is None else (cost - lower_bound) / abs(lower_bound)
    out["certificate"] = {
        "problem_class": {"cost_weights": dict(WEIGHTS)},
        "distance_faces": dict(distance_faces or {}),
        "contacts": contacts,
        "gap_variable": None if lower_bound is None or lower_bound <= constant else (cost - lower_bound) / (lower_bound - constant),
    }
    return out
