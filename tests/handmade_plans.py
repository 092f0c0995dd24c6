"""Hand-built pushing plans that follow the plan format's model exactly (PLAN_FORMAT.md).

The slider is a 0.2 m square centred on its centroid; the pusher pushes on face 3, the
left face x = −0.1 (outward normal −x). Pushing knots are integrated forward from the
model: w_k = κ g_k with g_k on the limit surface.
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


def plan_document(knots: list[dict], vertices=SQUARE, parts=None, integration: str = "euler") -> dict:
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
        "lower_bound": 1.0,
        "cost": 1.0,
        "gap": 0.0,
        "modes": sorted({knot["mode"] for knot in knots}),
        "knots": knots,
        "stats": {},
    }


