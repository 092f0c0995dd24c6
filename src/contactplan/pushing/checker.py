"""Independent checker of ``contactplan.pushing.plan/1`` files (see PLAN_FORMAT.md).

It reads nothing but the plan file and uses nothing but numpy, so that it can catch
planner bugs instead of sharing them. Notation: knot k has slider pose (p_k, θ_k) in
the world frame W, R_k = R(θ_k), pusher centre c_k in W, force F_k in W applied over
[t_k, t_{k+1}], pusher radius R, slider frame S. Checked, with :class:`CheckTolerances`:

* ``format``: required keys present, right format string, finite numbers, valid
  polygons (CCW outline, convex CCW parts) and contact faces.
* ``boundary``: knot 0 at ``start`` / ``pusher_start``, last knot at ``goal`` /
  ``pusher_goal`` (angles modulo 2π).
* ``time``: t_{k+1} ≥ t_k.
* ``penetration``: d(c_k^S) ≥ R − tol, d the signed distance to the union of the
  convex ``parts``, c^S = R_kᵀ(c_k − p_k); also sampled along the segment c_k^S → c_{k+1}^S
  on intervals with F_k = 0 and a slider at rest (the pusher moves freely around it).
* ``contact``: F_k ≠ 0 (‖F_k‖ > 1e-9 N) requires ``contact_face`` = i; whenever a face
  is given, the distance from c_k^S to face segment i equals R and c_k^S lies on its
  outer side.
* ``sticking``: F_k ≠ 0 ⇒ c_k^S = c_{k+1}^S.
* ``friction``: F_k ≠ 0 ⇒ F·n ≥ 0 and |F·t| ≤ μ_pusher F·n, n the inward normal of
  face i in W; both residuals are relative to ‖F_k‖.
* ``dynamics``: w_k = (R̄_k⁻¹(p_{k+1} − p_k)/ρ, sin(θ_{k+1} − θ_k)), ρ = τ_max/f_max,
  R̄_k = R_k (``integration`` "euler", the default) or ½ (R_k + R_{k+1}) ("trapezoidal"), is a
  non-negative multiple of g_k = (R_kᵀF_k/f_max, τ_k/τ_max), τ_k = p_c × R_kᵀF_k, p_c the
  point of the contact face closest to c_k^S: with κ = max(0, w·g/g·g),
  ‖w − κg‖ ≤ tol · max(‖w‖, 1e-3).
* ``limit_surface``: F_k ≠ 0 ⇒ |‖g_k‖ − 1| ≤ tol.
* ``unforced_motion``: F_k = 0 ⇒ ‖p_{k+1} − p_k‖ and |θ_{k+1} − θ_k| within tolerance.
* ``final_force``: the force at the last knot (which has no interval) is zero.

Faces are the edges of the outline ``slider.vertices``: face i goes from vertex i to
vertex (i + 1) mod n, its outward normal is the edge direction rotated by −90°.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

logger = logging.getLogger(__name__)

PLAN_FORMAT = "contactplan.pushing.plan/1"
FORCE_EPS_N = 1e-9
"""A force of norm at most this (newtons) counts as zero."""
_MIN_TWIST = 1e-3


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
    """

    position_m: float = 1e-4
    angle_rad: float = 1e-3
    penetration_m: float = 1e-4
    dynamics: float = 2e-3
    limit_surface: float = 2e-3
    friction: float = 1e-4
    segment_samples: int = 20


@dataclass(frozen=True)
class Violation:
    """One failed check: at ``knot`` (None for the whole plan), ``value`` the measured error."""

    knot: int | None
    check: str
    message: str
    value: float


@dataclass(frozen=True)
class _Plan:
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
    integration: str = "euler"

    def pusher_in_slider(self, k: int) -> np.ndarray:
        """Pusher centre at knot k in the slider frame."""
        return _rotation(self.poses[k, 2]).T @ (self.pushers[k] - self.poses[k, :2])

    def pushing(self, k: int) -> bool:
        """Whether the force at knot k is non-zero."""
        return bool(np.linalg.norm(self.forces[k]) > FORCE_EPS_N)


class _FormatError(Exception):
    """A malformed field; the message says which."""


# ----------------------------------------------------------------------------- API


def check_plan(plan: dict, tol: CheckTolerances = CheckTolerances()) -> list[Violation]:
    """Every violation of the plan semantics of PLAN_FORMAT.md; empty if the plan is valid."""
    parsed, violations = _parse(plan)
    if parsed is not None:
        for check in (
            _check_boundary,
            _check_times,
            _check_penetration,
            _check_contact,
            _check_dynamics,
            _check_final_force,
        ):
            violations.extend(check(parsed, tol))
    logger.debug("plan check: %d violation(s)", len(violations))
    return violations


def check_plan_file(path: str | Path, tol: CheckTolerances = CheckTolerances()) -> list[Violation]:
    """:func:`check_plan` on a JSON file; an unreadable or invalid file is a format violation."""
    try:
        plan = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return [Violation(None, "format", f"cannot read plan {path}: {exc}", math.nan)]
    return check_plan(plan, tol)


# ------------------------------------------------------------------------- parsing


def _parse(plan: object) -> tuple[_Plan | None, list[Violation]]:
    """The plan as arrays, or None and the format violations."""
    try:
        fields = _parse_header(plan)
        knots = _field(plan, "knots", "plan")
        if not isinstance(knots, list) or not knots:
            raise _FormatError("knots must be a non-empty list")
    except _FormatError as exc:
        return None, [Violation(None, "format", str(exc), math.nan)]
    violations, rows = [], []
    for k, knot in enumerate(knots):
        try:
            rows.append(_parse_knot(knot, k, len(fields["outline"])))
        except _FormatError as exc:
            violations.append(Violation(k, "format", str(exc), math.nan))
    if violations:
        return None, violations
    times, poses, pushers, forces, faces = zip(*rows)
    return (
        _Plan(
            **fields,
            times=np.array(times),
            poses=np.array(poses),
            pushers=np.array(pushers),
            forces=np.array(forces),
            faces=tuple(faces),
        ),
        [],
    )


def _parse_header(plan: object) -> dict:
    if _field(plan, "format", "plan") != PLAN_FORMAT:
        raise _FormatError(f"format must be {PLAN_FORMAT!r}, got {plan['format']!r}")
    slider = _field(plan, "slider", "plan")
    outline = _polygon(_field(slider, "vertices", "slider"), "slider.vertices", convex=False)
    parts = _field(slider, "parts", "slider")
    if not isinstance(parts, list) or not parts:
        raise _FormatError("slider.parts must be a non-empty list")
    friction = _field(plan, "friction", "plan")
    limit = _field(plan, "limit_surface", "plan")
    integration = plan.get("integration", "euler")
    if integration not in ("euler", "trapezoidal"):
        raise _FormatError(f"integration must be 'euler' or 'trapezoidal', got {integration!r}")
    return {
        "integration": integration,
        "outline": outline,
        "parts": tuple(_polygon(part, f"slider.parts[{i}]", convex=True) for i, part in enumerate(parts)),
        "radius": _positive(_field(plan, "pusher_radius", "plan"), "pusher_radius"),
        "mu_pusher": _non_negative(_field(friction, "pusher", "friction"), "friction.pusher"),
        "f_max": _positive(_field(limit, "f_max", "limit_surface"), "limit_surface.f_max"),
        "tau_max": _positive(_field(limit, "tau_max", "limit_surface"), "limit_surface.tau_max"),
        "start": _vector(_field(plan, "start", "plan"), "start", 3),
        "goal": _vector(_field(plan, "goal", "plan"), "goal", 3),
        "pusher_start": _vector(_field(plan, "pusher_start", "plan"), "pusher_start", 2),
        "pusher_goal": _vector(_field(plan, "pusher_goal", "plan"), "pusher_goal", 2),
    }


def _parse_knot(knot: object, k: int, n_faces: int) -> tuple:
    where = f"knot {k}"
    face = _field(knot, "contact_face", where)
    valid_face = isinstance(face, int) and not isinstance(face, bool) and 0 <= face < n_faces
    if face is not None and not valid_face:
        raise _FormatError(
            f"{where}: contact_face must be null or an integer in [0, {n_faces}), got {face!r}"
        )
    return (
        float(_vector(_field(knot, "t", where), f"{where}.t", None)),
        _vector(_field(knot, "slider", where), f"{where}.slider", 3),
        _vector(_field(knot, "pusher", where), f"{where}.pusher", 2),
        _vector(_field(knot, "force", where), f"{where}.force", 2),
        face,
    )


def _field(mapping: object, key: str, where: str) -> object:
    if not isinstance(mapping, dict):
        raise _FormatError(f"{where} must be an object, got {type(mapping).__name__}")
    if key not in mapping:
        raise _FormatError(f"{where}: missing key {key!r}")
    return mapping[key]


def _vector(value: object, where: str, length: int | None) -> np.ndarray:
    """A finite float array of shape (length,), or a finite scalar if length is None."""
    return _array(value, where, () if length is None else (length,))


def _array(value: object, where: str, shape: tuple[int | None, ...]) -> np.ndarray:
    if isinstance(value, (str, bytes, dict, bool)):
        raise _FormatError(f"{where} must be numeric, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise _FormatError(f"{where} must be numeric: {exc}") from exc
    if arr.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, arr.shape)):
        raise _FormatError(f"{where} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise _FormatError(f"{where} contains NaN or infinity: {arr.tolist()}")
    return arr


def _positive(value: object, where: str) -> float:
    number = float(_vector(value, where, None))
    if number <= 0:
        raise _FormatError(f"{where} must be positive, got {number}")
    return number


def _non_negative(value: object, where: str) -> float:
    number = float(_vector(value, where, None))
    if number < 0:
        raise _FormatError(f"{where} must be non-negative, got {number}")
    return number


def _polygon(value: object, where: str, convex: bool) -> np.ndarray:
    """A CCW polygon (n ≥ 3), convex if asked."""
    poly = _array(value, where, (None, 2))
    if len(poly) < 3:
        raise _FormatError(f"{where} needs at least 3 vertices, got {len(poly)}")
    edges = np.roll(poly, -1, axis=0) - poly
    if np.any(np.linalg.norm(edges, axis=1) == 0):
        raise _FormatError(f"{where} has repeated consecutive vertices")
    if _cross(poly, np.roll(poly, -1, axis=0)).sum() <= 0:
        raise _FormatError(f"{where} is not counter-clockwise (non-positive area)")
    turns = _cross(edges, np.roll(edges, -1, axis=0))
    if convex and np.any(turns < -1e-12 * np.max(np.abs(poly)) ** 2):
        raise _FormatError(f"{where} is not convex")
    return poly


# ------------------------------------------------------------------------ geometry


def _rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _wrap(angle: float) -> float:
    """The angle in [−π, π)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _closest_on_segments(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Closest point to ``point`` on each segment a[j] → b[j]; shape (m, 2)."""
    edges = b - a
    s = np.clip(np.einsum("ij,ij->i", point - a, edges) / np.einsum("ij,ij->i", edges, edges), 0.0, 1.0)
    return a + s[:, None] * edges


def _outward_normals(poly: np.ndarray) -> np.ndarray:
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def _convex_signed_distance(point: np.ndarray, poly: np.ndarray) -> float:
    """Signed distance from ``point`` to a convex CCW polygon (negative inside)."""
    offsets = np.einsum("ij,ij->i", point - poly, _outward_normals(poly))
    if offsets.max() <= 0:
        return float(offsets.max())
    closest = _closest_on_segments(point, poly, np.roll(poly, -1, axis=0))
    return float(np.linalg.norm(closest - point, axis=1).min())


def _union_distance(point: np.ndarray, parts: tuple[np.ndarray, ...]) -> float:
    """Minimum over parts of the signed distance: exact outside the union, negative inside."""
    return min(_convex_signed_distance(point, part) for part in parts)


def _contact_point(point: np.ndarray, outline: np.ndarray, face: int | None) -> np.ndarray:
    """Point of face ``face`` (or, without a face, of the whole outline) closest to ``point``.

    The face matters next to a concave corner, where a disk touching one face can be
    exactly as far from the neighbouring face.
    """
    ends = np.roll(outline, -1, axis=0)
    if face is not None:
        return _closest_on_segments(point, outline[face : face + 1], ends[face : face + 1])[0]
    closest = _closest_on_segments(point, outline, ends)
    return closest[np.argmin(np.linalg.norm(closest - point, axis=1))]


# -------------------------------------------------------------------------- checks


def _check_boundary(plan: _Plan, tol: CheckTolerances) -> list[Violation]:
    last = len(plan.times) - 1
    targets = (
        (0, "start", plan.start, "pusher_start", plan.pusher_start),
        (last, "goal", plan.goal, "pusher_goal", plan.pusher_goal),
    )
    violations = []
    for k, pose_name, pose, pusher_name, pusher in targets:
        errors = (
            (f"slider position vs {pose_name}", np.linalg.norm(plan.poses[k, :2] - pose[:2]), tol.position_m),
            (f"slider angle vs {pose_name}", abs(_wrap(plan.poses[k, 2] - pose[2])), tol.angle_rad),
            (f"pusher vs {pusher_name}", np.linalg.norm(plan.pushers[k] - pusher), tol.position_m),
        )
        violations += [
            Violation(k, "boundary", f"{what} off by {error:.3g}", float(error))
            for what, error, limit in errors
            if error > limit
        ]
    return violations


def _check_times(plan: _Plan, tol: CheckTolerances) -> list[Violation]:
    steps = np.diff(plan.times)
    return [
        Violation(k, "time", f"t decreases from knot {k} to {k + 1} by {-step:.3g} s", float(-step))
        for k, step in enumerate(steps)
        if step < 0
    ]


def _check_penetration(plan: _Plan, tol: CheckTolerances) -> list[Violation]:
    violations = []
    for k in range(len(plan.times)):
        violations += _penetration(plan, tol, k, [plan.pusher_in_slider(k)], "at the knot")
        if k + 1 < len(plan.times) and not plan.pushing(k) and _slider_at_rest(plan, tol, k):
            s = np.linspace(0.0, 1.0, tol.segment_samples)[1:-1, None]
            samples = (1 - s) * plan.pusher_in_slider(k) + s * plan.pusher_in_slider(k + 1)
            violations += _penetration(plan, tol, k, samples, f"on the segment to knot {k + 1}")
    return violations


def _penetration(plan: _Plan, tol: CheckTolerances, k: int, points, where: str) -> list[Violation]:
    """One violation if the disk at any of ``points`` (slider frame) overlaps the slider."""
    depth = plan.radius - min(_union_distance(point, plan.parts) for point in points)
    if depth <= tol.penetration_m:
        return []
    return [Violation(k, "penetration", f"pusher overlaps the slider by {depth:.3g} m {where}", depth)]


def _check_contact(plan: _Plan, tol: CheckTolerances) -> list[Violation]:
    violations = []
    for k, face in enumerate(plan.faces):
        if face is not None:
            violations += _touching(plan, tol, k, face)
        if not plan.pushing(k) or k + 1 == len(plan.times):
            continue
        if face is None:
            norm = float(np.linalg.norm(plan.forces[k]))
            violations.append(Violation(k, "contact", f"force of {norm:.3g} N without contact_face", norm))
        else:
            violations += _friction(plan, tol, k, face)
        slip = float(np.linalg.norm(plan.pusher_in_slider(k + 1) - plan.pusher_in_slider(k)))
        if slip > tol.position_m:
            violations.append(Violation(k, "sticking", f"pusher slides {slip:.3g} m on the slider", slip))
    return violations


def _touching(plan: _Plan, tol: CheckTolerances, k: int, face: int) -> list[Violation]:
    a, b = plan.outline[face], plan.outline[(face + 1) % len(plan.outline)]
    centre = plan.pusher_in_slider(k)
    distance = float(np.linalg.norm(_closest_on_segments(centre, a[None], b[None])[0] - centre))
    violations = []
    if abs(distance - plan.radius) > tol.position_m:
        gap = distance - plan.radius
        message = f"pusher is {gap:.3g} m from touching face {face}"
        violations.append(Violation(k, "contact", message, abs(gap)))
    side = float((centre - a) @ _outward_normals(plan.outline)[face])
    if side <= 0:
        violations.append(Violation(k, "contact", f"pusher is on the inner side of face {face}", -side))
    return violations


def _friction(plan: _Plan, tol: CheckTolerances, k: int, face: int) -> list[Violation]:
    rotation = _rotation(plan.poses[k, 2])
    inward = rotation @ -_outward_normals(plan.outline)[face]
    tangent = np.array([-inward[1], inward[0]])
    force = plan.forces[k]
    norm = np.linalg.norm(force)
    normal, tangential = force @ inward / norm, abs(force @ tangent) / norm
    excess = max(-normal, tangential - plan.mu_pusher * normal)
    if excess <= tol.friction:
        return []
    message = (
        f"force outside the friction cone of face {face}: normal {normal:.3g}, "
        f"tangential {tangential:.3g} (fractions of ‖F‖)"
    )
    return [Violation(k, "friction", message, float(excess))]


def _check_dynamics(plan: _Plan, tol: CheckTolerances) -> list[Violation]:
    violations = []
    for k in range(len(plan.times) - 1):
        if plan.pushing(k):
            violations += _quasi_static(plan, tol, k)
        elif not _slider_at_rest(plan, tol, k):
            step, turn = _slider_motion(plan, k)
            message = f"slider moves {step:.3g} m and turns {turn:.3g} rad without force"
            violations.append(Violation(k, "unforced_motion", message, max(step, turn)))
    return violations


def _quasi_static(plan: _Plan, tol: CheckTolerances, k: int) -> list[Violation]:
    rotation = _rotation(plan.poses[k, 2])
    rho = plan.tau_max / plan.f_max
    mean = rotation if plan.integration == "euler" else 0.5 * (rotation + _rotation(plan.poses[k + 1, 2]))
    step = np.linalg.solve(mean, plan.poses[k + 1, :2] - plan.poses[k, :2])
    twist = np.append(step / rho, math.sin(plan.poses[k + 1, 2] - plan.poses[k, 2]))
    force = rotation.T @ plan.forces[k]
    torque = float(_cross(_contact_point(plan.pusher_in_slider(k), plan.outline, plan.faces[k]), force))
    normal = np.append(force / plan.f_max, torque / plan.tau_max)
    violations = []
    off_surface = abs(float(np.linalg.norm(normal)) - 1.0)
    if off_surface > tol.limit_surface:
        message = f"‖g‖ = {np.linalg.norm(normal):.4g}, the force is not on the limit surface"
        violations.append(Violation(k, "limit_surface", message, off_surface))
    kappa = max(0.0, float(twist @ normal) / float(normal @ normal))
    residual = float(np.linalg.norm(twist - kappa * normal)) / max(float(np.linalg.norm(twist)), _MIN_TWIST)
    if residual > tol.dynamics:
        message = (
            f"twist {np.round(twist, 6).tolist()} is not a non-negative multiple of "
            f"g = {np.round(normal, 6).tolist()}"
        )
        violations.append(Violation(k, "dynamics", message, residual))
    return violations


def _check_final_force(plan: _Plan, tol: CheckTolerances) -> list[Violation]:
    last = len(plan.times) - 1
    if not plan.pushing(last):
        return []
    norm = float(np.linalg.norm(plan.forces[last]))
    return [Violation(last, "final_force", f"force of {norm:.3g} N at the last knot", norm)]


def _slider_motion(plan: _Plan, k: int) -> tuple[float, float]:
    """Distance (m) and absolute angle (rad) the slider moves from knot k to k + 1."""
    step = float(np.linalg.norm(plan.poses[k + 1, :2] - plan.poses[k, :2]))
    return step, abs(_wrap(plan.poses[k + 1, 2] - plan.poses[k, 2]))


def _slider_at_rest(plan: _Plan, tol: CheckTolerances, k: int) -> bool:
    """Whether the slider pose is the same at knots k and k + 1, within tolerance."""
    step, turn = _slider_motion(plan, k)
    return step <= tol.position_m and turn <= tol.angle_rad
