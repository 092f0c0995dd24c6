"""Quasi-static pusher–slider model for feedback: sticking and sliding on one face.

Slider S on an ellipsoidal limit surface: the body twist V = (v_x, v_y, ω) (velocity of
the origin of S and angular rate, in S) is V ∝ D w with D = diag(1/f_max², 1/f_max²,
1/τ_max²) and w = J_cᵀ f the wrench of the contact force f at the contact point r,
J_c = [[1, 0, −r_y], [0, 1, r_x]] (so that v_c = J_c V is the velocity of the material
point at r). The pusher's velocity u = (u_n, u_t), in the face frame (inward normal n,
tangent t from the face's first vertex to its second), is the input; K = J_c D J_cᵀ.

* sticking: v_c = E u with E = [n t]; f ∝ K⁻¹ E u, V = D J_cᵀ K⁻¹ E u; the contact stays
  put (ȧ = 0) while f lies in the friction cone f·n ≥ 0, |f·t| ≤ μ f·n (the motion cone,
  linear in u);
* sliding ± (the pusher slides along ±t relative to the slider): f ∝ e± = n ± μ t,
  V = D J_cᵀ e± γ with γ = u_n / (n·K e±) ≥ 0, and the contact point moves along the
  face at ȧ = u_t − t·K e± γ, of sign ±.

The state is x = (x_WS, y_WS, θ_WS, a), a the contact position along the face (m from
the first vertex), and ẋ = (R(θ) V_xy, V_ω, ȧ) is linear in u in every mode: ẋ = G(x) u.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contactplan.pushing.problem import rotation

MODES = ("stick", "slide+", "slide-")


def state_rates(theta: float, twist: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """G (4 × 2) of ẋ = G u for x = (x, y, θ, a), from the body twist map ``twist`` (3 × 2,
    per unit input) and the contact point's rate ``rate`` (2,) at heading θ."""
    g = np.zeros((4, 2))
    g[:2] = rotation(theta) @ twist[:2]
    g[2] = twist[2]
    g[3] = rate
    return g


@dataclass(frozen=True)
class FaceModel:
    """One face of the slider and the physics of pushing on it.

    Attributes:
        v0, v1: face end points in S (m); the face runs from v0 to v1.
        f_max_n: largest friction force of the table on the slider (N).
        tau_max_nm: largest friction torque (N·m).
        mu: pusher–slider friction coefficient.
    """

    v0: np.ndarray
    v1: np.ndarray
    f_max_n: float
    tau_max_nm: float
    mu: float

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.v1 - self.v0))

    @property
    def tangent(self) -> np.ndarray:
        return (self.v1 - self.v0) / self.length_m

    @property
    def inward_normal(self) -> np.ndarray:
        t = self.tangent
        return np.array([-t[1], t[0]])

    def contact_point(self, a: float) -> np.ndarray:
        """r(a) in S: the point of the face a metres from v0."""
        return self.v0 + a * self.tangent

    def position_of(self, p_SP: np.ndarray) -> float:
        """Contact position a of a pusher disk centred at p_SP (S) touching the face."""
        return float((np.asarray(p_SP) - self.v0) @ self.tangent)

    def _matrices(self, a: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r = self.contact_point(a)
        jacobian = np.array([[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]]])
        d = np.diag([1 / self.f_max_n**2, 1 / self.f_max_n**2, 1 / self.tau_max_nm**2])
        return jacobian, d, jacobian @ d @ jacobian.T

    def twist_map(self, a: float, mode: str) -> tuple[np.ndarray, np.ndarray]:
        """(M_V, m_a): body twist V = M_V u (3 × 2) and contact-point rate ȧ = m_a · u."""
        jacobian, d, k = self._matrices(a)
        n, t = self.inward_normal, self.tangent
        frame = np.column_stack([n, t])
        if mode == "stick":
            return d @ jacobian.T @ np.linalg.solve(k, frame), np.zeros(2)
        sign = 1.0 if mode == "slide+" else -1.0
        edge = n + sign * self.mu * t
        gamma = np.array([1.0, 0.0]) / float(n @ k @ edge)  # γ = u_n / (n·K e)
        twist = np.outer(d @ jacobian.T @ edge, gamma)
        rate = np.array([0.0, 1.0]) - float(t @ k @ edge) * gamma
        return twist, rate

    def motion_cone(self, a: float, mu_scale: float = 1.0) -> np.ndarray:
        """C (3 × 2) with C u ≥ 0 ⇔ the sticking force lies in the friction cone of
        coefficient ``mu_scale`` · μ (rows: f_n ≥ 0, μ f_n − f_t ≥ 0, μ f_n + f_t ≥ 0)."""
        _, _, k = self._matrices(a)
        frame = np.column_stack([self.inward_normal, self.tangent])
        face_force = frame.T @ np.linalg.solve(k, frame)  # (f_n, f_t) = face_force @ u, up to scale
        mu = mu_scale * self.mu
        return np.vstack([face_force[0], mu * face_force[0] - face_force[1], mu * face_force[0] + face_force[1]])

    def dynamics(self, x: np.ndarray, mode: str, u: np.ndarray | None = None) -> np.ndarray:
        """G(x) (4 × 2): ẋ = G(x) u for x = (x, y, θ, a) (``u`` is not needed by this model)."""
        return state_rates(float(x[2]), *self.twist_map(float(x[3]), mode))

    def nominal_input(self, a: float, twist: np.ndarray) -> np.ndarray:
        """u whose sticking twist is closest to ``twist`` (least squares; exact if it is one)."""
        m, _ = self.twist_map(a, "stick")
        scale = np.array([1.0, 1.0, self.tau_max_nm / self.f_max_n])  # compare ω in length units
        return np.linalg.lstsq(scale[:, None] * m, scale * twist, rcond=None)[0]


@dataclass(frozen=True)
class SurfaceFaceModel(FaceModel):
    """The same face under another force–motion model (:mod:`contactplan.pushing.force_motion`),
    e.g. the quartic fitted to the slider's exact limit surface.

    For a force ratio β = f_t / f_n the twist direction is V(β) = (ρ g_x, ρ g_y, g_ω) with
    g = ∇H(w), w = (f / f_max, (r × f) / (f_max ρ)) and f = n + β t, and the contact point
    moves at v_c(β) = V_xy + ω × r; both are cubics in β. Sticking with pusher velocity u picks
    the β in [−μ, μ] with v_c(β) ∥ u and V = (‖u‖/‖v_c‖) V(β): homogeneous of degree
    one in u, so its Jacobian at u is exact along u (the MPC linearizes about the plan's input).
    The motion cone is spanned by v_c(−μ) and v_c(+μ); sliding ± keeps the force at β = ±μ.

    Attributes:
        surface: the model (``gradient(w)`` gives ∇H).
        rho_m: its length scale ρ (m).
    """

    surface: object = None
    rho_m: float = 1.0

    def _polynomials(self, a: float) -> tuple[np.ndarray, np.ndarray]:
        """(V_k, c_k), k = 0..3: V(β) = Σ β^k V_k (physical twist) and v_c(β) = Σ β^k c_k (face frame)."""
        cache = self.__dict__.setdefault("_cache", {})
        if a in cache:
            return cache[a]
        if len(cache) > 256:
            cache.clear()
        cache[a] = self._compute_polynomials(a)
        return cache[a]

    def _compute_polynomials(self, a: float) -> tuple[np.ndarray, np.ndarray]:
        r = self.contact_point(a)
        n, t = self.inward_normal, self.tangent
        w0 = np.array([n[0], n[1], (r[0] * n[1] - r[1] * n[0]) / self.rho_m])
        w1 = np.array([t[0], t[1], (r[0] * t[1] - r[1] * t[0]) / self.rho_m])
        g = self.surface.gradient_along(w0, w1)
        twists = np.column_stack([self.rho_m * g[:, 0], self.rho_m * g[:, 1], g[:, 2]])
        v_c = twists[:, :2] + twists[:, 2:3] * np.array([-r[1], r[0]])
        return twists, np.column_stack([v_c @ n, v_c @ t])

    def _edge_twist(self, a: float, beta: float) -> tuple[np.ndarray, np.ndarray]:
        """(V(β) physical, v_c(β) in the face frame (n, t))."""
        twists, v_c = self._polynomials(a)
        powers = beta ** np.arange(4)
        return powers @ twists, powers @ v_c

    def sticking_twist(self, a: float, u: np.ndarray) -> np.ndarray:
        """V for pusher velocity u (face frame) when the contact sticks: the β in [−μ, μ] with
        v_c(β) ∥ u (a root of the cubic v_c(β) × u), clipped to the nearer cone edge if none."""
        u = np.asarray(u, dtype=float)
        speed = float(np.linalg.norm(u))
        if speed < 1e-12:
            return np.zeros(3)
        twists, v_c = self._polynomials(a)
        cross = v_c[:, 0] * u[1] - v_c[:, 1] * u[0]
        roots = [float(z.real) for z in np.roots(cross[::-1]) if abs(z.imag) < 1e-9 and -self.mu <= z.real <= self.mu]
        roots = [b for b in roots if (b ** np.arange(4)) @ v_c @ u > 0]
        if roots:
            beta = min(roots, key=abs)
        else:
            ends = [-self.mu, self.mu]
            beta = max(ends, key=lambda b: ((b ** np.arange(4)) @ v_c @ u) / np.linalg.norm((b ** np.arange(4)) @ v_c))
        powers = beta ** np.arange(4)
        return (powers @ twists) * speed / max(float(np.linalg.norm(powers @ v_c)), 1e-12)

    def twist_map(self, a: float, mode: str, u: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        if mode == "stick":
            u0 = np.array([1.0, 0.0]) if u is None or np.linalg.norm(u) < 1e-9 else np.asarray(u, dtype=float)
            h = 1e-6 * max(1.0, float(np.linalg.norm(u0)))
            jac = np.column_stack([(self.sticking_twist(a, u0 + h * e) - self.sticking_twist(a, u0 - h * e)) / (2 * h) for e in np.eye(2)])
            return jac, np.zeros(2)
        beta = self.mu if mode == "slide+" else -self.mu
        twist, v_c = self._edge_twist(a, beta)
        gamma = np.array([1.0, 0.0]) / v_c[0]  # σ = u_n / v_c,n keeps the pusher on the face
        return np.outer(twist, gamma), np.array([0.0, 1.0]) - v_c[1] * gamma

    def motion_cone(self, a: float, mu_scale: float = 1.0) -> np.ndarray:
        """C (2 × 2) with C u ≥ 0 ⇔ u lies between v_c(−μ') and v_c(+μ'), μ' = ``mu_scale`` · μ."""
        scaled = SurfaceFaceModel(self.v0, self.v1, self.f_max_n, self.tau_max_nm, self.mu * mu_scale, self.surface, self.rho_m)
        e_lo, e_hi = scaled._edge_twist(a, -scaled.mu)[1], scaled._edge_twist(a, scaled.mu)[1]
        turn = np.sign(e_lo[0] * e_hi[1] - e_lo[1] * e_hi[0]) or 1.0
        return turn * np.array([[-e_lo[1], e_lo[0]], [e_hi[1], -e_hi[0]]])

    def dynamics(self, x: np.ndarray, mode: str, u: np.ndarray | None = None) -> np.ndarray:
        return state_rates(float(x[2]), *self.twist_map(float(x[3]), mode, u))

    def nominal_input(self, a: float, twist: np.ndarray) -> np.ndarray:
        """The contact point's velocity under ``twist`` (face frame): the pusher velocity that sticks."""
        r = self.contact_point(a)
        v_c = np.asarray(twist[:2], dtype=float) + twist[2] * np.array([-r[1], r[0]])
        return np.array([v_c @ self.inward_normal, v_c @ self.tangent])
