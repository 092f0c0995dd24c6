"""Independent checker of ``contactplan.pushing.plan/1`` files (see PLAN_FORMAT.md).

It reads nothing but the plan file and uses nothing but numpy, so that it can catch
planner bugs instead of sharing them (it keeps its own copies of the geometry, in
:mod:`contactplan.pushing.checker_model`). Notation: knot k has slider pose (p_k, θ_k) in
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
* ``cost``, ``bound``, ``gap``: a stated cost equals the one recomputed from the knots and the
  certificate's weights, a stated lower bound lies below it, and the stated gaps agree with
  both (:mod:`contactplan.pushing.checker_claims`).

Faces are the edges of the outline ``slider.vertices``: face i goes from vertex i to
vertex (i + 1) mod n, its outward normal is the edge direction rotated by −90°.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np

from contactplan.pushing.checker_claims import check_claims
from contactplan.pushing.checker_model import (
    FORCE_EPS_N,
    PLAN_FORMAT,
    CheckTolerances,
    ParsedPlan,
    Violation,
    closest_on_segments,
    contact_point,
    cross,
    outward_normals,
    parse,
    rotation,
    union_distance,
    wrap,
)

__all__ = ["FORCE_EPS_N", "PLAN_FORMAT", "CheckTolerances", "Violation", "check_plan", "check_plan_file"]

logger = logging.getLogger(__name__)

_MIN_TWIST = 1e-3


# ----------------------------------------------------------------------------- API


def check_plan(plan: dict, tol: CheckTolerances = CheckTolerances()) -> list[Violation]:
    """Every violation of the plan semantics of PLAN_FORMAT.md; empty if the plan is valid."""
    parsed, violations = parse(plan)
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
        violations.extend(check_claims(plan, parsed, tol))
    logger.debug("plan check: %d violation(s)", len(violations))
    return violations


def check_plan_file(path: str | Path, tol: CheckTolerances = CheckTolerances()) -> list[Violation]:
    """:func:`check_plan` on a JSON file; an unreadable or invalid file is a format violation."""
    try:
        plan = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return [Violation(None, "format", f"cannot read plan {path}: {exc}", math.nan)]
    return check_plan(plan, tol)


# -------------------------------------------------------------------------- checks


def _check_boundary(plan: ParsedPlan, tol: CheckTolerances) -> list[Violation]:
    last = len(plan.times) - 1
    targets = (
        (0, "start", plan.start, "pusher_start", plan.pusher_start),
        (last, "goal", plan.goal, "pusher_goal", plan.pusher_goal),
    )
    violations = []
    for k, pose_name, pose, pusher_name, pusher in targets:
        errors = (
            (f"slider position vs {pose_name}", np.linalg.norm(plan.poses[k, :2] - pose[:2]), tol.position_m),
            (f"slider angle vs {pose_name}", abs(wrap(plan.poses[k, 2] - pose[2])), tol.angle_rad),
            (f"pusher vs {pusher_name}", np.linalg.norm(plan.pushers[k] - pusher), tol.position_m),
        )
        violations += [
            Violation(k, "boundary", f"{what} off by {error:.3g}", float(error))
            for what, error, limit in errors
            if error > limit
        ]
    return violations


def _check_times(plan: ParsedPlan, tol: CheckTolerances) -> list[Violation]:
    steps = np.diff(plan.times)
    return [
        Violation(k, "time", f"t decreases from knot {k} to {k + 1} by {-step:.3g} s", float(-step))
        for k, step in enumerate(steps)
        if step < 0
    ]


def _check_penetration(plan: ParsedPlan, tol: CheckTolerances) -> list[Violation]:
    violations = []
    for k in range(len(plan.times)):
        violations += _penetration(plan, tol, k, [plan.pusher_in_slider(k)], "at the knot")
        if k + 1 < len(plan.times) and not plan.pushing(k) and _slider_at_rest(plan, tol, k):
            s = np.linspace(0.0, 1.0, tol.segment_samples)[1:-1, None]
            samples = (1 - s) * plan.pusher_in_slider(k) + s * plan.pusher_in_slider(k + 1)
            violations += _penetration(plan, tol, k, samples, f"on the segment to knot {k + 1}")
    return violations


def _penetration(plan: ParsedPlan, tol: CheckTolerances, k: int, points, where: str) -> list[Violation]:
    """One violation if the disk at any of ``points`` (slider frame) overlaps the slider."""
    depth = plan.radius - min(union_distance(point, plan.parts) for point in points)
    if depth <= tol.penetration_m:
        return []
    return [Violation(k, "penetration", f"pusher overlaps the slider by {depth:.3g} m {where}", depth)]


def _check_contact(plan: ParsedPlan, tol: CheckTolerances) -> list[Violation]:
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


def _touching(plan: ParsedPlan, tol: CheckTolerances, k: int, face: int) -> list[Violation]:
    a, b = plan.outline[face], plan.outline[(face + 1) % len(plan.outline)]
    centre = plan.pusher_in_slider(k)
    distance = float(np.linalg.norm(closest_on_segments(centre, a[None], b[None])[0] - centre))
    violations = []
    if abs(distance - plan.radius) > tol.position_m:
        gap = distance - plan.radius
        message = f"pusher is {gap:.3g} m from touching face {face}"
        violations.append(Violation(k, "contact", message, abs(gap)))
    side = float((centre - a) @ outward_normals(plan.outline)[face])
    if side <= 0:
        violations.append(Violation(k, "contact", f"pusher is on the inner side of face {face}", -side))
    return violations


def _friction(plan: ParsedPlan, tol: CheckTolerances, k: int, face: int) -> list[Violation]:
    R_k = rotation(plan.poses[k, 2])
    inward = R_k @ -outward_normals(plan.outline)[face]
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


def _check_dynamics(plan: ParsedPlan, tol: CheckTolerances) -> list[Violation]:
    violations = []
    for k in range(len(plan.times) - 1):
        if plan.pushing(k):
            violations += _quasi_static(plan, tol, k)
        elif not _slider_at_rest(plan, tol, k):
            step, turn = _slider_motion(plan, k)
            message = f"slider moves {step:.3g} m and turns {turn:.3g} rad without force"
            violations.append(Violation(k, "unforced_motion", message, max(step, turn)))
    return violations


def _quasi_static(plan: ParsedPlan, tol: CheckTolerances, k: int) -> list[Violation]:
    R_k = rotation(plan.poses[k, 2])
    rho = plan.tau_max / plan.f_max
    mean = R_k if plan.integration == "euler" else 0.5 * (R_k + rotation(plan.poses[k + 1, 2]))
    step = np.linalg.solve(mean, plan.poses[k + 1, :2] - plan.poses[k, :2])
    twist = np.append(step / rho, math.sin(plan.poses[k + 1, 2] - plan.poses[k, 2]))
    force = R_k.T @ plan.forces[k]
    torque = float(cross(contact_point(plan.pusher_in_slider(k), plan.outline, plan.faces[k]), force))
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


def _check_final_force(plan: ParsedPlan, tol: CheckTolerances) -> list[Violation]:
    last = len(plan.times) - 1
    if not plan.pushing(last):
        return []
    norm = float(np.linalg.norm(plan.forces[last]))
    return [Violation(last, "final_force", f"force of {norm:.3g} N at the last knot", norm)]


def _slider_motion(plan: ParsedPlan, k: int) -> tuple[float, float]:
    """Distance (m) and absolute angle (rad) the slider moves from knot k to k + 1."""
    step = float(np.linalg.norm(plan.poses[k + 1, :2] - plan.poses[k, :2]))
    return step, abs(wrap(plan.poses[k + 1, 2] - plan.poses[k, 2]))


def _slider_at_rest(plan: ParsedPlan, tol: CheckTolerances, k: int) -> bool:
    """Whether the slider pose is the same at knots k and k + 1, within tolerance."""
    step, turn = _slider_motion(plan, k)
    return step <= tol.position_m and turn <= tol.angle_rad
