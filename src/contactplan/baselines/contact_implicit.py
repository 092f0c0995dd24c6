"""Baseline: contact-implicit direct trajectory optimization of the pushing problem.

The comparison method of the RSS 2024 paper: one non-convex program over a fixed number
N of knots, with the contact modes left implicit in complementarity constraints, solved
by a local NLP solver (SNOPT, IPOPT as fallback) from a straight-line initial guess. No
graph, no relaxation, no lower bound.

Units and scaling are those of :mod:`contactplan.pushing.modes`: lengths in units of
ρ = τ_max / f_max, forces as non-dimensional rates λ (the ellipsoidal limit surface
makes the body twist equal to (λ, r × λ), so the proportionality constant κ of the
quasi-static law is folded into λ; the physical force F = f_max R λ / ‖(λ, r × λ)‖ is
recovered afterwards and lies on the limit surface by construction).

**Variables**, knot k = 0 … N−1 (interval k joins knots k and k+1):

* slider pose p_k = p_WS/ρ, (c_k, s_k) = (cos θ_k, sin θ_k) with c_k² + s_k² = 1;
* pusher centre in the world u_k = p_WP/ρ and in the slider frame q_k = p_SP/ρ, tied by
  R(c_k, s_k) q_k = u_k − p_k (bilinear);
* per interval and per face i of the outline the pusher force on face i in S,
  λ_{k,i} = λ^n_{k,i} (−n_i) + λ^t_{k,i} t_i (normal and tangential components);
* per interval and per convex part P a face selector w_{k,P} in the simplex.

**Constraints**, with φ_i(q) = n_iᵀ(q − v_i) − R the distance of the disk centre to the
line of face i minus the radius, τ_i(q) = t_iᵀ(q − v_i) its coordinate along the face and
f_k = Σ_i λ_{k,i}:

* quasi-static dynamics: p_{k+1} − p_k = R(c_k, s_k) f_k and
  c_k s_{k+1} − s_k c_{k+1} (= sin Δθ_k) = Σ_i (q_k − R n_i) × λ_{k,i};
  c_k c_{k+1} + s_k s_{k+1} ≥ cos Δθ_max (as in the planner);
* sticking friction cone: 0 ≤ λ^n_{k,i} ≤ λ_max, |λ^t_{k,i}| ≤ μ λ^n_{k,i};
* contact complementarity: λ^n_{k,i} φ_i(q_k) = 0, and the contact point on the face
  segment: λ^n_{k,i} (τ_i(q_k) − a_lo L_i) ≥ 0, λ^n_{k,i} (a_hi L_i − τ_i(q_k)) ≥ 0
  ([a_lo, a_hi] from :func:`contactplan.pushing.regions.contact_range`);
* sticking: (Σ_i λ^n_{k,i}) (q_{k+1} − q_k) = 0;
* non-penetration of every convex part P, at every knot and along every interval:
  Σ_j w_{k,P,j} φ_{P,j}(q_k) ≥ 0 and Σ_j w_{k,P,j} φ_{P,j}(q_{k+1}) ≥ 0, Σ_j w_{k,P,j} = 1,
  w ≥ 0. Because Σ_j w_j φ_j ≤ max_j φ_j this implies max_j φ_{P,j} ≥ 0 (the disk is
  outside the part; the same conservative half-plane test as the planner's collision-free
  regions), and because it is affine in q for fixed w it also holds on the straight
  segment between the two knots (what the checker samples while the slider rests).
  Conversely two knots in front of one common face satisfy it with w one-hot, and a
  fractional w also admits segments that pass a corner (certified by a combination of
  two face constraints). This works for convex sliders and for the T (one selector per
  convex part; contact faces are faces of the outline).
* boundary: knot 0 at the start pose / pusher start, knot N−1 at the goal pose / pusher
  goal; |p| within the workspace, |q| within the planner's region box.

**Cost** (the planner's mode costs without the per-contact constant and the 1/φ term):
Σ_k w_v mean_j ‖Δ v_{j,k}‖² + w_f ‖f_k‖² + w_p ‖q_{k+1} − q_k‖², v_j the slider vertices
in W (non-dimensional), q the pusher in S (so the pusher pays only when it moves
relative to the slider, as in the planner's non-collision modes).

**Initial guess**: the straight line of :func:`~contactplan.baselines.guess.straight_line_guess`
(the "naive initial guess" of the comparison).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from contactplan.errors import InputError
from contactplan.pushing.checker import check_plan
from contactplan.pushing.geometry import rotation, rotation_matrix
from contactplan.pushing.modes import symbolic
from contactplan.pushing.plan import problem_header
from contactplan.pushing.problem import PushingProblem
from contactplan.baselines.guess import straight_line_guess
from contactplan.pushing.regions import contact_range
from contactplan.pushing.validation import integer_at_least, one_of, positive
from contactplan.relax.nlp import NLP_SOLVERS, NlpOptions, NlpResult, NlpStatus, solve_in_order

log = logging.getLogger(__name__)

_ZERO_RATE = 1e-6
"""A non-dimensional force rate ‖f_k‖ below this counts as no push (slider moves < 1e-6 ρ)."""


@dataclass(frozen=True)
class BaselineOptions:
    """Options of the contact-implicit baseline.

    Attributes:
        num_knots: number N of knot points (≥ 3).
        solver: ``"snopt"`` (default; IPOPT is tried if it fails) or ``"ipopt"`` (then
            SNOPT is the fallback).
        fallback: whether to try the other solver when the first one fails.
        major_iterations: SNOPT major iteration limit / IPOPT iteration limit.
        time_limit_s: IPOPT wall-clock limit (s); SNOPT is bounded by its iteration limits only.
        feasibility_tolerance: SNOPT major feasibility tolerance / IPOPT constraint
            violation tolerance (non-dimensional).
    """

    num_knots: int = 25
    solver: str = "snopt"
    fallback: bool = True
    major_iterations: int = 2000
    time_limit_s: float = 300.0
    feasibility_tolerance: float = 1e-8

    def __post_init__(self) -> None:
        integer_at_least("BaselineOptions", "num_knots", self.num_knots, 3)
        one_of("BaselineOptions", "solver", self.solver, NLP_SOLVERS)
        integer_at_least("BaselineOptions", "major_iterations", self.major_iterations, 1)
        for name in ("time_limit_s", "feasibility_tolerance"):
            positive("BaselineOptions", name, getattr(self, name))

    def nlp_options(self) -> NlpOptions:
        """The local solvers' settings (SNOPT: the feasibility tolerance, optimality 1e-6, the
        iteration limits; IPOPT: tol 1e-8, the feasibility tolerance, the limits)."""
        return NlpOptions(
            snopt_feasibility_tolerance=self.feasibility_tolerance,
            snopt_optimality_tolerance=1e-6,
            snopt_major_iterations=self.major_iterations,
            snopt_iterations=50 * self.major_iterations,
            ipopt_tolerance=1e-8,
            ipopt_constraint_tolerance=self.feasibility_tolerance,
            ipopt_max_iterations=self.major_iterations,
            ipopt_time_limit_s=self.time_limit_s,
        )


@dataclass(frozen=True)
class BaselineResult:
    """Outcome of the baseline on one problem.

    Attributes:
        success: the NLP solver reported success AND the plan passes :func:`check_plan`.
        solver_success: the NLP solver reported success.
        solver: name of the solver whose result is returned.
        status: its status.
        cost: objective value of the baseline program (its own definition; inf on failure).
        document: the plan (``contactplan.pushing.plan/1``; ``lower_bound``, ``cost`` and
            ``gap`` null: the objective, which has no contact constant and no distance term,
            is ``stats["objective"]``), built from the solver's last iterate even on failure.
        violations: the checker's violations of ``document`` (messages).
        times: {"build", "solve", "total"} in seconds.
        attempts: [(solver, status, seconds)] of every solver run.
    """

    success: bool
    solver_success: bool
    solver: str
    status: str
    cost: float
    document: dict = field(repr=False)
    violations: list[str] = field(default_factory=list)
    times: dict[str, float] = field(default_factory=dict)
    attempts: list[tuple[str, str, float]] = field(default_factory=list)


# ------------------------------------------------------------------------ geometry


@dataclass(frozen=True)
class _Face:
    """Face i of a polygon, non-dimensional: endpoints, unit normal and tangent, length."""

    index: int
    v0: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    length: float

    def phi(self, q, radius: float):
        """n_iᵀ(q − v_i) − R."""
        return self.normal @ (q - self.v0) - radius

    def along(self, q):
        """t_iᵀ(q − v_i)."""
        return self.tangent @ (q - self.v0)


def _faces(vertices: np.ndarray) -> list[_Face]:
    faces = []
    for i, a in enumerate(vertices):
        b = vertices[(i + 1) % len(vertices)]
        d = b - a
        length = float(np.linalg.norm(d))
        t = d / length
        faces.append(_Face(i, a, np.array([t[1], -t[0]]), t, length))
    return faces


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


@dataclass
class _Variables:
    p: np.ndarray  # (N, 2)
    c: np.ndarray  # (N,)
    s: np.ndarray  # (N,)
    u: np.ndarray  # (N, 2) pusher in W
    q: np.ndarray  # (N, 2) pusher in S
    lam_n: np.ndarray  # (N-1, F)
    lam_t: np.ndarray  # (N-1, F)
    w: list[np.ndarray]  # per part: (N-1, n_P)


class _Transcription:
    """The non-dimensional program of the module docstring for one problem."""

    @symbolic
    def __init__(self, problem: PushingProblem, options: BaselineOptions) -> None:
        from pydrake.solvers import MathematicalProgram

        self.problem, self.options = problem, options
        cfg, rho = problem.config, problem.rho
        self.rho = rho
        self.radius = cfg.physics.pusher_radius_m / rho
        self.mu = cfg.physics.friction_pusher
        self.outline = problem.slider.outline / rho
        all_faces = _faces(self.outline)
        spans = {f.index: contact_range(problem.slider, f.index, cfg.physics.pusher_radius_m, cfg.model.contact_margin_m) for f in all_faces}
        self.faces = [f for f in all_faces if spans[f.index] is not None]
        if not self.faces:
            raise InputError(f"no face of slider {problem.slider.name!r} can be touched by the pusher.")
        self.spans = {f.index: spans[f.index] for f in self.faces}
        self.parts = [_faces(part / rho) for part in problem.slider.parts]
        self.prog = MathematicalProgram()
        self.vars = self._add_variables()
        self._add_constraints()
        self._add_costs()

    # ---------------------------------------------------------------- program
    def _add_variables(self) -> _Variables:
        prog, N, F = self.prog, self.options.num_knots, len(self.faces)
        return _Variables(
            p=prog.NewContinuousVariables(N, 2, "p"),
            c=prog.NewContinuousVariables(N, "c"),
            s=prog.NewContinuousVariables(N, "s"),
            u=prog.NewContinuousVariables(N, 2, "u"),
            q=prog.NewContinuousVariables(N, 2, "q"),
            lam_n=prog.NewContinuousVariables(N - 1, F, "lam_n"),
            lam_t=prog.NewContinuousVariables(N - 1, F, "lam_t"),
            w=[prog.NewContinuousVariables(N - 1, len(part), f"w{k}") for k, part in enumerate(self.parts)],
        )

    def force(self, v: _Variables, k: int, i: int | None = None):
        """λ_{k,i} in S (or f_k = Σ_i λ_{k,i} when i is None)."""
        idx = range(len(self.faces)) if i is None else [i]
        return sum(-v.lam_n[k, j] * self.faces[j].normal + v.lam_t[k, j] * self.faces[j].tangent for j in idx)

    def _add_constraints(self) -> None:
        prog, v, pb = self.prog, self.vars, self.problem
        cfg, rho, N = pb.config, self.rho, self.options.num_knots
        half_ws = 0.5 * cfg.model.workspace_m / rho
        q_box = pb.region_half_side_m / rho
        max_force = cfg.model.max_step_translation_m / rho
        prog.AddBoundingBoxConstraint(-half_ws, half_ws, v.p.ravel())
        prog.AddBoundingBoxConstraint(-1.0, 1.0, np.concatenate([v.c, v.s]))
        prog.AddBoundingBoxConstraint(-q_box, q_box, v.q.ravel())
        prog.AddBoundingBoxConstraint(-(half_ws + q_box), half_ws + q_box, v.u.ravel())
        prog.AddBoundingBoxConstraint(0.0, max_force, v.lam_n.ravel())
        prog.AddBoundingBoxConstraint(-self.mu * max_force, self.mu * max_force, v.lam_t.ravel())
        for w in v.w:
            prog.AddBoundingBoxConstraint(0.0, 1.0, w.ravel())
        # Boundary conditions.
        for k, pose, pusher in ((0, pb.start, pb.pusher_start), (N - 1, pb.goal, pb.pusher_goal)):
            prog.AddBoundingBoxConstraint(pose[:2] / rho, pose[:2] / rho, v.p[k])
            prog.AddBoundingBoxConstraint(math.cos(pose[2]), math.cos(pose[2]), v.c[k])
            prog.AddBoundingBoxConstraint(math.sin(pose[2]), math.sin(pose[2]), v.s[k])
            prog.AddBoundingBoxConstraint(pusher / rho, pusher / rho, v.u[k])
        for k in range(N):
            prog.AddConstraint(v.c[k] ** 2 + v.s[k] ** 2 == 1.0)
            frame = rotation_matrix(v.c[k], v.s[k]) @ v.q[k] - (v.u[k] - v.p[k])
            for d in range(2):
                prog.AddConstraint(frame[d] == 0.0)
        cos_max = math.cos(cfg.model.max_step_rotation_rad)
        for k in range(N - 1):
            self._add_interval(k, cos_max)

    def _add_interval(self, k: int, cos_max: float) -> None:
        prog, v, R = self.prog, self.vars, self.radius
        f = self.force(v, k)
        step = rotation_matrix(v.c[k], v.s[k]) @ f
        for d in range(2):
            prog.AddConstraint(v.p[k + 1, d] - v.p[k, d] - step[d] == 0.0)
        torque = sum(_cross(v.q[k] - R * face.normal, self.force(v, k, j)) for j, face in enumerate(self.faces))
        prog.AddConstraint(v.c[k] * v.s[k + 1] - v.s[k] * v.c[k + 1] - torque == 0.0)
        prog.AddConstraint(v.c[k] * v.c[k + 1] + v.s[k] * v.s[k + 1] >= cos_max)
        for j, face in enumerate(self.faces):
            ln, lt = v.lam_n[k, j], v.lam_t[k, j]
            prog.AddLinearConstraint(lt - self.mu * ln <= 0.0)
            prog.AddLinearConstraint(-lt - self.mu * ln <= 0.0)
            prog.AddConstraint(ln * face.phi(v.q[k], R) == 0.0)
            lo, hi = self.spans[face.index]
            along = face.along(v.q[k])
            prog.AddConstraint(ln * (along - lo * face.length) >= 0.0)
            prog.AddConstraint(ln * (hi * face.length - along) >= 0.0)
        total_normal = sum(v.lam_n[k, j] for j in range(len(self.faces)))
        for d in range(2):
            prog.AddConstraint(total_normal * (v.q[k + 1, d] - v.q[k, d]) == 0.0)
        for part, w in zip(self.parts, v.w):
            prog.AddLinearEqualityConstraint(np.ones((1, len(part))), np.array([1.0]), w[k])
            for knot in (k, k + 1):
                prog.AddConstraint(sum(w[k, j] * face.phi(v.q[knot], R) for j, face in enumerate(part)) >= 0.0)

    def _add_costs(self) -> None:
        prog, v, w = self.prog, self.vars, self.problem.config.costs
        for k in range(self.options.num_knots - 1):
            dp = v.p[k + 1] - v.p[k]
            dc, ds = v.c[k + 1] - v.c[k], v.s[k + 1] - v.s[k]
            vertex = 0
            for x in self.outline:
                dx = dp[0] + dc * x[0] - ds * x[1]
                dy = dp[1] + ds * x[0] + dc * x[1]
                vertex = vertex + dx * dx + dy * dy
            f = self.force(v, k)
            dq = v.q[k + 1] - v.q[k]
            expr = (
                w.w_vertex * vertex / len(self.outline)
                + w.w_force * (f[0] * f[0] + f[1] * f[1])
                + w.w_pusher * (dq[0] * dq[0] + dq[1] * dq[1])
            )
            prog.AddQuadraticCost(expr, is_convex=True)

    # ----------------------------------------------------------- initial guess
    def guess(self) -> np.ndarray:
        """The straight-line initial guess (module docstring) as a vector for the program."""
        g = straight_line_guess(self.problem, self.options.num_knots)
        v, prog = self.vars, self.prog
        x0 = np.zeros(prog.num_vars())

        def put(variables, values):
            x0[prog.FindDecisionVariableIndices(np.ravel(variables))] = np.ravel(values)

        rho = self.rho
        poses = g["slider"]
        put(v.p, poses[:, :2] / rho)
        put(v.c, np.cos(poses[:, 2]))
        put(v.s, np.sin(poses[:, 2]))
        put(v.u, g["pusher"] / rho)
        q = np.array([rotation(th).T @ (u - pose[:2]) for pose, u, th in zip(poses, g["pusher"], poses[:, 2])]) / rho
        put(v.q, q)
        face_pos = next(j for j, f in enumerate(self.faces) if f.index == g["face"]) if g["face"] in self.spans else None
        lam_n = np.zeros((len(poses) - 1, len(self.faces)))
        lam_t = np.zeros_like(lam_n)
        if face_pos is not None:
            face = self.faces[face_pos]
            for k in g["push_intervals"]:
                body = rotation(poses[k, 2]).T @ (poses[k + 1, :2] - poses[k, :2]) / rho
                lam_n[k, face_pos] = max(0.0, float(-face.normal @ body))
                lam_t[k, face_pos] = float(np.clip(face.tangent @ body, -self.mu * lam_n[k, face_pos], self.mu * lam_n[k, face_pos]))
        put(v.lam_n, lam_n)
        put(v.lam_t, lam_t)
        for part, w in zip(self.parts, v.w):
            values = np.zeros((len(poses) - 1, len(part)))
            for k in range(len(poses) - 1):
                values[k, int(np.argmax([f.phi(q[k], self.radius) for f in part]))] = 1.0
            put(w, values)
        return x0


def solve_baseline(problem: PushingProblem, options: BaselineOptions = BaselineOptions()) -> BaselineResult:
    """Run the contact-implicit baseline on ``problem`` (see module docstring).

    Never raises for a solver failure: the result says what happened and carries the
    plan of the last iterate (for inspection); ``success`` requires the solver's success
    and a plan that passes the independent checker.

    Raises:
        InputError: neither SNOPT nor IPOPT is available.
    """
    t0 = time.perf_counter()
    tr = _Transcription(problem, options)
    x0 = tr.guess()
    t_build = time.perf_counter() - t0
    order = [options.solver] + ([s for s in NLP_SOLVERS if s != options.solver] if options.fallback else [])
    checked: dict[int, tuple[dict, list[str]]] = {}

    def done(result: NlpResult) -> bool:
        document = plan_document(tr, result.x)
        violations = [f"{v.check}@{v.knot}: {v.message}" for v in check_plan(document)]
        checked[id(result)] = (document, violations)
        return result.success and not violations

    attempts = solve_in_order(tr.prog, x0, order, lambda name, previous: options.nlp_options(), done)
    ran = [a for a in attempts if a.status is not NlpStatus.NOT_SOLVED]
    if not ran:
        raise InputError("neither SNOPT nor IPOPT is available in this Drake build.")
    result = ran[-1]
    document, violations = checked[id(result)]
    records = [(a.solver, a.detail if a.status is not NlpStatus.NOT_SOLVED else "unavailable", a.solve_time_s) for a in attempts]
    times = {"build": t_build, "solve": sum(a.solve_time_s for a in attempts), "total": time.perf_counter() - t0}
    document["stats"] = {
        "method": "contact_implicit_baseline",
        "objective": result.cost if result.success else None,
        "times": times,
        "solver": result.solver,
        "status": result.detail,
        "attempts": [list(a) for a in records],
        "checker_violations": len(violations),
        "problem_size": {
            "knots": options.num_knots,
            "variables": int(tr.prog.num_vars()),
            "constraints": int(len(tr.prog.GetAllConstraints())),
        },
        "options": asdict(options),
    }
    return BaselineResult(
        success=result.success and not violations,
        solver_success=result.success,
        solver=result.solver,
        status=result.detail,
        cost=result.cost,
        document=document,
        violations=violations,
        times=times,
        attempts=records,
    )


def plan_document(tr: _Transcription, x: np.ndarray) -> dict:
    """The plan file (PLAN_FORMAT.md) of the program's point ``x``."""
    pb, prog, v, rho = tr.problem, tr.prog, tr.vars, tr.rho
    ls = pb.limit_surface

    def get(variables):
        return x[prog.FindDecisionVariableIndices(np.ravel(variables))].reshape(np.shape(variables))

    p, c, s, u, q = get(v.p) * rho, get(v.c), get(v.s), get(v.u) * rho, get(v.q)
    lam_n, lam_t = get(v.lam_n), get(v.lam_t)
    N = len(c)
    thetas = np.unwrap(np.concatenate([[pb.start[2]], np.arctan2(s, c)]))[1:]
    forces, faces = np.zeros((N, 2)), [None] * N
    for k in range(N - 1):
        f_S = sum(-lam_n[k, j] * f.normal + lam_t[k, j] * f.tangent for j, f in enumerate(tr.faces))
        if np.linalg.norm(f_S) <= _ZERO_RATE:
            continue
        j = int(np.argmax(lam_n[k]))
        r = q[k] - tr.radius * tr.faces[j].normal
        g_norm = math.hypot(float(np.linalg.norm(f_S)), float(_cross(r, f_S)))
        forces[k] = ls.f_max * rotation(thetas[k]) @ f_S / g_norm
        faces[k] = tr.faces[j].index
        if faces[k + 1] is None:
            faces[k + 1] = tr.faces[j].index  # still touching: the pusher sticks over interval k
    knots, t = [], 0.0
    for k in range(N):
        if k > 0:
            t += float(np.linalg.norm(u[k] - u[k - 1])) / pb.config.model.pusher_speed_mps
        knots.append(
            {
                "t": t,
                "mode": "free" if faces[k] is None else f"face_{faces[k]}",
                "slider": [float(p[k, 0]), float(p[k, 1]), float(thetas[k])],
                "pusher": [float(u[k, 0]), float(u[k, 1])],
                "force": [float(forces[k, 0]), float(forces[k, 1])],
                "contact_face": faces[k],
            }
        )
    modes = [knot["mode"] for knot in knots]
    modes = [m for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]]
    return {
        **problem_header(pb),
        "integration": "euler",
        "lower_bound": None,
        "cost": None,
        "gap": None,
        "modes": modes,
        "knots": knots,
    }
