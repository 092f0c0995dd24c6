"""Hybrid MPC for one face contact: track the plan's slider motion through the pusher's velocity.

At every control step the controller linearizes the pusher–slider model
(:mod:`contactplan.sim.pusher_slider`) about the plan's reference x̄_k (slider pose and
contact position at t + k h) and the nominal input ū_k, and solves one QP per *family
of modes* (Hogan & Rodriguez's "family of modes"): sticking over the whole horizon, or
sliding + / sliding − for the first ``slide_steps`` steps and sticking after. With
δ_k = x_k − x̄_k and μ_k = u_k − ū_k the prediction is

    δ_{k+1} = (I + h A_k) δ_k + h B_k μ_k + (x̄_k + h G(x̄_k) ū_k − x̄_{k+1}),

A_k = ∂(G(x) ū_k)/∂x at x̄_k (finite differences), B_k = G(x̄_k), and the QP is

    min Σ_k δ_kᵀ Q δ_k + μ_kᵀ R μ_k   (Q ×``terminal_weight`` at the last step)
    s.t. sticking steps: C(ā) u_k ≥ 0 (inside the friction cone scaled by ``mu_margin``),
         sliding ± steps: u_n ≥ 0 and ±ȧ_k ≥ 0,
         |u_k| ≤ ``max_speed_mps`` per component, u_n ≥ 0, a_k on the face and
         ``contact_margin_m`` away from its ends.

The first input of the cheapest family is applied (none feasible: the pusher stops);
the horizon shrinks to the end of the contact phase, so the last step tracks the pose
the plan leaves the face in. If the slider is not there yet when the phase ends, the
contact is held (the controller regulates to that pose and the rest of the plan waits)
until it is, for at most ``max_extension_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contactplan.pushing.reference import wrap_angle
from contactplan.sim.pusher_slider import FaceModel


@dataclass(frozen=True)
class MPCConfig:
    """Weights and limits of the controller (SI units in the names).

    Attributes:
        control_period_s: time between two control updates.
        step_s: prediction step h.
        horizon_steps: prediction steps N (fewer near the end of a contact phase).
        position_tolerance_m: slider position error that costs as much as ...
        angle_tolerance_rad: ... this angle error, ...
        contact_tolerance_m: ... this contact-position error, ...
        speed_tolerance_mps: ... and this deviation of the pusher's velocity from nominal.
        terminal_weight: multiplier of Q at the last prediction step.
        slide_steps: leading steps of the sliding families.
        mu_margin: fraction of the friction coefficient the sticking family may use.
        max_speed_mps: bound on each component of the pusher's velocity.
        max_free_speed_mps: speed limit of the pusher command out of contact.
        contact_margin_m: distance from the face ends that sliding may not bring the
            contact closer than (at most a quarter of the face).
        settle_position_m, settle_angle_rad: pose error at the end of a contact phase
            above which the contact is held longer (the rest of the plan waits) ...
        max_extension_s: ... by at most this much per phase (shared with re-approaching
            the face).
        contact_gap_m: distance from the face beyond which the pusher counts as off it
            and re-approaches (the plan waits) ...
        approach_speed_mps: ... at this speed at most.
        free_clearance_m: distance the pusher command keeps from the measured slider out of
            contact (less only where the plan itself comes closer).
        goal_position_m, goal_angle_rad: final error against the goal above which the
            closed loop adds a corrective contact (:mod:`contactplan.sim.correct`); half
            the success tolerance of :mod:`contactplan.sim.record`, so that a run aims
            inside it rather than at its edge ...
        max_corrections: ... at most this many times, and then, given a replanner, plans
            again from the measured state ...
        max_replans: ... at most this many times.
        model: the pusher–slider model the MPC predicts with: ``"quartic"`` (the convex quartic
            fitted to the slider's exact limit surface, :mod:`contactplan.pushing.force_motion`)
            or ``"ellipsoid"`` (the planner's).
        resolve_contacts: after each contact that another follows, solve the rest of the
            plan's mode sequence again from the measured state (:mod:`contactplan.pushing.sequence`).
        resolve_in_contact: also solve it again during a contact, every ``resolve_period_s``
            of it (the contact point fixed where the pusher is): the rest of the contact
            steers from the measured pose to the goal of the contact sequence.
        resolve_period_s: see ``resolve_in_contact``.
        solve_latency_s: a solved plan takes over this long after the state it starts from was
            measured (the time a robot's controller has for the solve; fixed, so that runs are
            reproducible).
    """

    control_period_s: float = 0.05
    step_s: float = 0.1
    horizon_steps: int = 10
    position_tolerance_m: float = 0.005
    angle_tolerance_rad: float = 0.05
    contact_tolerance_m: float = 0.05
    speed_tolerance_mps: float = 0.15
    terminal_weight: float = 10.0
    slide_steps: int = 2
    mu_margin: float = 0.8
    max_speed_mps: float = 0.2
    max_free_speed_mps: float = 0.3
    free_clearance_m: float = 0.005
    goal_position_m: float = 0.005
    goal_angle_rad: float = math.radians(2.5)
    max_corrections: int = 2
    max_replans: int = 2
    contact_margin_m: float = 0.015
    settle_position_m: float = 0.003
    settle_angle_rad: float = 0.035
    max_extension_s: float = 2.0
    contact_gap_m: float = 0.003
    approach_speed_mps: float = 0.05
    model: str = "quartic"
    resolve_contacts: bool = True
    resolve_in_contact: bool = True
    resolve_period_s: float = 0.25
    solve_latency_s: float = 0.2


class FaceMPC:
    """The controller of one contact phase on ``face`` between ``t_start_s`` and ``t_end_s``.

    ``reference(t)`` returns the plan's (x̄ (4,), ẋ̄ (4,)) at plan time t, x̄ = (x, y, θ, a).
    """

    def __init__(self, face: FaceModel, reference, t_start_s: float, t_end_s: float, config: MPCConfig) -> None:
        self.face, self.reference, self.config = face, reference, config
        self.extension_s = 0.0
        self.t_start, self.t_end = t_start_s, t_end_s
        c = config
        self.Q = np.diag([c.position_tolerance_m**-2] * 2 + [c.angle_tolerance_rad**-2, c.contact_tolerance_m**-2])
        self.R = np.eye(2) * c.speed_tolerance_mps**-2
        self.solves = 0

    def _nominal_input(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        c, s = np.cos(x[2]), np.sin(x[2])
        twist = np.array([c * xdot[0] + s * xdot[1], -s * xdot[0] + c * xdot[1], xdot[2]])
        return self.face.nominal_input(float(x[3]), twist)

    def _linearization(self, x: np.ndarray, u: np.ndarray, mode: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f, A, B) of ẋ = G(x) u about (x, u): θ only turns the twist (A's θ column in closed
        form), a changes it (central difference)."""
        g = self.face.dynamics(x, mode, u)
        a = np.zeros((4, 4))
        turn = np.array([[0.0, -1.0], [1.0, 0.0]])
        a[:2, 2] = turn @ (g[:2] @ u)
        e = np.zeros(4)
        e[3] = 1e-6
        a[:, 3] = (self.face.dynamics(x + e, mode, u) @ u - self.face.dynamics(x - e, mode, u) @ u) / 2e-6
        return g @ u, a, g

    def control(self, t_s: float, x: np.ndarray) -> tuple[np.ndarray, str]:
        """Pusher velocity (u_n, u_t) in the face frame at plan time ``t_s`` for state ``x``, and the family used."""
        c = self.config
        if self.t_end - t_s < c.step_s:  # at (or past) the end of the phase: regulate to its last pose
            steps, h = c.horizon_steps, c.step_s
        else:
            steps = int(np.clip(np.ceil((self.t_end - t_s) / c.step_s - 1e-9), 1, c.horizon_steps))
            h = min(c.step_s, (self.t_end - t_s) / steps)
        refs = [self.reference(t_s + k * h) for k in range(steps + 1)]
        x_ref = np.array([r[0] for r in refs])
        u_ref = np.array([self._nominal_input(r[0], r[1]) for r in refs[:-1]])
        delta0 = x - x_ref[0]
        delta0[2] = wrap_angle(delta0[2])
        # The contact keeps ``contact_margin_m`` from the face ends, or if it is already
        # closer, does not move further out.
        margin = min(c.contact_margin_m, 0.25 * self.face.length_m)
        span = (min(margin, float(x[3])), max(self.face.length_m - margin, float(x[3])))
        best = None
        memo: dict = {}
        for family in ("stick", "slide+", "slide-"):
            modes = [family if (family == "stick" or k < c.slide_steps) else "stick" for k in range(steps)]
            solution = self._solve(delta0, x_ref, u_ref, modes, h, span, memo)
            if solution is not None and (best is None or solution[1] < best[1]):
                best = (solution[0], solution[1], family)
        if best is None:  # no family is feasible: stop pushing rather than guess
            return np.zeros(2), "none"
        return best[0], best[2]

    def _solve(self, delta0, x_ref, u_ref, modes, h, span, memo=None):
        """Condensed QP in μ = (μ_0, …, μ_{N−1}); returns (u_0, cost) or None if infeasible."""
        from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions

        c, n = self.config, len(modes)
        # δ_k = Φ_k δ_0 + Γ_k μ + ψ_k
        phi, gamma, psi = np.eye(4), np.zeros((4, 2 * n)), np.zeros(4)
        rows = []
        for k, mode in enumerate(modes):
            key = (k, mode)
            if memo is None or key not in memo:
                lin = self._linearization(x_ref[k], u_ref[k], mode)
                if memo is not None:
                    memo[key] = lin
            f, a, b = memo[key] if memo is not None else lin
            step = np.eye(4) + h * a
            drift = x_ref[k] + h * f - x_ref[k + 1]
            drift[2] = wrap_angle(drift[2])
            phi, gamma, psi = step @ phi, step @ gamma, step @ psi + drift
            gamma[:, 2 * k : 2 * k + 2] += h * b
            rows.append((phi.copy(), gamma.copy(), psi.copy()))
        hessian, gradient, constant = np.kron(np.eye(n), self.R), np.zeros(2 * n), 0.0
        for k, (phi_k, gamma_k, psi_k) in enumerate(rows):
            weight = self.Q * (c.terminal_weight if k == n - 1 else 1.0)
            offset = phi_k @ delta0 + psi_k
            hessian = hessian + gamma_k.T @ weight @ gamma_k
            gradient = gradient + gamma_k.T @ weight @ offset
            constant += float(offset @ weight @ offset)
        a_rows, lower, upper = [], [], []
        for k, mode in enumerate(modes):
            select = np.zeros((2, 2 * n))
            select[:, 2 * k : 2 * k + 2] = np.eye(2)
            u_bar = u_ref[k]
            a_ref = float(x_ref[k][3])
            if mode == "stick":
                cone = self.face.motion_cone(a_ref, c.mu_margin)
                a_rows.append(cone @ select)
                lower += list(-cone @ u_bar)
                upper += [np.inf] * len(cone)
            else:
                sign = 1.0 if mode == "slide+" else -1.0
                _, rate = self.face.twist_map(a_ref, mode)
                a_rows.append(sign * rate[None, :] @ select)
                lower.append(float(-sign * rate @ u_bar))
                upper.append(np.inf)
            a_rows.append(select)
            lower += [-u_bar[0], -c.max_speed_mps - u_bar[1]]
            upper += [c.max_speed_mps - u_bar[0], c.max_speed_mps - u_bar[1]]
            phi_k, gamma_k, psi_k = rows[k]
            a_k = phi_k[3] @ delta0 + psi_k[3] + x_ref[k + 1][3]
            a_rows.append(gamma_k[3:4])
            lower.append(span[0] - a_k)
            upper.append(span[1] - a_k)
        prog = MathematicalProgram()
        mu = prog.NewContinuousVariables(2 * n, "mu")
        prog.AddQuadraticCost(2 * hessian, 2 * gradient, constant, mu, is_convex=True)
        prog.AddLinearConstraint(np.vstack(a_rows), np.array(lower), np.array(upper), mu)
        options = SolverOptions()
        options.SetOption(OsqpSolver.id(), "verbose", 0)
        options.SetOption(OsqpSolver.id(), "polishing", 0)
        result = OsqpSolver().Solve(prog, None, options)
        self.solves += 1
        if not result.is_success():
            return None
        return u_ref[0] + result.GetSolution(mu)[:2], float(result.get_optimal_cost())
