"""The continuous-time motion of a plan between its knots.

A plan (``contactplan.pushing.plan/1``) gives the slider pose q_k = (x, y, θ) and the
pusher centre p_WP,k at knot times t_k. Between two knots the slider pose is
interpolated linearly. Over an interval in contact (nonzero force, the pusher sticks)
the pusher is interpolated linearly in the slider frame, p_SP(s) = (1 − s) p_SP,k +
s p_SP,k+1, and placed in the world as p_WP = p_WS(s) + R_WS(s) p_SP(s), so it stays on
the face while the slider turns; out of contact it moves on a straight line in W.
The figures, the animation and the simulation's pusher command all use this motion.
"""

from __future__ import annotations

import numpy as np

from contactplan.pushing.problem import rotation

FORCE_TOL_N = 1e-6
"""Forces below this norm (N) count as zero: the interval is out of contact."""


def contact_intervals(forces: np.ndarray) -> np.ndarray:
    """(N,) bool: interval k (from knot k to k + 1) is in contact, ‖F_k‖ > ``FORCE_TOL_N``."""
    return np.linalg.norm(np.asarray(forces, dtype=float).reshape(-1, 2), axis=1) > FORCE_TOL_N


def interpolate_knots(
    t: np.ndarray, q: np.ndarray, p: np.ndarray, contact: np.ndarray, time: float
) -> tuple[np.ndarray, np.ndarray, int]:
    """Slider pose, pusher centre and interval index at ``time`` (clamped to the plan).

    Args:
        t: (N,) non-decreasing knot times (s).
        q: (N, 3) slider poses (x, y, θ) in W.
        p: (N, 2) pusher centres in W.
        contact: (N,) bool, interval k in contact (see :func:`contact_intervals`).
        time: query time (s).

    Zero-length intervals (repeated knot times) are never returned, except when the plan
    has no positive-length interval at all.
    """
    n = len(t)
    if n == 1:
        return q[0].copy(), p[0].copy(), 0
    k = int(np.clip(np.searchsorted(t, time, side="right") - 1, 0, n - 2))
    dt = t[k + 1] - t[k]
    s = float(np.clip((time - t[k]) / dt, 0.0, 1.0)) if dt > 0 else 1.0
    pose = (1 - s) * q[k] + s * q[k + 1]
    if contact[k]:
        r0 = rotation(q[k, 2]).T @ (p[k] - q[k, :2])
        r1 = rotation(q[k + 1, 2]).T @ (p[k + 1] - q[k + 1, :2])
        pusher = pose[:2] + rotation(pose[2]) @ ((1 - s) * r0 + s * r1)
    else:
        pusher = (1 - s) * p[k] + s * p[k + 1]
    return pose, pusher, k
