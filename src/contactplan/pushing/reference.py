"""The continuous-time motion of a plan between its knots.

A plan (``contactplan.pushing.plan/1``) gives the slider pose q_k = (x, y, θ) and the
pusher centre p_WP,k at knot times t_k. Over an interval in contact (nonzero force, the
pusher sticks) the slider moves with a constant body twist from q_k to q_{k+1} (the
geodesic of SE(2): θ(s) = θ_k + s Δθ, p(s) = p_k + R_k A(s) v with
A(s) = ∫₀ˢ R(σ Δθ) dσ and v = A(1)⁻¹ R_kᵀ (p_{k+1} − p_k)), which is how a slider
pushed with a force fixed in its own frame moves; the pusher is interpolated linearly in
the slider frame, p_SP(s) = (1 − s) p_SP,k + s p_SP,k+1, and placed in the world as
p_WP = p_WS(s) + R_WS(s) p_SP(s), so it stays on the face while the slider turns. Out of
contact the slider rests (or its pose is interpolated linearly) and the pusher moves on
a straight line in W. The figures, the animation and the simulation's pusher command
all use this motion.
"""

from __future__ import annotations

import numpy as np

from contactplan.pushing.problem import rotation

FORCE_TOL_N = 1e-6
"""Forces below this norm (N) count as zero: the interval is out of contact."""


def wrap_angle(angle):
    """Angle(s) wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)


def contact_intervals(forces: np.ndarray) -> np.ndarray:
    """(N,) bool: interval k (from knot k to k + 1) is in contact, ‖F_k‖ > ``FORCE_TOL_N``."""
    return np.linalg.norm(np.asarray(forces, dtype=float).reshape(-1, 2), axis=1) > FORCE_TOL_N


def _arc_matrix(phi: float, s: float) -> np.ndarray:
    """∫₀ˢ R(σ φ) dσ: the displacement in the start frame of a unit body velocity turning at rate φ."""
    if abs(phi) < 1e-9:
        return s * np.eye(2)
    a = s * phi
    return np.array([[np.sin(a), np.cos(a) - 1.0], [1.0 - np.cos(a), np.sin(a)]]) / phi


def se2_geodesic(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """The pose a fraction ``s`` along the constant-body-twist motion from q0 to q1 (x, y, θ)."""
    turn = float(q1[2] - q0[2])
    R0 = rotation(float(q0[2]))
    velocity = np.linalg.solve(_arc_matrix(turn, 1.0), R0.T @ (q1[:2] - q0[:2]))
    return np.append(q0[:2] + R0 @ _arc_matrix(turn, s) @ velocity, q0[2] + s * turn)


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
    if contact[k]:
        pose = se2_geodesic(q[k], q[k + 1], s)
        r0 = rotation(q[k, 2]).T @ (p[k] - q[k, :2])
        r1 = rotation(q[k + 1, 2]).T @ (p[k + 1] - q[k + 1, :2])
        pusher = pose[:2] + rotation(pose[2]) @ ((1 - s) * r0 + s * r1)
    else:
        pose = (1 - s) * q[k] + s * q[k + 1]
        pusher = (1 - s) * p[k] + s * p[k + 1]
    return pose, pusher, k
