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

    def dynamics(self, x: np.ndarray, mode: str) -> np.ndarray:
        """G(x) (4 × 2): ẋ = G(x) u for x = (x, y, θ, a)."""
        twist, rate = self.twist_map(float(x[3]), mode)
        g = np.zeros((4, 2))
        g[:2] = rotation(float(x[2])) @ twist[:2]
        g[2] = twist[2]
        g[3] = rate
        return g

    def nominal_input(self, a: float, twist: np.ndarray) -> np.ndarray:
        """u whose sticking twist is closest to ``twist`` (least squares; exact if it is one)."""
        m, _ = self.twist_map(a, "stick")
        scale = np.array([1.0, 1.0, self.tau_max_nm / self.f_max_n])  # compare ω in length units
        return np.linalg.lstsq(scale[:, None] * m, scale * twist, rcond=None)[0]
