"""What the plan checker reads: the tolerances, the parsed plan, and plane geometry.

Part of the independent checker (:mod:`contactplan.pushing.checker`): it uses nothing but
numpy and the plan file, and keeps its own copies of the geometry (rotation, signed distance)
instead of the planner's, so that it can catch the planner's bugs instead of sharing them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PLAN_FORMAT = "contactplan.pushing.plan/1"
FORCE_EPS_N = 1e-9
"""A force of norm at most this (newtons) counts as zero."""


@dataclass(frozen=True)
class CheckTolerances:
    """Tolerances of :func:`check_plan`.

    Attributes:
        position_m: metres; boundary positions, sticking, contact distance, slider at rest.
        angle_rad: radians; boundary orientations, slider at rest.
        penetration_m: metres; allowed overlap of the pusher disk and the slider.
        dynamics: dimensionless; ‖w − κg‖ relative to max(‖w‖, 1e-3).
        limit_surface: dimensionless; allowed |‖g‖ − 1|.
        friction: dimensionless; friction-cone residuals relative to ‖F‖.
        segment_samples: number of samples on a free pusher segment (endpoints included).
        cost: dimensionless; the stated cost against the one recomputed from the knots,
            and the stated gaps against the stated cost and bound, relative to max(1, |cost|).
    """

    position_m: float = 1e-4
    angle_rad: float = 1e-3
    penetration_m: float = 1e-4
    dynamics: float = 2e-3
    limit_surface: float = 2e-3
    friction: float = 1e-4
    segment_samples: int = 20
    cost: float = 1e-5


@dataclass(frozen=True)
class Violation:
    """One failed check: at ``knot`` (None for the whole plan), ``value`` the measured error."""

    knot: int | None
    check: str
    message: str
    value: float


@dataclass(frozen=True)
class ParsedPlan:
    """The fields of a plan that the checks use, as arrays."""

    outline: np.ndarray
    parts: tuple[np.ndarray, ...]
    radius: float
    mu_pusher: float
    f_max: float
    tau_max: float
    start: np.ndarray
    goal: np.ndarray
    pusher_start: np.ndarray
    pusher_goal: np.ndarray
    times: np.ndarray
    poses: np.ndarray
    pushers: np.ndarray
    forces: np.ndarray
    faces: tuple[int | None, ...]
    modes: tuple[str | None, ...] = ()
    integration: str = "euler"

    def pusher_in_slider(self, k: int) -> np.ndarray:
        """Pusher centre at knot k in the slider frame."""
        return rotation(self.poses[k, 2]).T @ (self.pushers[k] - self.poses[k, :2])

    def pushing(self, k: int) -> bool:
        """Whether the force at knot k is non-zero."""
        return bool(np.linalg.norm(self.forces[k]) > FORCE_EPS_N)


class FormatError(Exception):
    """A malformed field; the message says which."""


# ------------------------------------------------------------------------- parsing


def parse(plan: object) -> tuple[ParsedPlan | None, list[Violation]]:
    """The plan as arrays, or None and the format violations."""
    try:
        fields = parse_header(plan)
        knots = field(plan, "knots", "plan")
        if not isinstance(knots, list) or not knots:
            raise FormatError("knots must be a non-empty list")
    except FormatError as exc:
        return None, [Violation(None, "format", str(exc), math.nan)]
    violations, rows = [], []
    for k, knot in enumerate(knots):
        try:
            rows.append(parse_knot(knot, k, len(fields["outline"])))
        except FormatError as exc:
            violations.append(Violation(k, "format", str(exc), math.nan))
    if violations:
        return None, violations
    times, poses, pushers, forces, faces, modes = zip(*rows)
    return (
        ParsedPlan(
            **fields,
            times=np.array(times),
            poses=np.array(poses),
            pushers=np.array(pushers),
            forces=np.array(forces),
            faces=tuple(faces),
            modes=tuple(modes),
        ),
        [],
    )


def parse_header(plan: object) -> dict:
    if field(plan, "format", "plan") != PLAN_FORMAT:
        raise FormatError(f"format must be {PLAN_FORMAT!r}, got {plan['format']!r}")
    slider = field(plan, "slider", "plan")
    outline = polygon(field(slider, "vertices", "slider"), "slider.vertices", convex=False)
    parts = field(slider, "parts", "slider")
    if not isinstance(parts, list) or not parts:
        raise FormatError("slider.parts must be a non-empty list")
    friction = field(plan, "friction", "plan")
    limit = field(plan, "limit_surface", "plan")
    integration = plan.get("integration", "euler")
    if integration not in ("euler", "trapezoidal"):
        raise FormatError(f"integration must be 'euler' or 'trapezoidal', got {integration!r}")
    return {
        "integration": integration,
        "outline": outline,
        "parts": tuple(polygon(part, f"slider.parts[{i}]", convex=True) for i, part in enumerate(parts)),
        "radius": positive(field(plan, "pusher_radius", "plan"), "pusher_radius"),
        "mu_pusher": non_negative(field(friction, "pusher", "friction"), "friction.pusher"),
        "f_max": positive(field(limit, "f_max", "limit_surface"), "limit_surface.f_max"),
        "tau_max": positive(field(limit, "tau_max", "limit_surface"), "limit_surface.tau_max"),
        "start": vector(field(plan, "start", "plan"), "start", 3),
        "goal": vector(field(plan, "goal", "plan"), "goal", 3),
        "pusher_start": vector(field(plan, "pusher_start", "plan"), "pusher_start", 2),
        "pusher_goal": vector(field(plan, "pusher_goal", "plan"), "pusher_goal", 2),
    }


def parse_knot(knot: object, k: int, n_faces: int) -> tuple:
    where = f"knot {k}"
    face = field(knot, "contact_face", where)
    valid_face = isinstance(face, int) and not isinstance(face, bool) and 0 <= face < n_faces
    if face is not None and not valid_face:
        raise FormatError(
            f"{where}: contact_face must be null or an integer in [0, {n_faces}), got {face!r}"
        )
    return (
        float(vector(field(knot, "t", where), f"{where}.t", None)),
        vector(field(knot, "slider", where), f"{where}.slider", 3),
        vector(field(knot, "pusher", where), f"{where}.pusher", 2),
        vector(field(knot, "force", where), f"{where}.force", 2),
        face,
        knot.get("mode") if isinstance(knot.get("mode"), str) else None,
    )


def field(mapping: object, key: str, where: str) -> object:
    if not isinstance(mapping, dict):
        raise FormatError(f"{where} must be an object, got {type(mapping).__name__}")
    if key not in mapping:
        raise FormatError(f"{where}: missing key {key!r}")
    return mapping[key]


def vector(value: object, where: str, length: int | None) -> np.ndarray:
    """A finite float array of shape (length,), or a finite scalar if length is None."""
    return array(value, where, () if length is None else (length,))


def array(value: object, where: str, shape: tuple[int | None, ...]) -> np.ndarray:
    if isinstance(value, (str, bytes, dict, bool)):
        raise FormatError(f"{where} must be numeric, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"{where} must be numeric: {exc}") from exc
    if arr.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, arr.shape)):
        raise FormatError(f"{where} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise FormatError(f"{where} contains NaN or infinity: {arr.tolist()}")
    return arr


def positive(value: object, where: str) -> float:
    number = float(vector(value, where, None))
    if number <= 0:
        raise FormatError(f"{where} must be positive, got {number}")
    return number


def non_negative(value: object, where: str) -> float:
    number = float(vector(value, where, None))
    if number < 0:
        raise FormatError(f"{where} must be non-negative, got {number}")
    return number


def polygon(value: object, where: str, convex: bool) -> np.ndarray:
    """A CCW polygon (n ≥ 3), convex if asked."""
    poly = array(value, where, (None, 2))
    if len(poly) < 3:
        raise FormatError(f"{where} needs at least 3 vertices, got {len(poly)}")
    edges = np.roll(poly, -1, axis=0) - poly
    if np.any(np.linalg.norm(edges, axis=1) == 0):
        raise FormatError(f"{where} has repeated consecutive vertices")
    if cross(poly, np.roll(poly, -1, axis=0)).sum() <= 0:
        raise FormatError(f"{where} is not counter-clockwise (non-positive area)")
    turns = cross(edges, np.roll(edges, -1, axis=0))
    if convex and np.any(turns < -1e-12 * np.max(np.abs(poly)) ** 2):
        raise FormatError(f"{where} is not convex")
    return poly


# ------------------------------------------------------------------------ geometry


def rotation(theta: float) -> np.ndarray:
    """R(θ); the checker's own copy (not :func:`contactplan.pushing.geometry.rotation`)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def wrap(angle: float) -> float:
    """The angle in [−π, π)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def closest_on_segments(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Closest point to ``point`` on each segment a[j] → b[j]; shape (m, 2)."""
    edges = b - a
    s = np.clip(np.einsum("ij,ij->i", point - a, edges) / np.einsum("ij,ij->i", edges, edges), 0.0, 1.0)
    return a + s[:, None] * edges


def outward_normals(poly: np.ndarray) -> np.ndarray:
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def convex_signed_distance(point: np.ndarray, poly: np.ndarray) -> float:
    """Signed distance from ``point`` to a convex CCW polygon (negative inside)."""
    offsets = np.einsum("ij,ij->i", point - poly, outward_normals(poly))
    if offsets.max() <= 0:
        return float(offsets.max())
    closest = closest_on_segments(point, poly, np.roll(poly, -1, axis=0))
    return float(np.linalg.norm(closest - point, axis=1).min())


def union_distance(point: np.ndarray, parts: tuple[np.ndarray, ...]) -> float:
    """Minimum over parts of the signed distance: exact outside the union, negative inside."""
    return min(convex_signed_distance(point, part) for part in parts)


def contact_point(point: np.ndarray, outline: np.ndarray, face: int | None) -> np.ndarray:
    """Point of face ``face`` (or, without a face, of the whole outline) closest to ``point``.

    The face matters next to a concave corner, where a disk touching one face can be
    exactly as far from the neighbouring face.
    """
    ends = np.roll(outline, -1, axis=0)
    if face is not None:
        return closest_on_segments(point, outline[face : face + 1], ends[face : face + 1])[0]
    closest = closest_on_segments(point, outline, ends)
    return closest[np.argmin(np.linalg.norm(closest - point, axis=1))]


