"""The contact-implicit baseline's initial guess: a straight line from start to goal.

**Initial guess** (:func:`straight_line_guess`): the interval is split in three phases of
knots [0, K₁], [K₁, K₂], [K₂, N−1] with K₁ = round((N−1)/4), K₂ = N−1−K₁.

1. approach: slider at the start pose; pusher on the straight line from the pusher
   start to the guessed contact point c₀ (in W at the start pose);
2. push: slider pose interpolated linearly in (x, y, θ) from start to goal (θ along the
   shorter way round); pusher fixed at the guessed contact point in S (moving with the
   slider); forces λ_k = R_kᵀ(p_{k+1} − p_k) put on the contact face, friction clipped to
   the cone;
3. retreat: slider at the goal pose; pusher on the straight line from the contact point
   (in W at the goal pose) to the pusher goal.

The guessed contact point is the middle of the face whose inward normal (in W, at the
start pose) best aligns with the translation goal − start, pushed out by R; for a pure
rotation (translation < 1 mm) the face closest to the pusher start. Face selectors start
one-hot on the face of largest φ of each part. The straight approach line may cross
the slider: that is what "naive initial guess" means.
"""

from __future__ import annotations

import math

import numpy as np

from contactplan.pushing.geometry import rotation
from contactplan.pushing.problem import PushingProblem
from contactplan.pushing.regions import contact_range


def _guess_face(problem: PushingProblem) -> int:
    """The face the straight-line guess pushes on (module docstring)."""
    slider = problem.slider
    shift = problem.goal[:2] - problem.start[:2]
    R_start = rotation(problem.start[2])
    touchable = [i for i in range(slider.num_faces) if contact_range(slider, i, problem.config.physics.pusher_radius_m)]
    if np.linalg.norm(shift) >= 1e-3:
        return max(touchable, key=lambda i: float(-(R_start @ slider.face_normal(i)) @ shift))
    q = problem.pusher_in_slider_frame(problem.start, problem.pusher_start)

    def distance(i: int) -> float:
        a, b = slider.face(i)
        t = np.clip((q - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        return float(np.linalg.norm(a + t * (b - a) - q))

    return min(touchable, key=distance)


def straight_line_guess(problem: PushingProblem, num_knots: int) -> dict:
    """Knot arrays of the straight-line initial guess (metres, radians; see module docstring).

    Returns:
        {"slider": (N, 3), "pusher": (N, 2) in W, "face": guessed face,
        "push_intervals": intervals of phase 2}.
    """
    N = num_knots
    k1 = max(1, round((N - 1) / 4))
    k2 = N - 1 - k1
    slider = problem.slider
    face = _guess_face(problem)
    a, b = slider.face(face)
    contact_S = 0.5 * (a + b) + problem.config.physics.pusher_radius_m * slider.face_normal(face)
    start, goal = problem.start.copy(), problem.goal.copy()
    dtheta = (goal[2] - start[2] + math.pi) % (2 * math.pi) - math.pi
    poses = np.zeros((N, 3))
    pusher = np.zeros((N, 2))
    for k in range(N):
        s = float(np.clip((k - k1) / max(k2 - k1, 1), 0.0, 1.0))
        poses[k, :2] = (1 - s) * start[:2] + s * goal[:2]
        poses[k, 2] = start[2] + s * dtheta
    c0 = start[:2] + rotation(start[2]) @ contact_S
    c1 = poses[-1, :2] + rotation(poses[-1, 2]) @ contact_S
    for k in range(N):
        if k <= k1:
            s = k / k1
            pusher[k] = (1 - s) * problem.pusher_start + s * c0
        elif k >= k2:
            s = (k - k2) / max(N - 1 - k2, 1)
            pusher[k] = (1 - s) * c1 + s * problem.pusher_goal
        else:
            pusher[k] = poses[k, :2] + rotation(poses[k, 2]) @ contact_S
    return {"slider": poses, "pusher": pusher, "face": face, "push_intervals": list(range(k1, k2))}


# ----------------------------------------------------------------------- solving
