"""Costs of a plan computed from its knots alone, the same for any planner.

J_sq = Σ_k mean_j ‖ΔV_j,k‖² + ‖ΔP_k‖² and J_len = Σ_k mean_j ‖ΔV_j,k‖ + ‖ΔP_k‖, with V_j the
slider vertices and P the pusher centre in the world frame (metres). J_len does not depend on
how finely a motion is split into knots; J_sq shrinks like 1/K when a motion is split in K.
Used to compare plans of different formulations (the GCS planner and the baseline).
"""

from __future__ import annotations

import numpy as np

from contactplan.pushing.geometry import rotation


def fair_cost(document: dict) -> dict[str, float]:
    """The same cost for any plan, from its knots only (see module docstring).

    Returns:
        {"squared": J_sq (m²), "length": J_len (m), "slider_squared", "pusher_squared",
        "slider_length", "pusher_length"}.
    """
    outline = np.asarray(document["slider"]["vertices"], dtype=float)
    poses = np.array([k["slider"] for k in document["knots"]], dtype=float)
    pusher = np.array([k["pusher"] for k in document["knots"]], dtype=float)
    vertices = np.array([outline @ rotation(th).T + pose[:2] for pose, th in zip(poses, poses[:, 2])])
    vertex_steps = np.linalg.norm(np.diff(vertices, axis=0), axis=2)  # (K-1, n_v)
    pusher_steps = np.linalg.norm(np.diff(pusher, axis=0), axis=1)
    parts = {
        "slider_squared": float(np.sum(np.mean(vertex_steps**2, axis=1))),
        "pusher_squared": float(np.sum(pusher_steps**2)),
        "slider_length": float(np.sum(np.mean(vertex_steps, axis=1))),
        "pusher_length": float(np.sum(pusher_steps)),
    }
    return {
        "squared": parts["slider_squared"] + parts["pusher_squared"],
        "length": parts["slider_length"] + parts["pusher_length"],
        **parts,
    }
