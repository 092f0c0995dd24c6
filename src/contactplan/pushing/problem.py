"""A planar pushing problem instance and its validation at the boundary."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from contactplan.errors import InputError, check_finite
from contactplan.pushing.config import PushingConfig
from contactplan.pushing.geometry import Slider
from contactplan.pushing.limit_surface import LimitSurface


def _pose(name: str, value, size: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {size} numbers; got {value!r}.") from None
    if arr.size != size:
        raise InputError(f"{name} must be {size} numbers; got {arr.tolist()}.")
    check_finite(name, arr)
    return arr


def rotation(theta: float) -> np.ndarray:
    """R_WS(θ)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class PushingProblem:
    """Push ``slider`` from ``start`` to ``goal``; the pusher goes from/to given points.

    Attributes:
        slider: slider geometry (slider frame S).
        start, goal: slider poses (x, y, θ) in W (m, m, rad).
        pusher_start, pusher_goal: pusher centre positions in W (m).
        config: planner configuration.
    """

    slider: Slider
    start: np.ndarray
    goal: np.ndarray
    pusher_start: np.ndarray = field(default_factory=lambda: np.array([-0.3, 0.0]))
    pusher_goal: np.ndarray | None = None
    config: PushingConfig = field(default_factory=PushingConfig)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pose("start pose", self.start, 3))
        object.__setattr__(self, "goal", _pose("goal pose", self.goal, 3))
        object.__setattr__(self, "pusher_start", _pose("pusher start", self.pusher_start, 2))
        goal = self.pusher_start if self.pusher_goal is None else self.pusher_goal
        object.__setattr__(self, "pusher_goal", _pose("pusher goal", goal, 2))
        half = 0.5 * self.config.workspace_m
        for label, pose in (("start", self.start), ("goal", self.goal)):
            corners = self.slider.vertices_world(pose)
            if np.any(np.abs(corners) > half + 1e-6):
                raise InputError(
                    f"{label} pose {pose.tolist()} puts the slider outside the "
                    f"{self.config.workspace_m} m workspace (|x|, |y| ≤ {half})."
                )
        for label, pose, point in (
            ("start", self.start, self.pusher_start),
            ("goal", self.goal, self.pusher_goal),
        ):
            if np.any(np.abs(point) > half + 1e-6):
                raise InputError(f"pusher {label} {point.tolist()} is outside the workspace (|x|, |y| ≤ {half}).")
            gap = self.slider.distance(self.pusher_in_slider_frame(pose, point)) - self.config.physics.pusher_radius_m
            if gap < 0:
                raise InputError(
                    f"pusher {label} {point.tolist()} overlaps the slider at its {label} pose "
                    f"{pose.tolist()} (penetration {-gap:.4f} m)."
                )

    @staticmethod
    def pusher_in_slider_frame(pose: np.ndarray, p_WP: np.ndarray) -> np.ndarray:
        """p_SP = R_WSᵀ (p_WP − p_WS)."""
        return rotation(pose[2]).T @ (np.asarray(p_WP) - pose[:2])

    @cached_property
    def limit_surface(self) -> LimitSurface:
        ph = self.config.physics
        return LimitSurface.for_slider(list(self.slider.parts), ph.mass_kg, ph.friction_table, ph.gravity_mps2)

    @property
    def rho(self) -> float:
        """Length scale ρ = τ_max/f_max (m) of the non-dimensional programs."""
        return self.limit_surface.rho

    def port_value(self, pose: np.ndarray, p_WP: np.ndarray) -> np.ndarray:
        """Non-dimensional port (p/ρ, cos θ, sin θ, p_SP/ρ) of a pose and pusher position."""
        q = self.pusher_in_slider_frame(pose, p_WP)
        return np.array([pose[0], pose[1], np.cos(pose[2]), np.sin(pose[2]), q[0], q[1]]) / np.array(
            [self.rho, self.rho, 1, 1, self.rho, self.rho]
        )

    @cached_property
    def region_half_side_m(self) -> float:
        """Half side of the square (in S) that bounds the collision-free regions (m)."""
        reach = max(
            np.linalg.norm(self.pusher_in_slider_frame(self.start, self.pusher_start)),
            np.linalg.norm(self.pusher_in_slider_frame(self.goal, self.pusher_goal)),
            self.slider.circumradius + 3 * self.config.physics.pusher_radius_m,
        )
        return float(reach + 0.05)
