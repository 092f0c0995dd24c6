"""Corrective contacts: one or two more pushes when a plan has ended with the slider off its goal.

A plan's last contact can end with the slider off the goal in a way that contact cannot
take back: its contact point is fixed, and a pusher that sticks at one point moves the
slider inside that point's motion cone only (a sideways error, or a turn without a
translation, is out of its reach). When the executed plan has ended and the slider rests
farther from the goal than the controller's tolerance (``MPCConfig.goal_position_m``,
``goal_angle_rad``), the closed loop adds contacts: for the
faces of the slider in turn, ranked by how well pushing along their inward normal
n_S moves the slider towards the goal (the displacement d_S = R_WSᵀ (p_WG − p_WS) in the
slider frame, score d_S · n_S / ‖d_S‖), it solves the one-contact chain
free → face → free from the measured state to the goal with the fixed-sequence NLP of
:func:`contactplan.pushing.sequence.resolve_sequence` (sticking, inside the friction
margin, the contact point free), then the two-contact chains on pairs of the best ranked
faces (a displacement between two face normals needs both), and takes the first chain whose
solution reaches the goal exactly; if none does, the solution that ends nearest to it (the
chain with a soft goal), so that the next correction starts closer. The mode sequence grows
by one or two contacts per correction; the planner is not run again.
"""

from __future__ import annotations

import logging

import numpy as np

from contactplan.pushing.geometry import face_normals
from contactplan.pushing.problem import rotation
from contactplan.pushing.reference import wrap_angle
from contactplan.pushing.sequence import SequenceConfig, SequenceStatus, resolve_sequence
from contactplan.sim.record import goal_errors

log = logging.getLogger(__name__)

_HEADER = ("format", "slider", "mass", "pusher_radius", "friction", "limit_surface", "integration", "goal", "pusher_goal")


def inward_normals(vertices: np.ndarray) -> np.ndarray:
    """(N, 2) inward unit normals −n_i of the faces of a counter-clockwise polygon."""
    return -face_normals(vertices)


def ranked_faces(document: dict, pose: np.ndarray) -> list[int]:
    """The slider's faces, best first for pushing the slider at ``pose`` towards the goal
    (score d_S · n_S / ‖d_S‖; a pure turn ranks the faces by their index)."""
    vertices = np.asarray(document["slider"]["vertices"], dtype=float)
    d_S = rotation(pose[2]).T @ (np.asarray(document["goal"][:2], dtype=float) - pose[:2])
    length = float(np.linalg.norm(d_S))
    if length < 1e-6:
        return list(range(len(vertices)))
    score = inward_normals(vertices) @ (d_S / length)
    return [int(i) for i in np.argsort(-score, kind="stable")]


def _waypoints(document: dict, faces: tuple[int, ...], pose: np.ndarray) -> list[np.ndarray]:
    """Seed poses at the joints of the contacts on ``faces``: the displacement to the goal split
    into non-negative multiples of the faces' inward normals at the present heading (least
    squares), the heading turned in equal parts."""
    goal = np.asarray(document["goal"], dtype=float)
    end = np.array([goal[0], goal[1], pose[2] + float(wrap_angle(goal[2] - pose[2]))])
    if len(faces) == 1:
        return [pose, end]
    normals_W = rotation(pose[2]) @ inward_normals(np.asarray(document["slider"]["vertices"], dtype=float))[list(faces)].T
    weights = np.clip(np.linalg.lstsq(normals_W, end[:2] - pose[:2], rcond=None)[0], 0.0, None)
    points, position = [pose], pose[:2].copy()
    for j, weight in enumerate(weights[:-1]):
        position = position + weight * normals_W[:, j]
        points.append(np.array([position[0], position[1], pose[2] + (j + 1) / len(faces) * (end[2] - pose[2])]))
    return points + [end]


def _skeleton(document: dict, faces: tuple[int, ...], pose: np.ndarray, pusher: np.ndarray) -> dict:
    """A plan skeleton free → contact on ``faces[0]`` → free → … → free from (``pose``, ``pusher``)
    to the goal: the knots only seed the NLP (a contact's turn sets its knot count, its pusher
    the contact point)."""
    vertices = np.asarray(document["slider"]["vertices"], dtype=float)
    radius = float(document["pusher_radius"])
    normals = inward_normals(vertices)
    points = _waypoints(document, faces, pose)
    t = 0.0

    def entry(mode: str, slider, p_WP, face=None) -> dict:
        return {"t": t, "mode": mode, "slider": list(map(float, slider)), "pusher": list(map(float, p_WP)), "force": [0.0, 0.0], "contact_face": face}

    knots = [entry("free_correction_0", pose, pusher)]
    for j, face in enumerate(faces):
        middle_S = 0.5 * (vertices[face] + vertices[(face + 1) % len(vertices)]) - radius * normals[face]
        for s in np.linspace(0.0, 1.0, 3):
            t += 1.0
            slider = (1 - s) * points[j] + s * points[j + 1]
            knots.append(entry(f"face_{face}_correction_{j}", slider, slider[:2] + rotation(slider[2]) @ middle_S, face))
        if j + 1 < len(faces):
            t += 1.0
            knots.append(entry(f"free_correction_{j + 1}", points[j + 1], knots[-1]["pusher"]))
    t += 1.0
    knots.append(entry(f"free_correction_{len(faces)}", points[-1], document["pusher_goal"]))
    header = {key: document[key] for key in _HEADER if key in document}
    return {**header, "start": list(map(float, pose)), "pusher_start": list(map(float, pusher)), "modes": list(dict.fromkeys(k["mode"] for k in knots)), "knots": knots}


def _miss(document: dict, plan: dict) -> float:
    """How far ``plan`` ends from the goal of ``document``: position (m) + angle (rad) × 0.1 m."""
    position_m, angle_rad = goal_errors(plan["knots"][-1]["slider"], document["goal"])
    return position_m + 0.1 * angle_rad


PAIRS_FROM = 3
"""Two-contact corrections pair the best this many ranked faces."""


def corrective_plan(document: dict, pose: np.ndarray, pusher: np.ndarray, config: SequenceConfig) -> dict | None:
    """One or two more contacts from the measured slider ``pose`` and pusher centre ``pusher``
    (W) to the goal of plan ``document`` (see module docstring); None when no sequence tried
    gives a solution."""
    pose, pusher = np.asarray(pose, dtype=float), np.asarray(pusher, dtype=float)
    ranked = ranked_faces(document, pose)
    sequences = [(f,) for f in ranked] + [(a, b) for a in ranked[:PAIRS_FROM] for b in ranked[:PAIRS_FROM] if a != b]
    nearest: dict | None = None
    for faces in sequences:
        solution = resolve_sequence(_skeleton(document, faces, pose, pusher), config, pose, pusher)
        if solution.status is not SequenceStatus.SOLVED:
            continue
        plan = solution.document
        if plan["stats"]["sequence"]["goal_reached"]:
            log.info("correction: faces %s reach the goal (%.2f s)", faces, solution.solve_time_s)
            return plan
        if nearest is None or _miss(document, plan) < _miss(document, nearest):
            nearest = plan
    if nearest is not None:
        log.info("correction: no sequence reaches the goal; the nearest ends %.1f mm off", 1e3 * _miss(document, nearest))
    return nearest


def off_goal(pose: np.ndarray, goal: np.ndarray, position_m: float, angle_rad: float) -> bool:
    """Whether ``pose`` lies more than ``position_m`` or ``angle_rad`` from ``goal``."""
    error_m, error_rad = goal_errors(pose, goal)
    return error_m > position_m or error_rad > angle_rad

