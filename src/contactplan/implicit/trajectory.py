"""A planned (or relaxed) trajectory in SI units, and the contact modes read from it.

Knot k is at time t_k = k·Δt. The forces at knot k are those that hold every box in
quasi-static equilibrium in the configuration of knot k; the relative velocity at knot k
is the backward difference (q_k − q_{k−1})/Δt (zero at k = 0, the system starts at rest).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal, Mapping

import numpy as np

Mode = Literal["non-contact", "sticking", "sliding left", "sliding right"]


def _frozen(array) -> np.ndarray:
    out = np.array(array, dtype=float)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class ContactTrajectory:
    """One contact pair over the horizon (all arrays have one entry per knot).

    Attributes:
        name: contact name (see :mod:`~contactplan.implicit.system`).
        kind: ``"finger"`` or ``"table"``.
        body: the box it acts on.
        friction: μ.
        lambda_n: normal force λ_n ≥ 0, N.
        lambda_t: friction force λ_t = λ_f⁺ − λ_f⁻ along the contact tangent, N.
        lambda_f: the two cone components (λ_f⁺, λ_f⁻), N, shape (N, 2).
        gamma: friction slack γ (|v_rel| when sliding), m/s.
        phi: signed distance φ, m.
        v_rel: tangential velocity of the box point relative to the other side, m/s.
        point_W: contact point in W (finger position, or the box point on the table), m.
    """

    name: str
    kind: str
    body: str
    friction: float
    lambda_n: np.ndarray
    lambda_t: np.ndarray
    lambda_f: np.ndarray
    gamma: np.ndarray
    phi: np.ndarray
    v_rel: np.ndarray
    point_W: np.ndarray

    def __post_init__(self) -> None:
        for name in ("lambda_n", "lambda_t", "lambda_f", "gamma", "phi", "v_rel", "point_W"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    def modes(self, force_tolerance: float, speed_tolerance: float) -> list[Mode]:
        """Mode of each knot: non-contact if λ_n ≤ tol, else sticking / sliding by sign(v_rel)."""
        out: list[Mode] = []
        for lam, v in zip(self.lambda_n, self.v_rel):
            if lam <= force_tolerance:
                out.append("non-contact")
            elif abs(v) <= speed_tolerance:
                out.append("sticking")
            else:
                out.append("sliding right" if v > 0 else "sliding left")
        return out


@dataclass(frozen=True)
class Trajectory:
    """Box poses, finger positions and contact data at every knot.

    Attributes:
        times: t_k, s.
        body_poses: {body: (N, 3) array of (x, y, θ)} in W, m and rad.
        body_cos_sin: {body: (N, 2) array of (cos θ, sin θ)} as planned (their norm is 1
            on a feasible plan, possibly less at a relaxation's read-back point).
        fingers: {finger: (N, 2) positions in W}, m.
        contacts: one :class:`ContactTrajectory` per contact pair, in task order.
    """

    times: np.ndarray
    body_poses: Mapping[str, np.ndarray]
    body_cos_sin: Mapping[str, np.ndarray]
    fingers: Mapping[str, np.ndarray]
    contacts: tuple[ContactTrajectory, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "times", _frozen(self.times))
        for name in ("body_poses", "body_cos_sin", "fingers"):
            frozen = {key: _frozen(value) for key, value in getattr(self, name).items()}
            object.__setattr__(self, name, MappingProxyType(frozen))
        object.__setattr__(self, "contacts", tuple(self.contacts))

    @property
    def num_knots(self) -> int:
        return len(self.times)

    def contact(self, name: str) -> ContactTrajectory:
        return next(c for c in self.contacts if c.name == name)
