"""A reference cost for the gap: the best of many local NLP solves from random starts.

The planner's gap (cost − lower bound)/lower bound has two causes: the bound may be below
the optimum (the relaxation's part) and the rounded plan may be above it (the rounding's
part). The optimum is unknown, but any feasible plan's cost is an upper bound on it, so
the best plan found by a stronger search splits the gap:

    bound's part    = (reference − lower bound) / lower bound   (an upper estimate),
    rounding's part = (cost − reference) / lower bound          (≤ 0: rounding beat the search).

The search: from each of ``starts`` random starts, SNOPT on the exact complementarity QCQP
and SNOPT along the complementarity homotopy f·g ≤ ε → 0
(:func:`~contactplan.implicit.planner.solve_homotopy`; from random starts it finds much
better plans than the direct solve: push 0.89 against 1.6–1.9), keeping the better. The
starts are drawn independently of the relaxation: every box
moves from its start to its target along a random monotone schedule (unset target
coordinates stay at the start), every finger from its start to its target (or back to its
start) along another, plus Gaussian noise of a tenth of the length scale; forces are
uniform in [0, 0.5] m·g, slacks zero, body-frame finger positions consistent with the
world ones. Deterministic for a given ``seed``.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from contactplan.errors import InputError
from contactplan.implicit.link import LinkFinger
from contactplan.implicit.system import Task
from contactplan.implicit.transcription import Transcription, build_transcription

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReferenceResult:
    """Outcome of the random-start search.

    Attributes:
        best_cost: least cost of a feasible local solution (non-dimensional), ``None`` if
            no start reached a feasible point.
        costs: cost of every start that reached a feasible point, in start order.
        starts: number of starts tried.
        seconds: wall time of the whole search.
        best_values: decision-variable values of the best solution (``None`` if none).
    """

    best_cost: float | None
    costs: tuple[float, ...]
    starts: int
    seconds: float
    best_values: np.ndarray | None = None

    @property
    def feasible(self) -> int:
        return len(self.costs)


def _schedule(rng: np.random.Generator, knots: int) -> np.ndarray:
    """A random monotone profile from 0 (knot 0) to 1 (last knot)."""
    inner = np.sort(rng.uniform(0.0, 1.0, knots - 2))
    return np.concatenate([[0.0], inner, [1.0]])


def random_start(transcription: Transcription, rng: np.random.Generator) -> np.ndarray:
    """One random start (see the module docstring), ordered as the program's variables."""
    from pydrake.symbolic import Variable

    task = transcription.task
    L, N = task.length_scale, task.horizon
    values: dict = {}

    def put(var, value: float) -> None:
        if isinstance(var, Variable):
            values[var.get_id()] = float(value)

    poses = {}
    for body in task.bodies:
        target = next((t for t in task.body_targets if t.body == body.name), None)
        start = np.array(body.pose, dtype=float)
        goal = start.copy()
        for i, key in enumerate(("x", "y", "theta")):
            if target is not None and getattr(target, key) is not None:
                goal[i] = getattr(target, key)
        profile = _schedule(rng, N)
        poses[body.name] = start + np.outer(profile, goal - start)
        for k, knot in enumerate(transcription.knots):
            x, y, theta = poses[body.name][k]
            pose = knot.bodies[body.name]
            for var, value in ((pose.x, x / L), (pose.y, y / L), (pose.c, math.cos(theta)), (pose.s, math.sin(theta))):
                put(var, value)
    fingers = {}
    for finger in task.fingers:
        target = next((t for t in task.finger_targets if t.finger == finger.name), None)
        start = np.array(finger.position, dtype=float)
        goal = start.copy()
        for i, key in enumerate(("x", "y")):
            if target is not None and getattr(target, key) is not None:
                goal[i] = getattr(target, key)
        if isinstance(finger, LinkFinger):
            goal_angle = math.atan2(goal[1] - finger.base[1], goal[0] - finger.base[0])
            goal_angle += 2 * math.pi * round((finger.angle - goal_angle) / (2 * math.pi))
            angles = finger.angle + _schedule(rng, N) * (goal_angle - finger.angle) + rng.normal(0.0, 0.1, N)
            angles[0] = finger.angle
            fingers[finger.name] = np.array([finger.tip(q) for q in angles])
            for k, knot in enumerate(transcription.knots):
                for var, value in zip(knot.joints[finger.name], (math.cos(angles[k]), math.sin(angles[k]))):
                    put(var, value)
            continue
        path = start + np.outer(_schedule(rng, N), goal - start) + rng.normal(0.0, 0.1 * L, (N, 2))
        path[0] = start
        fingers[finger.name] = path
        for k, knot in enumerate(transcription.knots):
            for var, value in zip(knot.fingers[finger.name], path[k] / L):
                put(var, value)
    for k, knot in enumerate(transcription.knots):
        for contact in task.contacts:
            ck = knot.contacts[contact.name]
            put(ck.lambda_n, rng.uniform(0.0, 0.5))
            for var in np.ravel(ck.lambda_f):
                put(var, rng.uniform(0.0, 0.5 * contact.friction))
            if contact.name in knot.finger_in_body:
                x, y, theta = poses[contact.body][k]
                dx, dy = fingers[contact.finger][k] - (x, y)
                c, s = math.cos(theta), math.sin(theta)
                for var, value in zip(knot.finger_in_body[contact.name], (c * dx + s * dy, -s * dx + c * dy)):
                    put(var, value / L)
    return np.array([values.get(v.get_id(), 0.0) for v in transcription.prog.decision_variables()])


def reference_search(task: Task, starts: int = 20, seed: int = 0) -> ReferenceResult:
    """Best of ``starts`` local solves of ``task``'s exact QCQP from random starts.

    Raises:
        InputError: ``starts`` < 1.
    """
    from contactplan.implicit.planner import solve_homotopy, solve_local

    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise InputError(f"reference starts must be an integer ≥ 1; got {starts!r}.")
    tick = time.perf_counter()
    transcription = build_transcription(task)
    relaxed = {0.0: transcription}

    def build(tolerance: float) -> Transcription:
        if tolerance not in relaxed:
            relaxed[tolerance] = build_transcription(task, complementarity_tolerance=tolerance)
        return relaxed[tolerance]

    rng = np.random.default_rng(seed)
    costs, best, best_values = [], math.inf, None
    for index in range(starts):
        guess = random_start(transcription, rng)
        found = [r for r, _ in (solve_local(transcription.prog, guess, "snopt"),
                                solve_homotopy(build, transcription, guess, "snopt"))
                 if r is not None and r.is_success()]
        if not found:
            log.info("%s: reference start %d found no feasible point", task.name, index)
            continue
        result = min(found, key=lambda r: r.get_optimal_cost())
        cost = float(result.get_optimal_cost())
        costs.append(cost)
        if cost < best:
            best, best_values = cost, np.asarray(result.get_x_val(), dtype=float)
    seconds = time.perf_counter() - tick
    log.info("%s: reference %s from %d / %d feasible starts in %.1f s", task.name,
             f"{best:.6g}" if costs else "none", len(costs), starts, seconds)
    return ReferenceResult(best_cost=best if costs else None, costs=tuple(costs), starts=starts,
                           seconds=seconds, best_values=best_values)
