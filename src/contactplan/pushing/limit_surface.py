"""Ellipsoidal limit surface of a slider under uniform pressure.

The maximum friction force and torque of the table on the slider are

    f_max = μ_table · m · g,        τ_max = f_max · ∫|r| dA / A,

with r measured from the slider's area centroid (uniform pressure). The ellipsoidal
approximation of the limit surface is (‖λ‖/f_max)² + (τ/τ_max)² = 1 and, quasi-static,
the slider's body twist is along its normal D [λ; τ], D = diag(1/f_max², 1/f_max², 1/τ_max²).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _sec3_antiderivative(u: np.ndarray, h: float) -> np.ndarray:
    """h³ ∫ sec³ψ dψ evaluated at tan ψ = u/h, written to stay finite as h → 0."""
    return 0.5 * (h * u * np.sqrt(h * h + u * u) + h**3 * np.arcsinh(u / h))


def polar_moment_abs(vertices: np.ndarray) -> float:
    """∫|r| dA over a simple CCW polygon, r from the origin, in closed form.

    The polygon is a signed sum of triangles (0, a, b); over each, in polar coordinates
    about the foot of the perpendicular on line ab at distance h,
    ∫∫ r · r dr dψ = (h³/3) [½(sec ψ tan ψ + ln|sec ψ + tan ψ|)] between the endpoints.
    """
    v = np.asarray(vertices, dtype=float)
    total = 0.0
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        cross = a[0] * b[1] - a[1] * b[0]
        d = (b - a) / np.linalg.norm(b - a)
        h = abs(cross) / np.linalg.norm(b - a)
        if h < 1e-15:
            continue
        ua, ub = float(a @ d), float(b @ d)
        total += np.sign(cross) * (_sec3_antiderivative(ub, h) - _sec3_antiderivative(ua, h)) / 3.0
    return float(total)


def torque_arm_ratio(parts: list[np.ndarray]) -> float:
    """τ_max / f_max = ∫|r| dA / A for a union of non-overlapping convex parts (m)."""
    from contactplan.pushing.geometry import signed_area

    area = sum(signed_area(p) for p in parts)
    return sum(polar_moment_abs(p) for p in parts) / area


@dataclass(frozen=True)
class LimitSurface:
    """Ellipsoidal limit surface constants.

    Attributes:
        f_max: maximum friction force of the table on the slider (N).
        tau_max: maximum friction torque (N·m).
    """

    f_max: float
    tau_max: float

    @property
    def rho(self) -> float:
        """Characteristic length τ_max / f_max (m) used to non-dimensionalize."""
        return self.tau_max / self.f_max

    @classmethod
    def for_slider(cls, parts: list[np.ndarray], mass_kg: float, friction_table: float, gravity: float) -> "LimitSurface":
        f_max = friction_table * mass_kg * gravity
        return cls(f_max=f_max, tau_max=f_max * torque_arm_ratio(parts))
