"""Bounds implied by a task's limits, used to tighten its relaxation.

Every bound here holds at every feasible point of the task's QCQP (it follows from the
step limits, the start and the targets), so adding it changes no plan and no optimum,
only the relaxation.

**Heading arcs.** A box turns by at most Δθ_max per step from its start heading θ_0, and
must reach its target heading θ_T (if one is given) in the remaining steps, so at knot k

    θ_k ∈ [θ_0 − kΔθ_max, θ_0 + kΔθ_max] ∩ ⋃_m [θ_T + 2πm − (N−1−k)Δθ_max, θ_T + 2πm + (N−1−k)Δθ_max]
          ∩ heading_range (if the box declares one),

taken as the hull of the pieces (a turn the long way round is a turn too;
:mod:`contactplan.relax.arcs`).

On SO(2) an arc [lo, hi] of half-width w < π is the set of unit vectors (c, s) in the
half-plane c cos m + s sin m ≥ cos w (m the arc's middle), and inside the box spanned by
the extremes of cos and sin over the arc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from contactplan.implicit.link import LinkFinger
from contactplan.implicit.system import Box, Task
from contactplan.relax.arcs import split_arcs, two_end_arcs


@dataclass(frozen=True)
class HeadingArc:
    """θ ∈ [lower, upper] (rad), with what it implies for (c, s) = (cos θ, sin θ)."""

    lower: float
    upper: float

    @property
    def middle(self) -> float:
        return 0.5 * (self.lower + self.upper)

    @property
    def half_width(self) -> float:
        return 0.5 * (self.upper - self.lower)

    def _contains_angle(self, angle: float) -> bool:
        """Whether angle + 2πj lies in the arc for some integer j."""
        j = math.ceil((self.lower - angle) / (2 * math.pi))
        return angle + 2 * math.pi * j <= self.upper

    def cos_range(self) -> tuple[float, float]:
        ends = (math.cos(self.lower), math.cos(self.upper))
        return (-1.0 if self._contains_angle(math.pi) else min(ends), 1.0 if self._contains_angle(0.0) else max(ends))

    def sin_range(self) -> tuple[float, float]:
        ends = (math.sin(self.lower), math.sin(self.upper))
        return (-1.0 if self._contains_angle(-0.5 * math.pi) else min(ends),
                1.0 if self._contains_angle(0.5 * math.pi) else max(ends))

    @property
    def restricts(self) -> bool:
        """Whether the arc is shorter than the whole circle."""
        return self.half_width < math.pi


def reachable_arcs(start: float, step: float, horizon: int, target: float | None = None,
                   limits: tuple[float, float] | None = None) -> list[HeadingArc]:
    """The arc of angles reachable at each knot k = 0 … horizon−1 from ``start`` in steps of at
    most ``step``, that can still reach ``target`` (if given) at the last knot, inside
    ``limits`` (if given). An empty intersection keeps the forward arc (the relaxation then
    reports the infeasibility through the target constraints)."""
    last = horizon - 1
    arcs = []
    for k in range(horizon):
        lower, upper = start - k * step, start + k * step
        if target is not None:  # every copy θ_T + 2πm of the target counts: its hull
            pieces = two_end_arcs(start, k, target, last - k, step)
            lower, upper = split_arcs(pieces, 1)[0] if pieces else (math.inf, -math.inf)
        if limits is not None:
            lower, upper = max(lower, limits[0]), min(upper, limits[1])
        if lower > upper:
            lower, upper = start - k * step, start + k * step
        arcs.append(HeadingArc(lower, upper))
    return arcs


def heading_arcs(task: Task, body: Box) -> list[HeadingArc]:
    """The heading arc of box ``body`` at each knot (see the module docstring)."""
    target = next((t.theta for t in task.body_targets if t.body == body.name and t.theta is not None), None)
    return reachable_arcs(body.pose[2], task.max_rotation_step, task.horizon, target, body.heading_range)


def joint_arcs(task: Task, finger: LinkFinger) -> list[HeadingArc]:
    """The joint-angle arc of a link finger at each knot (its joint limits and step)."""
    return reachable_arcs(finger.angle, finger.max_joint_step, task.horizon, None, finger.joint_range)
