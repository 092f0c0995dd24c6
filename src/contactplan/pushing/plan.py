"""The result of the pushing planner and its file format ``contactplan.pushing.plan/1``.

See ``PLAN_FORMAT.md`` at the repository root for the knot semantics that
:mod:`contactplan.pushing.checker` verifies.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from contactplan.errors import InputError
from contactplan.pushing.geometry import rotation
from contactplan.pushing.modes import FaceContactMode, NonCollisionMode
from contactplan.pushing.problem import PushingProblem

PLAN_FORMAT = "contactplan.pushing.plan/1"
_ZERO_FORCE = 1e-5  # non-dimensional; the slider then moves < 1e-6 m


@dataclass(frozen=True)
class Knot:
    """One knot point in physical units (see PLAN_FORMAT.md).

    Attributes:
        t: time (s).
        mode: name of the mode the knot belongs to.
        slider: slider pose (x, y, θ) in W (m, m, rad).
        pusher: pusher centre in W (m).
        force: force of the pusher on the slider in W (N) during [t, t_next].
        contact_face: face in contact, or None.
    """

    t: float
    mode: str
    slider: tuple[float, float, float]
    pusher: tuple[float, float]
    force: tuple[float, float]
    contact_face: int | None

    def to_json(self) -> dict:
        return {
            "t": self.t,
            "mode": self.mode,
            "slider": list(self.slider),
            "pusher": list(self.pusher),
            "force": list(self.force),
            "contact_face": self.contact_face,
        }


@dataclass(frozen=True)
class Plan:
    """An immutable pushing plan: what was asked, what was found, how long it took.

    Attributes:
        document: the full plan file content (``contactplan.pushing.plan/1``).
    """

    document: dict = field(repr=False)

    @property
    def lower_bound(self) -> float:
        return float(self.document["lower_bound"])

    @property
    def cost(self) -> float:
        return float(self.document["cost"])

    @property
    def gap(self) -> float:
        return float(self.document["gap"])

    @property
    def modes(self) -> list[str]:
        return list(self.document["modes"])

    @property
    def knots(self) -> list[dict]:
        return list(self.document["knots"])

    @property
    def stats(self) -> dict:
        return dict(self.document.get("stats", {}))

    def trajectory(self) -> dict[str, np.ndarray]:
        """Arrays t (N,), slider (N, 3), pusher (N, 2), force (N, 2)."""
        return {key: np.array([k[key] for k in self.knots], dtype=float) for key in ("t", "slider", "pusher", "force")}

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.document, indent=1))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Plan":
        try:
            document = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(f"cannot read plan file {str(path)!r}: {exc}") from None
        if document.get("format") != PLAN_FORMAT:
            raise InputError(f"{str(path)!r} is not a {PLAN_FORMAT} file (format {document.get('format')!r}).")
        return cls(document)


def problem_header(problem: PushingProblem) -> dict:
    """The part of a plan file that describes the problem (format, slider, physics, poses)."""
    ph, ls = problem.config.physics, problem.limit_surface
    return {
        "format": PLAN_FORMAT,
        "slider": problem.slider.to_json(),
        "mass": ph.mass_kg,
        "pusher_radius": ph.pusher_radius_m,
        "friction": {"table": ph.friction_table, "pusher": ph.friction_pusher},
        "limit_surface": {"f_max": ls.f_max, "tau_max": ls.tau_max},
        "integration": problem.config.model.integration,
        "start": problem.start.tolist(),
        "goal": problem.goal.tolist(),
        "pusher_start": problem.pusher_start.tolist(),
        "pusher_goal": problem.pusher_goal.tolist(),
    }


def physical_knots(problem: PushingProblem, modes: dict, values: dict, path: tuple[str, ...]) -> list[Knot]:
    """Turn the non-dimensional NLP solution on ``path`` into knots (see PLAN_FORMAT.md).

    Face-contact force: the rate λ gives the direction of the generalized force
    g = (λ, r × λ) on the limit surface; the physical force is F = f_max R_WS λ / ‖g‖.
    Knot times follow the pusher's world displacement at the nominal pusher speed.
    """
    rho, ls = problem.rho, problem.limit_surface
    raw: list[tuple[str, np.ndarray, np.ndarray, np.ndarray, int | None]] = []
    for name in path[1:-1]:
        mode, v = modes[name], values[name]
        if isinstance(mode, FaceContactMode):
            a = float(v["a"][0])
            q = mode.pusher_position(a)
            r = mode.contact_point(a)
            for k in range(mode.num_knots):
                theta = math.atan2(v["s"][k], v["c"][k])
                p = v["p"][k] * rho
                force = np.zeros(2)
                if k < mode.num_knots - 1:
                    lam_S = mode.force_in_slider_frame(v["lam"][k])
                    g_norm = math.hypot(np.linalg.norm(lam_S), r[0] * lam_S[1] - r[1] * lam_S[0])
                    if g_norm > _ZERO_FORCE:
                        force = ls.f_max * rotation(theta) @ lam_S / g_norm
                raw.append((name, np.array([p[0], p[1], theta]), p + rotation(theta) @ q * rho, force, mode.face))
        else:
            theta = math.atan2(v["s"][0], v["c"][0])
            p = v["p"] * rho
            for q in v["q"]:
                raw.append((name, np.array([p[0], p[1], theta]), p + rotation(theta) @ q * rho, np.zeros(2), None))
    # Unwrap θ from the start angle, then pin both ends to the requested poses (they
    # agree to solver precision); the goal angle is taken modulo 2π.
    thetas = np.unwrap([problem.start[2]] + [pose[2] for _, pose, *_ in raw])[1:]
    for k, theta in enumerate(thetas):
        raw[k][1][2] = theta
    goal = problem.goal.copy()
    goal[2] += 2 * math.pi * round((thetas[-1] - goal[2]) / (2 * math.pi))
    raw[0] = (raw[0][0], problem.start.copy(), problem.pusher_start.copy(), raw[0][3], raw[0][4])
    raw[-1] = (raw[-1][0], goal, problem.pusher_goal.copy(), raw[-1][3], raw[-1][4])
    knots, t = [], 0.0
    speed = problem.config.model.pusher_speed_mps
    for k, (name, pose, pusher, force, face) in enumerate(raw):
        if k > 0:
            t += float(np.linalg.norm(pusher - raw[k - 1][2])) / speed
        knots.append(Knot(t, name, tuple(map(float, pose)), tuple(map(float, pusher)), tuple(map(float, force)), face))
    return knots


def problem_class(problem: PushingProblem) -> dict:
    """What a lower bound of ``problem`` certifies: the plans of at most ``max_contacts``
    sticking contacts, each of ``knots_per_contact`` knots with its contact point
    ``contact_margin_m`` in from the face ends and steps within the rotation and translation
    limits, joined by pusher routes at most ``route_slack`` regions longer than the
    shortest, under the stated integration rule, friction and cost weights."""
    model, physics = problem.config.model, problem.config.physics
    return {
        "max_contacts": problem.max_contacts,
        "contact_modes": "sticking",
        "contact_margin_m": model.contact_margin_m,
        "knots_per_contact": model.knots_per_contact,
        "free_steps": model.free_steps,
        "route_slack": problem.route_slack,
        "max_step_rotation_rad": model.max_step_rotation_rad,
        "max_step_translation_m": model.max_step_translation_m,
        "workspace_m": model.workspace_m,
        "integration": model.integration,
        "friction": {"table": physics.friction_table, "pusher": physics.friction_pusher},
        "cost_weights": asdict(problem.config.costs),
    }


def distance_faces(modes: dict, path: tuple[str, ...]) -> dict[str, int]:
    """{non-collision mode on ``path``: the face of the outline whose line its cost's
    distance term φ measures} (the first face of its region; PLAN_FORMAT.md, cost)."""
    return {name: int(modes[name].region.faces[0]) for name in path[1:-1] if isinstance(modes[name], NonCollisionMode)}


def plan_document(problem: PushingProblem, modes: dict, polished, lower_bound: float | None, certificate: dict) -> dict:
    """The plan file of the polished path ``polished`` (a
    :class:`~contactplan.pushing.polish.PolishedPath`) with ``lower_bound`` (None: no bound
    claimed yet) and ``certificate`` (PLAN_FORMAT.md)."""
    knots = physical_knots(problem, modes, polished.values, polished.path)
    gap = None if lower_bound is None else (polished.cost - lower_bound) / abs(lower_bound)
    return {
        **problem_header(problem),
        "lower_bound": lower_bound,
        "cost": polished.cost,
        "gap": gap,
        "modes": list(polished.path[1:-1]),
        "knots": [k.to_json() for k in knots],
        "certificate": certificate,
    }
