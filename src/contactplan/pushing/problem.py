"""A planar pushing problem instance and its validation at the boundary."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from contactplan.errors import InputError, check_finite
from contactplan.pushing.config import PushingConfig
from contactplan.pushing.geometry import Slider, rotation
from contactplan.pushing.limit_surface import LimitSurface
from contactplan.pushing.regions import Region, collision_free_regions, contact_range

__all__ = ["PushingProblem", "face_histories", "rotation"]


def _pose(name: str, value, size: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {size} numbers; got {value!r}.") from None
    if arr.size != size:
        raise InputError(f"{name} must be {size} numbers; got {arr.tolist()}.")
    check_finite(name, arr)
    return arr


def face_histories(num_faces: int, contacts: int) -> int:
    """Σ_{k=1..K} F (F − 1)^{k−1}: sequences of up to K contacts, no face twice in a row."""
    return sum(num_faces * (num_faces - 1) ** (k - 1) for k in range(1, contacts + 1))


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
        half = 0.5 * self.config.model.workspace_m
        for label, pose in (("start", self.start), ("goal", self.goal)):
            corners = self.slider.vertices_world(pose)
            if np.any(np.abs(corners) > half + 1e-6):
                raise InputError(
                    f"{label} pose {pose.tolist()} puts the slider outside the "
                    f"{self.config.model.workspace_m} m workspace (|x|, |y| ≤ {half})."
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

    @cached_property
    def regions(self) -> tuple[Region, ...]:
        """The collision-free regions of the pusher centre around the slider (S, metres)."""
        radius = self.config.physics.pusher_radius_m
        return tuple(collision_free_regions(self.slider, radius, self.region_half_side_m))

    @cached_property
    def contact_faces(self) -> dict[int, tuple[float, float]]:
        """{face i: contact range [a_lo, a_hi]} of the faces the pusher can touch (a range
        ``contact_margin_m`` in from the face ends) and reach (a region lies in front).

        Raises:
            InputError: no face can be touched.
        """
        radius, margin = self.config.physics.pusher_radius_m, self.config.model.contact_margin_m
        fronts = {f for region in self.regions for f in region.faces}
        spans = {i: contact_range(self.slider, i, radius, margin) for i in range(self.slider.num_faces)}
        faces = {i: span for i, span in spans.items() if span is not None and i in fronts}
        if not faces:
            raise InputError(f"no face of slider {self.slider.name!r} can be touched by a pusher of radius {radius} m.")
        return faces

    @cached_property
    def max_contacts(self) -> int:
        """The contacts a plan may make: ``model.max_contacts``, or where that is None the
        largest K ≤ 3 whose tree has at most ``model.max_histories`` contact histories
        (:func:`face_histories` of the :attr:`contact_faces`), and at least 2."""
        model = self.config.model
        if model.max_contacts is not None:
            return model.max_contacts
        fitting = [k for k in (2, 3) if face_histories(len(self.contact_faces), k) <= model.max_histories]
        return max(fitting, default=2)

    @cached_property
    def route_slack(self) -> int:
        """Regions a pusher route may have beyond the fewest: ``model.route_slack``, or where
        that is None 1, and 0 where the graph with 1 (counted,
        :func:`~contactplan.pushing.size.estimate_size`) has more than
        ``model.auto_slack_edges`` edges."""
        model = self.config.model
        if model.route_slack is not None:
            return model.route_slack
        from contactplan.pushing.size import estimate_size

        counted = estimate_size(self, self.config.build, cap_edges=model.auto_slack_edges, route_slack=1)
        return 1 if counted.complete else 0
