"""The whole trajectory of a :class:`~contactplan.implicit.system.Task` as one QCQP.

Non-dimensional variables (lengths / L, forces / F = m·g, one time step = 1) at every knot
k = 0 … N−1; knot 0 is the given start, so its pose and finger positions are constants
and only its contact forces are variables. Per knot:

* box pose p_WB = (x, y) and (c, s) = (cos θ, sin θ) with c² + s² = 1 (family "so2"),
  and the rotation step c_k c_{k−1} + s_k s_{k−1} ≥ cos Δθ_max;
* finger position p_WF (world) and, for a finger touching a rotating box, its body-frame
  coordinates p_BF with p_WF = p_WB + R(c, s) p_BF (family "rotation");
* for every contact: λ_n, and if μ > 0 the cone components λ_f = (λ_f⁺, λ_f⁻) and γ,
  with the complementarity constraints of :mod:`~contactplan.implicit.complementarity`.

Signed distances are exact and affine in the variables: a table contact at body point r
has φ = y + s r_x + c r_y; a finger against face (n_B, d) has φ = n_Bᵀ p_BF − d.
Quasi-static equilibrium of every box at every knot (forces at knot k, configuration of
knot k):

    Σ_j F_W,j + (0, −m g / F) = 0   (finger forces R(c, s)(−n_B λ_n + t_B λ_t): "rotation")
    Σ_j τ_j = 0                     (arm × force: "torque"; not for ``slide_x`` boxes)

with the finger torque −(d λ_t + τ λ_n) (τ = t_Bᵀ p_BF, exact when λ ≠ 0 since then
φ = 0) and the table torque (R r) × (λ_t, λ_n). Backward Euler: the relative velocity at
knot k is the difference of knot k and k−1 positions. The cost is the quadratic of
:class:`~contactplan.implicit.system.Costs`.

Variables are grouped per knot so that every constraint and cost lies inside one group
of two consecutive knots: the band-sparse relaxation uses those pairs as PSD blocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contactplan.implicit.complementarity import (
    ComplementarityPair,
    Pattern,
    add_complementarity,
    add_constraint,
    add_equality,
    add_nonnegative,
    as_expression,
    friction_pairs,
    normal_pairs,
)
from contactplan.implicit.bounds import heading_arcs, joint_arcs
from contactplan.implicit.link import LinkFinger
from contactplan.implicit.system import FACE_NORMALS, CORNERS, FingerContact, TableContact, Task
from contactplan.implicit.knots import BodyKnot, ContactKnot, Knot, dot as _dot, pose_xy
from contactplan.implicit.linearize import Linearizer, Tightening
from contactplan.implicit.trajectory import ContactTrajectory, Trajectory


@dataclass
class Transcription:
    """The QCQP of a task, with what is needed to read a solution back.

    Attributes:
        task: the task.
        prog: pydrake ``MathematicalProgram`` (linear/quadratic costs and constraints).
        knots: symbolic quantities per knot.
        pairs: every complementarity pair (for pattern rounding and residuals).
    """

    task: Task
    prog: object
    knots: list[Knot]
    pairs: list[ComplementarityPair]

    @property
    def variable_groups(self) -> list[list]:
        """The PSD groups of the band-sparse relaxation.

        One group per pair of consecutive knots (k, k+1), k = 0 … N−2, holding every
        variable of knot k+1 and the *interface* variables of knot k (pose, finger
        positions): all that the constraints and costs coupling the two knots touch.
        The forces of knot k live in the previous pair's group; those of knot 0 (the
        fixed start, whose interface is empty) form a group of their own, as they only
        meet each other. Every constraint and cost lies inside one group, and the blocks
        are smaller than full two-knot blocks (an SDP solve costs ~ Σ (block size)⁶).
        """
        groups = [self.knots[0].variables] if self.knots[0].variables else []
        return groups + [self.knots[k].interface + self.knots[k + 1].variables for k in range(len(self.knots) - 1)]

    def evaluator(self, values: np.ndarray):
        """Return f(expressions) → floats for decision-variable values ``values``
        (ordered as ``prog.decision_variables()``)."""
        from pydrake.symbolic import Evaluate

        env = dict(zip(self.prog.decision_variables(), np.asarray(values, dtype=float)))

        def evaluate(exprs) -> np.ndarray:
            arr = np.asarray(exprs, dtype=object)
            flat = np.array([as_expression(e) for e in arr.ravel()], dtype=object)
            if flat.size == 0:
                return np.zeros(arr.shape)
            return np.asarray(Evaluate(flat.reshape(-1, 1), env), dtype=float).reshape(arr.shape)

        return evaluate

    def trajectory(self, values: np.ndarray) -> Trajectory:
        """The SI trajectory at decision-variable values ``values``."""
        task = self.task
        length, force, dt = task.length_scale, task.force_scale, task.time_step
        evaluate = self.evaluator(values)
        poses, cos_sin, fingers = {}, {}, {}
        for body in task.bodies:
            raw = evaluate([[kn.bodies[body.name].x, kn.bodies[body.name].y, kn.bodies[body.name].c,
                             kn.bodies[body.name].s] for kn in self.knots])
            poses[body.name] = np.column_stack([raw[:, 0] * length, raw[:, 1] * length,
                                                np.arctan2(raw[:, 3], raw[:, 2])])
            cos_sin[body.name] = raw[:, 2:]
        for finger in task.fingers:
            fingers[finger.name] = evaluate([kn.fingers[finger.name] for kn in self.knots]) * length
        contacts = []
        for contact in task.contacts:
            rows = [kn.contacts[contact.name] for kn in self.knots]
            lam_f = evaluate([r.lambda_f for r in rows]) * force
            contacts.append(ContactTrajectory(
                name=contact.name,
                kind="finger" if isinstance(contact, FingerContact) else "table",
                body=contact.body,
                friction=contact.friction,
                lambda_n=evaluate([r.lambda_n for r in rows]) * force,
                lambda_t=lam_f[:, 0] - lam_f[:, 1],
                lambda_f=lam_f,
                gamma=evaluate([r.gamma for r in rows]) * length / dt,
                phi=evaluate([r.phi for r in rows]) * length,
                v_rel=evaluate([r.v_rel for r in rows]) * length / dt,
                point_W=evaluate([r.point_W for r in rows]) * length,
            ))
        return Trajectory(times=np.arange(len(self.knots)) * dt, body_poses=poses, body_cos_sin=cos_sin,
                          fingers=fingers, contacts=tuple(contacts))


class _Builder(Linearizer):
    """Writes the QCQP of one task (one method per family of constraints)."""

    def __init__(self, task: Task, pattern: Pattern | None, tolerance: float,
                 tightening: Tightening = Tightening()) -> None:
        from pydrake.solvers import MathematicalProgram

        self.task = task
        self.tightening = tightening
        self.arcs = {b.name: heading_arcs(task, b) for b in task.bodies}
        self.joints = {f.name: joint_arcs(task, f) for f in task.fingers if isinstance(f, LinkFinger)}
        self.pattern = pattern
        self.tolerance = tolerance
        self.prog = MathematicalProgram()
        self.length = task.length_scale
        self.force = task.force_scale
        self.knots: list[Knot] = []
        self.pairs: list[ComplementarityPair] = []
        self.chord = 2.0 * math.sin(0.5 * task.max_rotation_step)

    def variable(self, knot: Knot, name: str, lower: float, upper: float, interface: bool = False):
        """A new bounded variable of ``knot`` (``interface``: also used by knot k+1)."""
        var = self.prog.NewContinuousVariables(1, name)[0]
        self.prog.AddBoundingBoxConstraint(lower, upper, var)
        knot.variables.append(var)
        if interface:
            knot.interface.append(var)
        return var

    def build(self) -> Transcription:
        for k in range(self.task.horizon):
            knot = Knot()
            self.add_poses(knot, k)
            self.add_fingers(knot, k)
            self.add_contacts(knot, k)
            self.knots.append(knot)
            self.add_balance(knot, k)
            if k > 0:
                self.add_steps(k)
            self.add_cost(k)
        self.add_targets()
        return Transcription(self.task, self.prog, self.knots, self.pairs)

    def add_poses(self, knot: Knot, k: int) -> None:
        from pydrake.symbolic import Expression

        x_min, x_max, y_max = (v / self.length for v in self.task.workspace)
        for body in self.task.bodies:
            x0, y0, theta0 = body.pose
            start = BodyKnot(Expression(x0 / self.length), Expression(y0 / self.length),
                             Expression(math.cos(theta0)), Expression(math.sin(theta0)))
            if k == 0:
                knot.bodies[body.name] = start
                continue
            pose = BodyKnot(self.variable(knot, f"{body.name}.x[{k}]", x_min, x_max, True), start.y, start.c, start.s)
            if body.motion != "slide_x":
                pose.y = self.variable(knot, f"{body.name}.y[{k}]", 0.0, y_max, True)
            if body.motion == "planar":
                pose.c, pose.s = self.unit_vector(knot, f"{body.name}", k, self.arcs[body.name][k])
            if body.motion != "slide_x":
                touching = {c.point if isinstance(c.point, str) else None
                            for c in self.task.contacts if isinstance(c, TableContact) and c.body == body.name}
                for corner in CORNERS:
                    if corner not in touching:
                        height = pose.point(np.array(body.point(corner)) / self.length)[1]
                        add_nonnegative(self.prog, height, f"{body.name} corner {corner} above the table at knot {k}")
            knot.bodies[body.name] = pose

    def unit_vector(self, knot: Knot, name: str, k: int, arc) -> tuple:
        """(c, s) = (cos, sin) of an angle on ``arc`` at knot k: c² + s² = 1 ("so2") and, with
        ``heading_arcs``, the arc's box as bounds and its chord's half-plane as a row."""
        use = self.tightening.heading_arcs and arc.restricts
        c_range, s_range = (arc.cos_range(), arc.sin_range()) if use else ((-1.0, 1.0), (-1.0, 1.0))
        c = self.variable(knot, f"{name}.c[{k}]", *c_range, True)
        s = self.variable(knot, f"{name}.s[{k}]", *s_range, True)
        add_equality(self.prog, c * c + s * s - 1.0, "so2")
        if use:
            add_nonnegative(self.prog, math.cos(arc.middle) * c + math.sin(arc.middle) * s - math.cos(arc.half_width),
                            f"{name} arc at knot {k}")
        return c, s

    def add_fingers(self, knot: Knot, k: int) -> None:
        from pydrake.symbolic import Expression

        x_min, x_max, y_max = (v / self.length for v in self.task.workspace)
        for finger in self.task.fingers:
            px, py = (Expression(v / self.length) for v in finger.position)
            if isinstance(finger, LinkFinger):
                c, s = (math.cos(finger.angle), math.sin(finger.angle))
                if k > 0:
                    c, s = self.unit_vector(knot, finger.name, k, self.joints[finger.name][k])
                knot.joints[finger.name] = (c, s)
                l = finger.length / self.length
                px, py = finger.base[0] / self.length + l * c, finger.base[1] / self.length + l * s
                if k > 0:
                    add_constraint(self.prog, px, x_min, x_max, f"{finger.name} tip in the workspace at knot {k}")
                    add_constraint(self.prog, py, 0.0, y_max, f"{finger.name} tip above the table at knot {k}")
                knot.fingers[finger.name] = np.array([as_expression(px), as_expression(py)], dtype=object)
                continue
            if k > 0:
                px = self.variable(knot, f"{finger.name}.x[{k}]", x_min, x_max, True)
                if finger.motion == "planar":
                    py = self.variable(knot, f"{finger.name}.y[{k}]", 0.0, y_max, True)
            knot.fingers[finger.name] = np.array([px, py], dtype=object)

    def add_contacts(self, knot: Knot, k: int) -> None:
        task = self.task
        span = math.hypot(task.workspace[1] - task.workspace[0], task.workspace[2]) / self.length
        for contact in task.contacts:
            body = task.body(contact.body)
            pose = knot.bodies[body.name]
            lam_n = self.variable(knot, f"{contact.name}.lambda_n[{k}]", 0.0, task.max_force)
            if isinstance(contact, FingerContact):
                geometry = self.finger_geometry(knot, k, contact, span)
                gamma_max = 2.0 * body.face_half_length(contact.face) / self.length
            else:
                geometry = self.table_geometry(knot, pose, k, contact)
                r = np.array(body.point(contact.point)) / self.length
                gamma_max = task.max_body_step / self.length + math.sqrt(2.0) * self.chord * float(np.linalg.norm(r))
            phi, v_rel, to_world, arm_torque, point_W = geometry
            if contact.friction > 0.0:
                lam_f = np.array([self.variable(knot, f"{contact.name}.lambda_f{sign}[{k}]", 0.0, task.max_force)
                                  for sign in "+-"], dtype=object)
                gamma = self.variable(knot, f"{contact.name}.gamma[{k}]", 0.0, gamma_max)
                pairs = friction_pairs(contact.name, k, contact.friction, lam_n, lam_f, gamma, v_rel)
            else:
                lam_f, gamma, pairs = np.array([0.0, 0.0], dtype=object), 0.0, []
            pairs = normal_pairs(contact.name, k, phi, lam_n) + pairs
            for pair in pairs:
                add_complementarity(self.prog, pair, self.pattern, self.tolerance)
            self.pairs.extend(pairs)
            if isinstance(contact, TableContact) and contact.no_slip and k > 0:
                add_equality(self.prog, v_rel, f"{contact.name} does not slide")
            lam_t = lam_f[0] - lam_f[1]
            knot.contacts[contact.name] = ContactKnot(
                lambda_n=lam_n, lambda_f=lam_f, gamma=gamma, phi=phi, v_rel=v_rel,
                force_W=to_world(lam_n, lam_t), torque=arm_torque(lam_n, lam_t), point_W=point_W)

    def finger_geometry(self, knot: Knot, k: int, contact: FingerContact, span: float):
        """φ, v_rel, force map, torque map and contact point of a finger on a face."""
        body = self.task.body(contact.body)
        pose = knot.bodies[body.name]
        p_WF = knot.fingers[contact.finger]
        n_B = FACE_NORMALS[contact.face]
        t_B = (n_B[1], -n_B[0])
        d = body.face_offset(contact.face) / self.length
        if k == 0 or body.motion != "planar":
            dx, dy = p_WF[0] - pose.x, p_WF[1] - pose.y
            p_BF = np.array([pose.c * dx + pose.s * dy, -pose.s * dx + pose.c * dy], dtype=object)
        else:
            # p_BF = n_B (d + φ) + t_B τ with 0 ≤ φ ≤ span and |τ| ≤ half the face
            half = body.face_half_length(contact.face) / self.length
            ranges = [sorted((n_B[i] * d, n_B[i] * (d + span))) for i in range(2)]
            ranges = [(lo - abs(t_B[i]) * half, hi + abs(t_B[i]) * half) for i, (lo, hi) in enumerate(ranges)]
            p_BF = np.array([self.variable(knot, f"{contact.finger}.in_{body.name}.{axis}[{k}]", lo, hi, True)
                             for axis, (lo, hi) in zip("xy", ranges)], dtype=object)
            self.add_link(knot, k, contact, pose, p_WF, p_BF, math.hypot(d + span, half))
        knot.finger_in_body[contact.name] = p_BF
        phi = _dot(n_B, p_BF) - d
        tau = _dot(t_B, p_BF)
        half = body.face_half_length(contact.face) / self.length
        add_constraint(self.prog, phi, -np.inf, span, f"{contact.name} reach at knot {k}")
        add_constraint(self.prog, tau, -half, half, f"{contact.name} face extent at knot {k}")
        if k > 0:
            previous = self.knots[k - 1].finger_in_body[contact.name]
            v_rel = -(tau - _dot(t_B, previous))
        else:
            v_rel = 0.0

        norm = self.task.max_force * math.hypot(1.0, contact.friction)

        def to_world(lam_n, lam_t):
            # ‖F_B‖ ≤ √(1 + μ²) λ_n inside the friction cone
            return self.rotated(knot, k, body.name, pose, [-n_B[i] * lam_n + t_B[i] * lam_t for i in range(2)],
                                norm, f"{contact.name}.force_W", math.hypot(1.0, contact.friction) * lam_n)

        def arm_torque(lam_n, lam_t):
            return -(d * lam_t + tau * lam_n)

        return phi, v_rel, to_world, arm_torque, p_WF

    def add_link(self, knot: Knot, k: int, contact: FingerContact, pose: BodyKnot, p_WF, p_BF, reach: float) -> None:
        """p_WF = p_WB + R p_BF (:meth:`rotated`; ``reach`` bounds ‖p_BF‖)."""
        body = self.task.body(contact.body)
        n_B = FACE_NORMALS[contact.face]
        # ‖p_BF‖ ≤ |n_Bᵀ p_BF| + |t_Bᵀ p_BF| ≤ n_Bᵀ p_BF + half the face (in front of the face)
        bound = _dot(n_B, p_BF) + body.face_half_length(contact.face) / self.length
        arm = self.rotated(knot, k, contact.body, pose, p_BF, reach, f"{contact.finger}.link_{contact.body}",
                           bound, True)
        for i in range(2):
            family = "link" if self.linearized(knot, k, contact.body) else "rotation"
            add_equality(self.prog, p_WF[i] - pose_xy(pose)[i] - arm[i], family)

    def table_geometry(self, knot: Knot, pose: BodyKnot, k: int, contact: TableContact):
        """φ, v_rel, force map, torque map and contact point of a body point on the table."""
        body = self.task.body(contact.body)
        r = np.array(body.point(contact.point)) / self.length
        point = pose.point(r)
        if k > 0:
            v_rel = point[0] - self.knots[k - 1].bodies[body.name].point(r)[0]
        else:
            v_rel = 0.0
        arm = pose.rotate(r)

        def to_world(lam_n, lam_t):
            return np.array([lam_t, lam_n], dtype=object)

        def arm_torque(lam_n, lam_t):
            exact = arm[0] * lam_n - arm[1] * lam_t
            if body.motion != "planar" or not self.linearized(knot, k, body.name):
                return exact
            arc = self.arcs[body.name][k]
            middle = BodyKnot(0.0, 0.0, math.cos(arc.middle), math.sin(arc.middle)).rotate(r)
            # |((R − R̄) r) × λ_W| ≤ κ ‖r‖ ‖λ_W‖ ≤ κ ‖r‖ √(1 + μ²) λ_n
            scale = self.kappa(body.name, k) * float(np.linalg.norm(r)) * math.hypot(1.0, contact.friction)
            return self.correction(knot, k, f"{contact.name}.torque", exact, middle[0] * lam_n - middle[1] * lam_t,
                                   scale * self.task.max_force, scale * lam_n)

        return point[1], v_rel, to_world, arm_torque, point

    def add_balance(self, knot: Knot, k: int) -> None:
        for body in self.task.bodies:
            acting = [knot.contacts[c.name] for c in self.task.contacts if c.body == body.name]
            weight = body.mass * self.task.gravity / self.force
            fx = sum(c.force_W[0] for c in acting)
            fy = sum(c.force_W[1] for c in acting) - weight
            add_equality(self.prog, fx, "rotation")
            add_equality(self.prog, fy, "rotation")
            if body.motion != "slide_x":
                add_equality(self.prog, sum(c.torque for c in acting), "torque")

    def add_steps(self, k: int) -> None:
        """Per-step limits of bodies (position, rotation) and fingers (position)."""
        now, before = self.knots[k], self.knots[k - 1]
        step = self.task.max_body_step / self.length
        for body in self.task.bodies:
            a, b = now.bodies[body.name], before.bodies[body.name]
            self.bound(a.x - b.x, step, f"{body.name} step x at knot {k}")
            if body.motion != "slide_x":
                self.bound(a.y - b.y, step, f"{body.name} step y at knot {k}")
            if body.motion == "planar":
                self.bound(a.c - b.c, self.chord, f"{body.name} step cos at knot {k}")
                self.bound(a.s - b.s, self.chord, f"{body.name} step sin at knot {k}")
                add_constraint(self.prog, a.c * b.c + a.s * b.s, math.cos(self.task.max_rotation_step), np.inf,
                               "rotation step")
        for finger in self.task.fingers:
            if isinstance(finger, LinkFinger):
                (c, s), (c0, s0) = now.joints[finger.name], before.joints[finger.name]
                chord = 2.0 * math.sin(0.5 * finger.max_joint_step)
                self.bound(c - c0, chord, f"{finger.name} joint step cos at knot {k}")
                self.bound(s - s0, chord, f"{finger.name} joint step sin at knot {k}")
                add_constraint(self.prog, c * c0 + s * s0, math.cos(finger.max_joint_step), np.inf, "joint step")
                continue
            delta = [a - b for a, b in zip(now.fingers[finger.name], before.fingers[finger.name])]
            for axis, d in zip("xy", delta):
                self.bound(d, finger.max_step / self.length, f"{finger.name} step {axis} at knot {k}")

    def bound(self, expr, limit: float, what: str) -> None:
        add_constraint(self.prog, expr, -limit, limit, what)

    def add_cost(self, k: int) -> None:
        """w_f‖Δp_WF‖² + w_b(‖Δp_WB‖² + ‖Δ(c,s)‖²) + w_λ‖λ‖² + w_γ γ² of knot k."""
        from pydrake.symbolic import Expression

        costs = self.task.costs
        knot = self.knots[k]
        total = Expression(0.0)
        for contact in knot.contacts.values():
            total += costs.force * (contact.lambda_n ** 2 + contact.lambda_f[0] ** 2 + contact.lambda_f[1] ** 2)
            total += costs.slack * contact.gamma ** 2
        if k > 0:
            before = self.knots[k - 1]
            for name, p in knot.fingers.items():
                total += costs.finger_motion * sum((a - b) ** 2 for a, b in zip(p, before.fingers[name]))
            for name, pose in knot.bodies.items():
                old = before.bodies[name]
                total += costs.body_motion * ((pose.x - old.x) ** 2 + (pose.y - old.y) ** 2
                                              + (pose.c - old.c) ** 2 + (pose.s - old.s) ** 2)
        total = total.Expand()
        if not total.GetVariables().empty():
            self.prog.AddQuadraticCost(total, is_convex=True)

    def add_targets(self) -> None:
        last = self.knots[-1]
        for target in self.task.body_targets:
            pose = last.bodies[target.body]
            if target.x is not None:
                add_equality(self.prog, pose.x - target.x / self.length, f"target {target.body} x")
            if target.y is not None:
                add_equality(self.prog, pose.y - target.y / self.length, f"target {target.body} y")
            if target.theta is not None:
                add_equality(self.prog, pose.c - math.cos(target.theta), f"target {target.body} cos")
                add_equality(self.prog, pose.s - math.sin(target.theta), f"target {target.body} sin")
        for target in self.task.finger_targets:
            p = last.fingers[target.finger]
            for value, coordinate, axis in ((target.x, p[0], "x"), (target.y, p[1], "y")):
                if value is not None:
                    add_equality(self.prog, coordinate - value / self.length, f"target {target.finger} {axis}")


def build_transcription(
    task: Task, pattern: Pattern | None = None, complementarity_tolerance: float = 0.0,
    tightening: Tightening = Tightening(),
) -> Transcription:
    """The QCQP of ``task``.

    Args:
        pattern: replace the complementarity products by the linear equalities of the
            chosen sides (the fixed-pattern problem).
        complementarity_tolerance: ε > 0 relaxes every product to f·g ≤ ε (an NLP
            homotopy step; not a QCQP equality any more).

    Programs built from the same task declare their variables in the same order, so a
    solution vector of one is a warm start for another.
    """
    return _Builder(task, pattern, complementarity_tolerance, tightening).build()
