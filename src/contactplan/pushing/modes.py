"""Contact modes of planar pushing, each able to write its own program.

All quantities are non-dimensional: lengths in units of ρ = τ_max / f_max and forces
as rates λ with the time scale folded in (quasi-static, non-dimensional time). Per
knot k the slider state is p_k = p_WS/ρ, (c_k, s_k) = (cos θ_k, sin θ_k); the pusher
centre in the slider frame is q = p_SP/ρ. The port of a mode at a knot is the vector
(p_x, p_y, c, s, q_x, q_y) shared with the neighbouring mode; in the relaxed graph it is
followed by the ten second moments of the pose (:func:`pose_moments`), so that neighbours
agree on more than the mean pose.

**Face contact** (pusher sticking on face i, slider sliding on the table). With the
contact point r(a) = (v_i + a (v_{i+1} − v_i))/ρ, a ∈ [a_lo, a_hi], and the force
λ_k = λ_{n,k} (−n_i) + λ_{f,k} t_i in S, the ellipsoidal limit surface makes the body
twist equal to (λ_k, r × λ_k) in these units, so

    p_{k+1} − p_k = R(c_k, s_k) λ_k,             (bilinear: "dynamics")
    c_k s_{k+1} − s_k c_{k+1} = r(a) × λ_k,      (sin Δθ_k, bilinear: "torque")
    c_k² + s_k² = 1,                              ("so2")
    c_k c_{k+1} + s_k s_{k+1} ≥ cos Δθ_max,      (small rotations per step)
    λ_{n,k} ≥ 0,  |λ_{f,k}| ≤ μ λ_{n,k},  q = r(a) + (R/ρ) n_i (signed distance 0, Δq = 0).

Cost: Σ_k w_v mean_j ‖Δ p_{v_j,k}‖² + w_f ‖λ_k‖², plus the constant C of the mode.

**Non-collision** (slider at rest, pusher moving freely in a convex region R of S):
the pose is one constant (p, c, s) with c² + s² ≤ 1, the pusher knots q_k ∈ R, and the
cost Σ w_p ‖q_{k+1} − q_k‖² + w_d Σ_{interior k} 1/φ(q_k) with φ the distance to the
region's face line (1/φ ≤ t written as the rotated cone t φ ≥ 1). This program is
convex; it enters the graph without relaxation.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from contactplan.errors import InputError
from contactplan.pushing.config import CostConfig
from contactplan.pushing.geometry import rotation_matrix
from contactplan.pushing.regions import Region

PORT_SIZE = 6
POSE_MOMENT_PAIRS = tuple((i, j) for i in range(4) for j in range(i, 4))
"""Index pairs into (p_x, p_y, c, s) of the ten second moments of a slider pose."""


def _indefinite():
    from pydrake.solvers import QuadraticConstraint

    return QuadraticConstraint.HessianType.kIndefinite


def _constrain(prog, expr, lb: float, ub: float, description: str) -> None:
    """lb ≤ expr ≤ ub, added as linear or quadratic according to its degree.

    Constant expressions (all variables fixed) are dropped: they hold by construction.
    """
    from pydrake.symbolic import Expression, Polynomial

    e = expr if isinstance(expr, Expression) else Expression(expr)
    degree = Polynomial(e).TotalDegree()
    if degree == 0:
        return
    if degree == 1:
        binding = prog.AddLinearConstraint(e, lb, ub) if lb != ub else prog.AddLinearEqualityConstraint(e, lb)
    else:
        binding = prog.AddQuadraticConstraint(e, lb, ub, _indefinite())
    binding.evaluator().set_description(description)


def symbolic(method):
    """Run ``method`` with numpy's floating-point checks off.

    Arithmetic on object arrays of pydrake expressions trips numpy's "invalid value"
    check on flags raised inside Drake; nothing numeric is computed there.
    """

    @functools.wraps(method)
    def wrapper(*args, **kwargs):
        with np.errstate(invalid="ignore"):
            return method(*args, **kwargs)

    return wrapper


def _is_variable(x) -> bool:
    from pydrake.symbolic import Variable

    return isinstance(x, Variable)


def pose_moments(pose, moment) -> np.ndarray:
    """The second moments of the pose (p_x, p_y, c, s), in :data:`POSE_MOMENT_PAIRS` order.

    A known pose (numbers) gives the products; a variable one asks ``moment(u, v)`` for
    the variable standing for u·v in the relaxation.
    """
    return np.array(
        [moment(pose[i], pose[j]) if _is_variable(pose[i]) else float(pose[i]) * float(pose[j]) for i, j in POSE_MOMENT_PAIRS],
        dtype=object,
    )


@dataclass
class FaceVariables:
    p: np.ndarray
    c: np.ndarray
    s: np.ndarray
    lam: np.ndarray
    a: object

    def flat(self) -> np.ndarray:
        """The decision variables (fixed knots hold numbers and are skipped)."""
        every = np.concatenate([self.p.ravel(), self.c, self.s, self.lam.ravel(), [self.a]])
        return np.array([v for v in every if _is_variable(v)], dtype=object)


@dataclass
class FreeVariables:
    p: np.ndarray
    c: object
    s: object
    q: np.ndarray
    t: np.ndarray
    moments: np.ndarray | None = None

    def flat(self) -> np.ndarray:
        """The trajectory's decision variables (a fixed pose holds numbers and is
        skipped; the pose moments of the relaxed graph are not part of the trajectory)."""
        every = np.concatenate([self.p, [self.c, self.s], self.q.ravel(), self.t])
        return np.array([v for v in every if _is_variable(v)], dtype=object)


@dataclass(frozen=True)
class FaceContactMode:
    """Pusher in sticking contact with face ``face`` (see module docstring).

    Attributes:
        name: vertex name.
        face: face index on the slider outline.
        v0, v1: face endpoints in S, non-dimensional.
        normal: outward unit normal of the face in S.
        contact_range: [a_lo, a_hi] of admissible contact positions.
        radius: pusher radius, non-dimensional.
        mu: pusher/slider friction coefficient.
        vertices: slider vertices used in the displacement cost, non-dimensional.
        num_knots: knot points in the mode.
        half_workspace: bound on |p_x|, |p_y|, non-dimensional.
        max_force: bound on λ_n (largest translation per step), non-dimensional.
        max_rotation: largest rotation per step (rad).
        costs: cost weights.
        first_pose, last_pose: (p_x, p_y, c, s) when the slider pose at the first or
            last knot is known (the first contact starts at the start pose, the last
            ends at the goal). As linear equalities they are multiplied with every
            variable in the relaxation, and they keep flows that split at the vertex
            from starting or ending the push at different poses.
        integration: ``"euler"``: p_{k+1} − p_k = R_k λ_k (forward Euler); ``"trapezoidal"``:
            p_{k+1} − p_k = ½ (R_k + R_{k+1}) λ_k, the direction of the chord of a push
            with a force fixed in the slider frame (Euler's is off by half the turn).
        heading_arcs: (k, θ_mid, half-width) for each knot k whose heading is known to lie
            on the arc |θ_k − θ_mid| ≤ half-width: on SO(2) that is the chord's half-plane
            c_k cos θ_mid + s_k sin θ_mid ≥ cos(half-width), a linear row the relaxation
            multiplies with the others (one copy of the mode per arc of a disjunction).
    """

    name: str
    face: int
    v0: np.ndarray
    v1: np.ndarray
    normal: np.ndarray
    contact_range: tuple[float, float]
    radius: float
    mu: float
    vertices: np.ndarray
    num_knots: int
    half_workspace: float
    max_force: float
    max_rotation: float
    costs: CostConfig
    first_pose: tuple[float, float, float, float] | None = None
    last_pose: tuple[float, float, float, float] | None = None
    integration: str = "euler"
    heading_arcs: tuple[tuple[int, float, float], ...] = ()

    @property
    def tangent(self) -> np.ndarray:
        d = self.v1 - self.v0
        return d / np.linalg.norm(d)

    def contact_point(self, a):
        """r(a) = v0 + a (v1 − v0), the contact point in S (non-dimensional)."""
        return self.v0 + a * (self.v1 - self.v0)

    def pusher_position(self, a):
        """q = r(a) + R n: the pusher centre touching the face."""
        return self.contact_point(a) + self.radius * self.normal

    def force_in_slider_frame(self, lam) -> np.ndarray:
        """λ in S from its (normal, friction) components."""
        return -lam[0] * self.normal + lam[1] * self.tangent

    def _knot_pose(self, k: int):
        """The fixed (p_x, p_y, c, s) of knot k, or None if it is a decision variable."""
        if k == 0 and self.first_pose is not None:
            return self.first_pose
        if k == self.num_knots - 1 and self.last_pose is not None:
            return self.last_pose
        return None

    @symbolic
    def add_to(self, prog, redundant: bool = False) -> FaceVariables:
        """Add this mode's variables, constraints and costs to ``prog``.

        With ``redundant`` (Euler integration only), also add constraints implied by the
        others on SO(2) that tighten the relaxation: R_kᵀ (p_{k+1} − p_k) = λ_k and
        ‖p_{k+1} − p_k‖² = ‖λ_k‖² (under the trapezoidal rule both are of degree > 2).
        A knot with a known pose enters as constants, so every constraint touching it
        drops a degree: the relaxation then multiplies the (now linear) dynamics,
        torque and rotation-limit constraints of that step with all the others.
        """
        K = self.num_knots
        p = np.empty((K, 2), dtype=object)
        c = np.empty(K, dtype=object)
        s = np.empty(K, dtype=object)
        for k in range(K):
            pose = self._knot_pose(k)
            if pose is None:
                p[k] = prog.NewContinuousVariables(2, f"{self.name}_p{k}")
                c[k], s[k] = prog.NewContinuousVariables(2, f"{self.name}_cs{k}")
                prog.AddBoundingBoxConstraint(-self.half_workspace, self.half_workspace, p[k])
                prog.AddBoundingBoxConstraint(-1.0, 1.0, np.array([c[k], s[k]]))
                _constrain(prog, c[k] ** 2 + s[k] ** 2, 1.0, 1.0, "so2")
            else:
                p[k] = pose[:2]
                c[k], s[k] = pose[2], pose[3]
        for k, middle, half in self.heading_arcs:
            if self._knot_pose(k) is not None:
                raise InputError(f"mode {self.name}: a heading arc needs a free pose at knot {k}, not a fixed one")
            prog.AddLinearConstraint(math.cos(middle) * c[k] + math.sin(middle) * s[k] >= math.cos(half))
        lam = prog.NewContinuousVariables(K - 1, 2, f"{self.name}_lam")
        a = prog.NewContinuousVariables(1, f"{self.name}_a")[0]
        prog.AddBoundingBoxConstraint(self.contact_range[0], self.contact_range[1], a)
        # One binding per step: a bound enters the products of the band relaxation only
        # where all its variables lie in one block (knot pair).
        for k in range(K - 1):
            prog.AddBoundingBoxConstraint(0.0, self.max_force, lam[k, 0])
            prog.AddBoundingBoxConstraint(-self.mu * self.max_force, self.mu * self.max_force, lam[k, 1])
        r = self.contact_point(a)
        for k in range(K - 1):
            prog.AddLinearConstraint(lam[k, 1] <= self.mu * lam[k, 0])
            prog.AddLinearConstraint(-lam[k, 1] <= self.mu * lam[k, 0])
            f_S = self.force_in_slider_frame(lam[k])
            rotation = rotation_matrix(c[k], s[k])
            if self.integration == "trapezoidal":
                rotation = 0.5 * (rotation + rotation_matrix(c[k + 1], s[k + 1]))
            step = rotation @ f_S
            for d in range(2):
                _constrain(prog, p[k + 1, d] - p[k, d] - step[d], 0.0, 0.0, "dynamics")
            torque = r[0] * f_S[1] - r[1] * f_S[0]
            _constrain(prog, c[k] * s[k + 1] - s[k] * c[k + 1] - torque, 0.0, 0.0, "torque")
            if redundant and self.integration == "euler":
                self._add_redundant(prog, p, c, s, f_S, k)
            _constrain(prog, c[k] * c[k + 1] + s[k] * s[k + 1], math.cos(self.max_rotation), np.inf, "rotation")
            prog.AddQuadraticCost(self._step_cost(p, c, s, lam, k), is_convex=True)
        prog.AddLinearCost(self.costs.contact_cost)
        return FaceVariables(p, c, s, lam, a)

    @staticmethod
    def _add_redundant(prog, p, c, s, f_S, k) -> None:
        dp = np.array([p[k + 1, 0] - p[k, 0], p[k + 1, 1] - p[k, 1]])
        back = rotation_matrix(c[k], s[k]).T @ dp
        for d in range(2):
            _constrain(prog, back[d] - f_S[d], 0.0, 0.0, "redundant")
        norm_gap = dp[0] * dp[0] + dp[1] * dp[1] - f_S[0] * f_S[0] - f_S[1] * f_S[1]
        _constrain(prog, norm_gap, 0.0, 0.0, "redundant")

    def _step_cost(self, p, c, s, lam, k):
        dp = [p[k + 1, 0] - p[k, 0], p[k + 1, 1] - p[k, 1]]
        dc, ds = c[k + 1] - c[k], s[k + 1] - s[k]
        total = 0
        for v in self.vertices:
            dx = dp[0] + dc * v[0] - ds * v[1]
            dy = dp[1] + ds * v[0] + dc * v[1]
            total = total + dx * dx + dy * dy
        w = self.costs
        return w.w_vertex * total / len(self.vertices) + w.w_force * (lam[k, 0] ** 2 + lam[k, 1] ** 2)

    def localizable(self, v: FaceVariables) -> tuple[object, tuple[float, float]]:
        """The contact point a and its bounds [a_lo, a_hi], whose localizing matrices
        tighten the relaxation (:func:`contactplan.relax.localizing.localize_bounded`)."""
        return v.a, tuple(self.contact_range)

    def groups(self, v: FaceVariables) -> list[list]:
        """Band sparsity: the variables of each consecutive knot pair, plus a."""
        return [
            [
                x
                for x in (*v.p[k], v.c[k], v.s[k], *v.lam[k], *v.p[k + 1], v.c[k + 1], v.s[k + 1], v.a)
                if _is_variable(x)
            ]
            for k in range(self.num_knots - 1)
        ]

    def moment_ports(self, v: FaceVariables, relaxation) -> dict[str, np.ndarray]:
        """Second moments of the pose at the first and last knot, read off ``relaxation``."""
        ends = {"first": 0, "last": self.num_knots - 1}
        return {
            port: pose_moments((v.p[k, 0], v.p[k, 1], v.c[k], v.s[k]), relaxation.second_moment)
            for port, k in ends.items()
        }

    @symbolic
    def ports(self, v: FaceVariables) -> dict[str, np.ndarray]:
        q = self.pusher_position(v.a)
        return {
            "first": np.array([v.p[0, 0], v.p[0, 1], v.c[0], v.s[0], q[0], q[1]]),
            "last": np.array([v.p[-1, 0], v.p[-1, 1], v.c[-1], v.s[-1], q[0], q[1]]),
        }


@dataclass(frozen=True)
class NonCollisionMode:
    """Pusher moving freely in ``region`` while the slider rests (see module docstring).

    Attributes:
        name: vertex name.
        region: collision-free region (non-dimensional A q ≤ b); the pusher makes
            ``steps`` straight moves inside it, so it never touches the slider.
        steps: pusher steps.
        half_workspace: bound on |p_x|, |p_y|, non-dimensional.
        costs: cost weights.
        fixed_pose: (p_x, p_y, c, s) when the slider pose is known (the approach from
            the start or the retreat at the goal). Fixing it matters for the
            relaxation: a free pose could otherwise differ between the flows leaving
            the vertex, i.e. the slider could move "for free" while it rests.
    """

    name: str
    region: Region
    steps: int
    half_workspace: float
    costs: CostConfig
    fixed_pose: tuple[float, float, float, float] | None = None

    @property
    def num_knots(self) -> int:
        return self.steps + 1

    @symbolic
    def add_to(self, prog, moments: bool = False) -> FreeVariables:
        """Add this mode's variables, convex constraints and costs to ``prog``.

        With ``moments`` the pose y = (p_x, p_y, c, s) also gets its second moments Y
        (:data:`POSE_MOMENT_PAIRS`; products if the pose is known, else bounded
        variables with Y_cc + Y_ss = 1), so the relaxed graph can pass them on from one
        face mode to the next. The moment matrix [[Y, y], [yᵀ, 1]] ⪰ 0 is not imposed
        here: every path carries Y from a face mode, whose moment block imposes it, to
        a face mode or the target, and a flow through this vertex is a combination of
        such paths.
        """
        from pydrake.solvers import LorentzConeConstraint, RotatedLorentzConeConstraint

        K = self.num_knots
        q = prog.NewContinuousVariables(K, 2, f"{self.name}_q")
        t = prog.NewContinuousVariables(K - 2, f"{self.name}_t")
        W = self.half_workspace
        if self.fixed_pose is not None:
            # A known pose enters as numbers: no variables, no equality rows per copy.
            p = np.array(self.fixed_pose[:2], dtype=float)
            c, s = float(self.fixed_pose[2]), float(self.fixed_pose[3])
        else:
            p = prog.NewContinuousVariables(2, f"{self.name}_p")
            c, s = prog.NewContinuousVariables(2, f"{self.name}_cs")
            prog.AddBoundingBoxConstraint(-W, W, p)
            prog.AddBoundingBoxConstraint(-1.0, 1.0, np.array([c, s]))
            # c² + s² ≤ 1 as the cone ‖(c, s)‖ ≤ 1.
            prog.AddConstraint(
                LorentzConeConstraint(np.array([[0, 0], [1, 0], [0, 1.0]]), np.array([1.0, 0, 0])), [c, s]
            )
        pose = np.array([p[0], p[1], c, s], dtype=object)
        pose_moment_values = None
        if moments:
            pose_moment_values = pose_moments(pose, None) if self.fixed_pose is not None else self._add_pose_moments(prog, pose, W)
        region = self.region
        for k in range(K):
            prog.AddLinearConstraint(region.A, -np.inf * np.ones(len(region.b)), region.b, q[k])
        n, offset = region.distance_normal, region.distance_offset
        for j, tj in enumerate(t):
            # t φ(q) ≥ 1 with φ(q) = nᵀq − offset: the rotated cone (t, φ, 1).
            A_cone = np.array([[1.0, 0, 0], [0, n[0], n[1]], [0, 0, 0]])
            prog.AddConstraint(
                RotatedLorentzConeConstraint(A_cone, np.array([0.0, -offset, 1.0])), [tj, q[j + 1, 0], q[j + 1, 1]]
            )
        w = self.costs
        for k in range(K - 1):
            dx, dy = q[k + 1, 0] - q[k, 0], q[k + 1, 1] - q[k, 1]
            prog.AddQuadraticCost(w.w_pusher * (dx * dx + dy * dy), is_convex=True)
        if len(t):
            prog.AddLinearCost(w.w_distance * np.ones(len(t)), 0.0, t)
        return FreeVariables(p, c, s, q, t, pose_moment_values)

    @staticmethod
    def _add_pose_moments(prog, pose: np.ndarray, half_workspace: float) -> np.ndarray:
        Y = prog.NewContinuousVariables(len(POSE_MOMENT_PAIRS), "Y_pose")
        bound = np.array([half_workspace, half_workspace, 1.0, 1.0])
        for n, (i, j) in enumerate(POSE_MOMENT_PAIRS):
            prog.AddBoundingBoxConstraint(0.0 if i == j else -bound[i] * bound[j], bound[i] * bound[j], Y[n])
        at = {pair: n for n, pair in enumerate(POSE_MOMENT_PAIRS)}
        prog.AddLinearEqualityConstraint(Y[at[2, 2]] + Y[at[3, 3]] == 1.0)
        return Y

    @staticmethod
    def moment_ports(v: FreeVariables) -> dict[str, np.ndarray]:
        """The pose's second moments at both ends (the pose is constant in the mode)."""
        return {"first": v.moments, "last": v.moments}

    def ports(self, v: FreeVariables) -> dict[str, np.ndarray]:
        head = [v.p[0], v.p[1], v.c, v.s]
        return {
            "first": np.array(head + [v.q[0, 0], v.q[0, 1]]),
            "last": np.array(head + [v.q[-1, 0], v.q[-1, 1]]),
        }
