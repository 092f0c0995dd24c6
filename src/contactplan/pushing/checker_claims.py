"""The checker's check of what a plan claims: its cost, its lower bound and its gaps.

Part of the independent checker (:mod:`contactplan.pushing.checker`; numpy and the plan file
only). A plan that states a ``cost`` must state the weights it was computed with
(``certificate.problem_class.cost_weights``) and, for each non-collision mode, the face whose
line its distance term measures (``certificate.distance_faces``). The cost is recomputed
from the knots, with ρ = τ_max/f_max, V_j the outline's vertices and q the pusher centre in
the slider frame:

    J = Σ_k [w_vertex mean_j ‖ΔV_{j,k}‖² + w_force ‖λ_k‖² + w_pusher ‖Δq_k‖²] / ρ²
        + w_distance ρ Σ_{interior knots k of non-collision modes} 1/φ_k  +  C n,

λ_k = R̄_k⁻¹ (p_{k+1} − p_k) (R̄_k as in the dynamics check), φ_k = n_fᵀ(q_k − v_f) the distance
of the pusher centre to the line of the mode's face f, n the contacts (maximal runs of knots
of one mode with a contact face) and C = ``contact_cost``. A mode is a maximal run of
consecutive knots with the same ``mode``. Then, with L = ``lower_bound``: L ≤ J,
``gap`` = (J − L)/|L| and ``certificate.gap_variable`` = (J − L)/(L − C n) (null where
L ≤ C n), ``certificate.contacts`` = n.
"""

from __future__ import annotations

import math

import numpy as np

from contactplan.pushing.checker_model import CheckTolerances, FormatError, ParsedPlan, Violation, field, outward_normals, rotation, vector

WEIGHTS = ("w_vertex", "w_force", "contact_cost", "w_pusher", "w_distance")


def _runs(modes: tuple) -> list[tuple[int, int]]:
    """[first, last] knot indices of each maximal run of equal ``modes``."""
    runs, start = [], 0
    for k in range(1, len(modes) + 1):
        if k == len(modes) or modes[k] != modes[start] or modes[k] is None:
            runs.append((start, k - 1))
            start = k
    return runs


def _step_cost(plan: ParsedPlan, w: dict, k: int) -> float:
    """The bracket of the module docstring for the step from knot k to k + 1, over ρ²."""
    rho = plan.tau_max / plan.f_max
    R0, R1 = rotation(plan.poses[k, 2]), rotation(plan.poses[k + 1, 2])
    dp = plan.poses[k + 1, :2] - plan.poses[k, :2]
    vertices = plan.outline @ R1.T - plan.outline @ R0.T + dp
    mean = R0 if plan.integration == "euler" else 0.5 * (R0 + R1)
    force = np.linalg.solve(mean, dp)
    dq = plan.pusher_in_slider(k + 1) - plan.pusher_in_slider(k)
    squares = w["w_vertex"] * np.mean(np.sum(vertices**2, axis=1)) + w["w_force"] * force @ force + w["w_pusher"] * dq @ dq
    return float(squares) / rho**2


def recomputed_cost(plan: ParsedPlan, weights: dict, distance_faces: dict) -> tuple[float, int]:
    """(J, n) of the module docstring.

    Raises:
        FormatError: a non-collision mode has interior knots and no distance face, or its
            pusher is not in front of that face's line.
    """
    rho = plan.tau_max / plan.f_max
    total = sum(_step_cost(plan, weights, k) for k in range(len(plan.times) - 1))
    normals = outward_normals(plan.outline)
    contacts = 0
    for first, last in _runs(plan.modes):
        if plan.faces[first] is not None:
            contacts += 1
            continue
        if last - first < 2 or weights["w_distance"] == 0:
            continue
        face = distance_faces.get(plan.modes[first])
        if not (isinstance(face, int) and 0 <= face < len(plan.outline)):
            raise FormatError(f"certificate.distance_faces names no face for mode {plan.modes[first]!r}")
        for k in range(first + 1, last):
            phi = float(normals[face] @ (plan.pusher_in_slider(k) - plan.outline[face]))
            if phi <= 0:
                raise FormatError(f"knot {k}: the pusher is not in front of the line of face {face} (mode {plan.modes[first]!r})")
            total += weights["w_distance"] * rho / phi
    return total + weights["contact_cost"] * contacts, contacts


def _number(value: object, where: str) -> float | None:
    return None if value is None else float(vector(value, where, None))


def _weights(certificate: object) -> tuple[dict, dict]:
    problem = field(certificate, "problem_class", "certificate")
    stated = field(problem, "cost_weights", "certificate.problem_class")
    weights = {name: float(vector(field(stated, name, "cost_weights"), f"cost_weights.{name}", None)) for name in WEIGHTS}
    faces = field(certificate, "distance_faces", "certificate")
    if not isinstance(faces, dict):
        raise FormatError("certificate.distance_faces must be an object")
    return weights, faces


def check_claims(document: dict, plan: ParsedPlan, tol: CheckTolerances) -> list[Violation]:
    """Every disagreement between the plan's stated cost, bound and gaps, its knots and its
    stated weights (module docstring)."""
    try:
        cost = _number(document.get("cost"), "cost")
        bound = _number(document.get("lower_bound"), "lower_bound")
        gap = _number(document.get("gap"), "gap")
        if cost is None:
            if bound is not None or gap is not None:
                return [Violation(None, "bound", "a lower bound or gap is stated without a cost", math.nan)]
            return []
        weights, faces = _weights(document.get("certificate"))
        recomputed, contacts = recomputed_cost(plan, weights, faces)
    except FormatError as exc:
        return [Violation(None, "format", str(exc), math.nan)]
    slack = tol.cost * max(1.0, abs(cost))
    out = []
    if abs(recomputed - cost) > slack:
        out.append(Violation(None, "cost", f"stated cost {cost:.8g}, but the knots and weights give {recomputed:.8g}", abs(recomputed - cost)))
    if bound is None:
        if gap is not None:
            out.append(Violation(None, "gap", "a gap is stated without a lower bound", math.nan))
        return out
    if bound > cost + slack:
        out.append(Violation(None, "bound", f"lower bound {bound:.8g} above the cost {cost:.8g}", bound - cost))
    out += _gap_claims(document["certificate"], cost, bound, gap, weights["contact_cost"] * contacts, contacts, tol)
    return out


def _gap_claims(certificate: dict, cost: float, bound: float, gap: float | None, constant: float, contacts: int, tol: CheckTolerances) -> list[Violation]:
    out = []
    expected = (cost - bound) / abs(bound) if bound != 0 else math.inf
    if gap is None or not math.isclose(gap, expected, rel_tol=tol.cost, abs_tol=tol.cost):
        out.append(Violation(None, "gap", f"stated gap {gap!r}, but (cost − bound)/bound = {expected:.8g}", math.nan))
    variable = bound - constant
    expected_variable = (cost - bound) / variable if variable > 0 else None
    stated = certificate.get("gap_variable")
    same = stated is None if expected_variable is None else (
        isinstance(stated, (int, float)) and math.isclose(stated, expected_variable, rel_tol=tol.cost, abs_tol=tol.cost)
    )
    if not same:
        out.append(Violation(None, "gap", f"stated gap_variable {stated!r}, but (cost − bound)/(bound − C n) = {expected_variable!r}", math.nan))
    if certificate.get("contacts") != contacts:
        out.append(Violation(None, "gap", f"certificate.contacts {certificate.get('contacts')!r}, but the knots make {contacts}", math.nan))
    return out
