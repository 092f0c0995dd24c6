"""Options and result of the fixed-sequence re-solve (:mod:`contactplan.pushing.sequence`)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from contactplan.errors import InputError


@dataclass(frozen=True)
class SequenceConfig:
    """How a fixed mode sequence is solved again.

    Attributes:
        step_rotation_rad: knots per contact are chosen so that the plan's turn of that
            contact is split into steps of at most this much (rad).
        min_knots, max_knots: bounds on the knots per contact.
        max_step_rotation_rad: largest rotation per step the solution may make (rad).
        friction_margin: the contact forces stay in the cone |f_t| ≤ margin · μ f_n (0 < margin ≤ 1).
        fallback_margins: larger margins tried in turn when no solution inside the first cone
            reaches the goal (a fixed mode sequence planned on the cone's edge may need it).
        pusher_clearance_m: a free pusher path moved to the new contact points must keep
            at least this gap to the slider (m), else it is replaced by a path around it.
        route_clearance_m: the gap such a path around the slider keeps (m).
        workspace_m: side of the square the slider centre stays in (m); a little larger than
            the planner's 0.6 m so that a measured pose just past its edge can still be solved.
        major_iterations: SNOPT's major iteration limit.
        model: the slider's force–motion model (:mod:`contactplan.pushing.force_motion`):
            ``"quartic"`` (default), the convex quartic fitted to the slider's exact limit
            surface under uniform pressure, or ``"ellipsoid"``, the planner's.
        force_weight: weight of f_t² (the tangential force over the normal one) in the cost,
            which keeps the forces away from the edges of the friction cone.
        goal_weight: when no solution reaches the goal exactly (a measured state can leave the
            last contact unable to), the final pose's squared distance to it, times this
            weight, is minimized instead (0: fail); the plan then ends where that solution does
            (``stats["sequence"]["goal_reached"]`` False, and the checker reports the miss).
    """

    step_rotation_rad: float = 0.12
    min_knots: int = 4
    max_knots: int = 24
    max_step_rotation_rad: float = 0.3
    friction_margin: float = 0.7
    fallback_margins: tuple[float, ...] = (0.85, 1.0)
    pusher_clearance_m: float = 0.002
    route_clearance_m: float = 0.01
    workspace_m: float = 0.8
    major_iterations: int = 400
    model: str = "quartic"
    force_weight: float = 0.1
    goal_weight: float = 1e4

    def __post_init__(self) -> None:
        if not (0.0 < self.friction_margin <= 1.0):
            raise InputError(f"SequenceConfig.friction_margin must lie in (0, 1]; got {self.friction_margin!r}.")
        if not (2 <= self.min_knots <= self.max_knots):
            raise InputError(f"SequenceConfig needs 2 ≤ min_knots ≤ max_knots; got {self.min_knots}, {self.max_knots}.")
        if self.model not in ("quartic", "ellipsoid"):
            raise InputError(f"SequenceConfig.model must be 'quartic' or 'ellipsoid'; got {self.model!r}.")
        for name in ("step_rotation_rad", "max_step_rotation_rad", "workspace_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"SequenceConfig.{name} must be positive; got {value!r}.")
        if self.max_step_rotation_rad >= math.pi / 2:
            raise InputError("SequenceConfig.max_step_rotation_rad must be below π/2.")


class SequenceStatus(enum.Enum):
    SOLVED = "solved"
    NO_CONTACT = "no_contact"
    INVALID_START = "invalid_start"
    FAILED = "failed"


@dataclass(frozen=True)
class SequenceSolution:
    """The result of :func:`resolve_sequence`.

    Attributes:
        status: SOLVED, NO_CONTACT (no contact left to solve), INVALID_START (the given state
            is not a valid start, e.g. outside the workspace), FAILED (SNOPT found no solution).
        document: the new plan (``contactplan.pushing.plan/1``) from the given state to the
            goal, or None.
        solve_time_s: wall time of building and solving the NLP.
        solver_status: SNOPT's status, or the reason of the failure.
        knots_per_contact: the K_j used.
    """

    status: SequenceStatus
    document: dict | None
    solve_time_s: float
    solver_status: str
    knots_per_contact: tuple[int, ...] = ()
