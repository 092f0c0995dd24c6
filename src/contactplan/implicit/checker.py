"""Independent checker of a ``contactplan.implicit.plan/1`` file.

It uses nothing of the planner but the plan file: geometry, masses and limits come from
its ``"task"`` entry and are re-derived here; every physical quantity is recomputed from
the poses and compared with what the file claims. At every knot k it verifies:

* ``force_balance`` / ``torque_balance``: Σ F_W + (0, −m g) = 0 and Σ (p_c − p_WB) × F_W = 0
  per box (torque only for planar boxes), with finger forces R(θ)(−n_B λ_n + t_B λ_t) and
  table forces (λ_t, λ_n);
* ``signed_distance`` (the file's φ equals the geometry's) and ``non_penetration`` (φ ≥ 0
  for every contact, every corner above the table, no finger inside a box, fingers above
  the table, contact points within their face);
* ``friction_cone``: λ_n, λ_f⁺, λ_f⁻ ≥ 0, λ_t = λ_f⁺ − λ_f⁻, |λ_t| ≤ μ λ_n;
* ``complementarity``: residuals φ λ_n, (γ + v)λ_f⁺, (γ − v)λ_f⁻, (μλ_n − λ_f⁺ − λ_f⁻)γ and
  γ ≥ |v|; ``sliding_friction``: a sliding contact has λ_t = −μ λ_n sign(v);
* ``relative_velocity`` (the file's v_rel equals the backward difference of the poses),
  ``no_slip``, ``step_limits``, ``workspace``, ``start`` and ``target``;
* ``heading`` (a box with a ``heading_range`` stays inside it) and, for a link finger
  (``"type": "link"``), ``link`` (the tip at the link's length from the joint, the joint
  inside its range) with its joint steps under ``step_limits``.

Residuals are compared non-dimensionally (lengths / L, forces / m·g, speeds / (L/Δt))
against :data:`TOLERANCE`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

TOLERANCE = 1e-4
"""Largest accepted non-dimensional residual."""

SLIDING_SPEED = 1e-3
"""Non-dimensional speed above which a contact is sliding."""

_NORMALS = {"left": (-1.0, 0.0), "right": (1.0, 0.0), "bottom": (0.0, -1.0), "top": (0.0, 1.0)}
_POINTS = {
    "bottom_left": (-0.5, -0.5), "bottom_right": (0.5, -0.5), "top_left": (-0.5, 0.5), "top_right": (0.5, 0.5),
    "bottom": (0.0, -0.5), "top": (0.0, 0.5), "left": (-0.5, 0.0), "right": (0.5, 0.0),
}
_CORNERS = ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5))


@dataclass(frozen=True)
class Violation:
    """One failed check: at knot ``step`` (``None``: the whole plan), the ``check`` family,
    a human ``message`` and the non-dimensional residual ``value``."""

    step: int | None
    check: str
    message: str
    value: float


def _rotate(theta: float, v: tuple[float, float]) -> tuple[float, float]:
    c, s = math.cos(theta), math.sin(theta)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def _cross(a: tuple[float, float], b: tuple[float, float]) -> float:
    return a[0] * b[1] - a[1] * b[0]


class _Checker:
    def __init__(self, plan: Mapping[str, Any]) -> None:
        self.task = plan["task"]
        self.steps = plan["steps"]
        self.bodies = {b["name"]: b for b in self.task["bodies"]}
        self.fingers = {f["name"]: f for f in self.task["fingers"]}
        self.g = float(self.task["gravity"])
        self.L = max(max(b["width"], b["height"]) for b in self.bodies.values())
        self.F = max(b["mass"] for b in self.bodies.values()) * self.g
        self.dt = float(self.task["time_step"])
        self.violations: list[Violation] = []

    def fail(self, step: int | None, check: str, residual: float, message: str) -> None:
        self.violations.append(Violation(step, check, message, float(residual)))

    def expect(self, step: int | None, check: str, residual: float, message: str) -> None:
        """Record a violation when the non-dimensional ``residual`` exceeds the tolerance."""
        if not residual <= TOLERANCE:
            self.fail(step, check, residual, f"{message} (residual {residual:.3g})")

    def contact_name(self, c: Mapping[str, Any]) -> str:
        if c["type"] == "finger":
            return f"{c['finger']}/{c['body']}:{c['face']}"
        point = c["point"]
        label = point if isinstance(point, str) else f"{float(point[0]):g},{float(point[1]):g}"
        return f"{c['body']}:{label}/table"

    def body_point(self, body: Mapping[str, Any], point) -> tuple[float, float]:
        if isinstance(point, str):
            fx, fy = _POINTS[point]
            return (fx * body["width"], fy * body["height"])
        return (float(point[0]), float(point[1]))

    def pose(self, k: int, name: str) -> tuple[float, float, float]:
        p = self.steps[k]["bodies"][name]
        return (float(p["x"]), float(p["y"]), float(p["theta"]))

    def finger_in_body(self, k: int, finger: str, body: str) -> tuple[float, float]:
        x, y, theta = self.pose(k, body)
        px, py = self.steps[k]["fingers"][finger]
        return _rotate(-theta, (px - x, py - y))

    def face_coordinates(self, k: int, c: Mapping[str, Any]) -> tuple[float, float]:
        """(φ, τ): distance of the finger from the face plane and its offset along t_B."""
        body = self.bodies[c["body"]]
        nx, ny = _NORMALS[c["face"]]
        bx, by = self.finger_in_body(k, c["finger"], c["body"])
        offset = 0.5 * (body["width"] if c["face"] in ("left", "right") else body["height"])
        return nx * bx + ny * by - offset, ny * bx - nx * by

    def geometry(self, k: int, c: Mapping[str, Any]):
        """(φ, tangent coordinate, contact point in W, world force direction maps) of a contact."""
        body = self.bodies[c["body"]]
        x, y, theta = self.pose(k, c["body"])
        if c["type"] == "finger":
            phi, tau = self.face_coordinates(k, c)
            nx, ny = _NORMALS[c["face"]]
            normal_W = _rotate(theta, (-nx, -ny))
            tangent_W = _rotate(theta, (ny, -nx))
            point = tuple(float(v) for v in self.steps[k]["fingers"][c["finger"]])
            return phi, tau, point, normal_W, tangent_W
        rx, ry = _rotate(theta, self.body_point(body, c["point"]))
        return y + ry, x + rx, (x + rx, y + ry), (0.0, 1.0), (1.0, 0.0)

    def finger_start(self, finger: Mapping[str, Any]) -> tuple[float, float]:
        if finger.get("type") == "link":
            angle, length = float(finger["angle"]), float(finger["length"])
            return (finger["base"][0] + length * math.cos(angle), finger["base"][1] + length * math.sin(angle))
        return (float(finger["position"][0]), float(finger["position"][1]))

    def joint_angle(self, k: int, name: str) -> float:
        finger = self.fingers[name]
        px, py = self.steps[k]["fingers"][name]
        return math.atan2(py - finger["base"][1], px - finger["base"][0])

    def check_links(self, k: int) -> None:
        for name, finger in self.fingers.items():
            if finger.get("type") != "link":
                continue
            px, py = self.steps[k]["fingers"][name]
            reach = math.hypot(px - finger["base"][0], py - finger["base"][1])
            self.expect(k, "link", abs(reach - finger["length"]) / self.L,
                        f"{name}: tip {reach:.4g} m from the joint, link length {finger['length']:.4g} m")
            if finger.get("joint_range") is not None:
                lo, hi = finger["joint_range"]
                q = self.joint_angle(k, name)
                q = q + 2 * math.pi * round((float(finger["angle"]) - q) / (2 * math.pi))
                self.expect(k, "link", max(lo - q, q - hi, 0.0), f"{name}: joint angle {q:.4g} outside {finger['joint_range']}")
        for name, body in self.bodies.items():
            if body.get("heading_range") is not None:
                lo, hi = body["heading_range"]
                theta = self.pose(k, name)[2]
                theta = theta + 2 * math.pi * round((float(body["pose"][2]) - theta) / (2 * math.pi))
                self.expect(k, "heading", max(lo - theta, theta - hi, 0.0), f"{name}: heading {theta:.4g} outside {body['heading_range']}")

    def run(self) -> list[Violation]:
        self.check_start_and_target()
        for k in range(len(self.steps)):
            self.check_geometry(k)
            self.check_contacts(k)
            self.check_balance(k)
            self.check_links(k)
            if k > 0:
                self.check_steps(k)
        return self.violations

    def check_start_and_target(self) -> None:
        first, last = 0, len(self.steps) - 1
        if len(self.steps) != int(self.task["horizon"]):
            self.fail(None, "format", abs(len(self.steps) - int(self.task["horizon"])),
                      f"{len(self.steps)} steps for a horizon of {self.task['horizon']}")
        for name, body in self.bodies.items():
            x, y, theta = self.pose(first, name)
            x0, y0, theta0 = body["pose"]
            residual = max(abs(x - x0), abs(y - y0)) / self.L + abs(math.remainder(theta - theta0, 2 * math.pi))
            self.expect(first, "start", residual, f"{name} starts at ({x:.4g}, {y:.4g}, {theta:.4g}), not at its start pose")
        for name, finger in self.fingers.items():
            p, start = self.steps[first]["fingers"][name], self.finger_start(finger)
            residual = max(abs(p[0] - start[0]), abs(p[1] - start[1])) / self.L
            self.expect(first, "start", residual, f"{name} starts at {p}, not at {start}")
        for target in self.task.get("body_targets", ()):
            x, y, theta = self.pose(last, target["body"])
            for key, value, scale in (("x", x, self.L), ("y", y, self.L), ("theta", theta, 1.0)):
                goal = target.get(key)
                if goal is None:
                    continue
                error = math.remainder(value - goal, 2 * math.pi) if key == "theta" else value - goal
                self.expect(last, "target", abs(error) / scale, f"{target['body']}.{key} ends at {value:.4g}, target {goal:.4g}")
        for target in self.task.get("finger_targets", ()):
            p = self.steps[last]["fingers"][target["finger"]]
            for index, key in enumerate(("x", "y")):
                goal = target.get(key)
                if goal is not None:
                    self.expect(last, "target", abs(p[index] - goal) / self.L,
                                f"{target['finger']}.{key} ends at {p[index]:.4g}, target {goal:.4g}")

    def check_geometry(self, k: int) -> None:
        x_min, x_max, y_max = self.task["workspace"]
        for name, body in self.bodies.items():
            x, y, theta = self.pose(k, name)
            for fx, fy in _CORNERS:
                height = y + _rotate(theta, (fx * body["width"], fy * body["height"]))[1]
                self.expect(k, "non_penetration", -height / self.L, f"a corner of {name} is {-height:.3g} m below the table")
            slack = max(x_min - x, x - x_max, -y, y - y_max, 0.0) / self.L
            self.expect(k, "workspace", slack, f"{name} centre ({x:.4g}, {y:.4g}) leaves the workspace")
        for fname in self.fingers:
            px, py = self.steps[k]["fingers"][fname]
            self.expect(k, "non_penetration", -py / self.L, f"{fname} is {-py:.3g} m below the table")
            slack = max(x_min - px, px - x_max, py - y_max, 0.0) / self.L
            self.expect(k, "workspace", slack, f"{fname} ({px:.4g}, {py:.4g}) leaves the workspace")
            for bname, body in self.bodies.items():
                bx, by = self.finger_in_body(k, fname, bname)
                depth = min(0.5 * body["width"] - abs(bx), 0.5 * body["height"] - abs(by))
                self.expect(k, "non_penetration", depth / self.L, f"{fname} is {depth:.3g} m inside {bname}")

    def check_contacts(self, k: int) -> None:
        for c in self.task["contacts"]:
            name = self.contact_name(c)
            data = self.steps[k]["contacts"][name]
            mu = float(c["friction"])
            lam_n, lam_t = data["lambda_n"] / self.F, data["lambda_t"] / self.F
            plus, minus = (v / self.F for v in data["lambda_f"])
            gamma = data["gamma"] * self.dt / self.L
            v_file = data["v_rel"] * self.dt / self.L
            phi, tau, point, _, _ = self.geometry(k, c)
            self.expect(k, "signed_distance", abs(data["phi"] - phi) / self.L,
                        f"{name}: φ in the file {data['phi']:.4g} m, geometry {phi:.4g} m")
            self.expect(k, "non_penetration", -phi / self.L, f"{name}: penetration {-phi:.3g} m")
            if k > 0:
                _, tau_before, _, _, _ = self.geometry(k - 1, c)
                v = (tau - tau_before) / self.L * (-1.0 if c["type"] == "finger" else 1.0)
            else:
                v = 0.0
            self.expect(k, "relative_velocity", abs(v_file - v), f"{name}: v_rel in the file {v_file:.4g}, from poses {v:.4g}")
            if c["type"] == "finger" and lam_n > TOLERANCE:
                body = self.bodies[c["body"]]
                half = 0.5 * (body["height"] if c["face"] in ("left", "right") else body["width"])
                self.expect(k, "non_penetration", (abs(tau) - half) / self.L, f"{name}: contact {tau:.4g} m off the face centre, beyond its end")
            self.expect(k, "friction_cone", max(-lam_n, -plus, -minus), f"{name}: negative force component")
            self.expect(k, "friction_cone", abs(lam_t - (plus - minus)), f"{name}: λ_t ≠ λ_f⁺ − λ_f⁻")
            self.expect(k, "friction_cone", abs(lam_t) - mu * lam_n, f"{name}: |λ_t| = {abs(data['lambda_t']):.4g} N exceeds μλ_n")
            residuals = [abs(phi / self.L * lam_n)]
            if mu > 0.0:
                residuals += [abs((gamma + v) * plus), abs((gamma - v) * minus), abs((mu * lam_n - plus - minus) * gamma)]
                self.expect(k, "complementarity", abs(v) - gamma, f"{name}: γ below |v_rel|")
            self.expect(k, "complementarity", max(residuals), f"{name}: complementarity residual")
            if abs(v) > SLIDING_SPEED and lam_n > TOLERANCE:
                self.expect(k, "sliding_friction", abs(lam_t + math.copysign(mu * lam_n, v)),
                            f"{name} slides (v_rel {data['v_rel']:.3g} m/s) but λ_t = {data['lambda_t']:.4g} N ≠ −μλ_n sign(v)")
            if c.get("no_slip") and k > 0:
                self.expect(k, "no_slip", abs(v), f"{name} must not slide but moves {v * self.L:.3g} m")

    def check_balance(self, k: int) -> None:
        for bname, body in self.bodies.items():
            x, y, _ = self.pose(k, bname)
            fx, fy, torque = 0.0, -body["mass"] * self.g, 0.0
            for c in self.task["contacts"]:
                if c["body"] != bname:
                    continue
                data = self.steps[k]["contacts"][self.contact_name(c)]
                _, _, point, normal_W, tangent_W = self.geometry(k, c)
                force = (normal_W[0] * data["lambda_n"] + tangent_W[0] * data["lambda_t"],
                         normal_W[1] * data["lambda_n"] + tangent_W[1] * data["lambda_t"])
                fx, fy = fx + force[0], fy + force[1]
                torque += _cross((point[0] - x, point[1] - y), force)
            self.expect(k, "force_balance", math.hypot(fx, fy) / self.F, f"{bname}: net force ({fx:.3g}, {fy:.3g}) N")
            if body.get("motion", "planar") != "slide_x":
                self.expect(k, "torque_balance", abs(torque) / (self.F * self.L), f"{bname}: net torque {torque:.3g} N·m")

    def check_steps(self, k: int) -> None:
        for bname, body in self.bodies.items():
            (x0, y0, t0), (x1, y1, t1) = self.pose(k - 1, bname), self.pose(k, bname)
            step = float(self.task["max_body_step"])
            self.expect(k, "step_limits", (max(abs(x1 - x0), abs(y1 - y0)) - step) / self.L, f"{bname} moves more than {step} m")
            turn = abs(math.remainder(t1 - t0, 2 * math.pi))
            self.expect(k, "step_limits", turn - float(self.task["max_rotation_step"]), f"{bname} turns {turn:.3g} rad")
            x_s, y_s, t_s = body["pose"]
            if body.get("motion", "planar") == "slide_x":
                self.expect(k, "step_limits", abs(y1 - y_s) / self.L + abs(t1 - t_s), f"{bname} may only slide along x")
            if body.get("motion", "planar") == "translate":
                self.expect(k, "step_limits", abs(math.remainder(t1 - t_s, 2 * math.pi)), f"{bname} may not turn")
        for fname, finger in self.fingers.items():
            if finger.get("type") == "link":
                turn = abs(math.remainder(self.joint_angle(k, fname) - self.joint_angle(k - 1, fname), 2 * math.pi))
                self.expect(k, "step_limits", turn - float(finger["max_joint_step"]), f"{fname}'s joint turns {turn:.3g} rad")
                continue
            p0, p1 = self.steps[k - 1]["fingers"][fname], self.steps[k]["fingers"][fname]
            move = max(abs(p1[0] - p0[0]), abs(p1[1] - p0[1]))
            self.expect(k, "step_limits", (move - finger["max_step"]) / self.L, f"{fname} moves {move:.3g} m in one step")
            if finger.get("motion", "planar") == "slide_x":
                self.expect(k, "step_limits", abs(p1[1] - finger["position"][1]) / self.L, f"{fname} may only slide along x")


def check_plan(plan: Mapping[str, Any]) -> list[Violation]:
    """Every violated check of a plan dictionary (empty: the plan is valid)."""
    try:
        return _Checker(plan).run()
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        return [Violation(None, "format", f"malformed plan: {type(exc).__name__}: {exc}", math.inf)]


def check_plan_file(path: str | Path) -> list[Violation]:
    """Check a ``contactplan.implicit.plan/1`` file (see :func:`check_plan`).

    Raises:
        InputError: the file cannot be read or has another format.
    """
    from contactplan.implicit.plan_io import read_plan

    return check_plan(read_plan(path))
