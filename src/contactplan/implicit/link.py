"""A one-link planar finger: a rigid link on a revolute joint, its tip the contact point.

The joint J sits at p_WJ (fixed); the link of length l makes the angle q with the world x
axis, so the tip is

    p_WF = p_WJ + l (cos q, sin q),

affine in (c_q, s_q) = (cos q, sin q) with c_q² + s_q² = 1. The transcription takes (c_q, s_q)
as the joint's variables (the same SO(2) encoding as a box heading), so a link finger adds
no new kind of non-linearity: the tip is a point finger constrained to a circle. Joint
motion per step is at most Δq_max: c_q,k c_q,k−1 + s_q,k s_q,k−1 ≥ cos Δq_max. The cost of
the finger's motion is w_f ‖Δp_WF‖² = w_f l² ‖Δ(c_q, s_q)‖² (tip travel, i.e. joint travel
as a chord). Only the tip touches: the link's own body is not checked for collisions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from contactplan.implicit.validation import fail, finite, positive, vector


@dataclass(frozen=True)
class LinkFinger:
    """A one-link finger (see the module docstring).

    Attributes:
        name: unique name.
        base: joint position p_WJ in W, m.
        length: link length l, m.
        angle: joint angle q at the start, rad (from the world x axis).
        max_joint_step: largest joint motion per time step, rad (< π).
        joint_range: optional (q_min, q_max), rad, a joint limit of the finger.
    """

    name: str
    base: tuple[float, float]
    length: float
    angle: float
    max_joint_step: float
    joint_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        owner = f"LinkFinger {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise fail("LinkFinger", "name", self.name, "a non-empty string")
        object.__setattr__(self, "base", vector(owner, "base", self.base, 2))
        object.__setattr__(self, "length", positive(owner, "length", self.length))
        object.__setattr__(self, "angle", finite(owner, "angle", self.angle))
        step = positive(owner, "max_joint_step", self.max_joint_step)
        if step >= math.pi:
            raise fail(owner, "max_joint_step", step, "below π")
        object.__setattr__(self, "max_joint_step", step)
        if self.joint_range is not None:
            lo, hi = vector(owner, "joint_range", self.joint_range, 2)
            if not lo <= self.angle <= hi:
                raise fail(owner, "joint_range", self.joint_range, f"(q_min, q_max) around the start angle {self.angle:g}")
            object.__setattr__(self, "joint_range", (lo, hi))

    @property
    def motion(self) -> str:
        return "link"

    def tip(self, angle: float) -> tuple[float, float]:
        """p_WF at joint angle ``angle``, m."""
        return (self.base[0] + self.length * math.cos(angle), self.base[1] + self.length * math.sin(angle))

    @property
    def position(self) -> tuple[float, float]:
        """The tip at the start, m."""
        return self.tip(self.angle)

    @property
    def max_step(self) -> float:
        """Largest tip displacement per step (the chord of Δq_max), m."""
        return 2.0 * self.length * math.sin(0.5 * self.max_joint_step)
