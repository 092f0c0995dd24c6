"""The continuous variables of a plan's fixed mode sequence, solved again from a given state.

With the plan's sequence of contacted faces fixed, what is left is a chain of contacts:
contact j on face f_j (geometry and contact range from :func:`~contactplan.pushing.graph.face_modes`)
with K_j knots of slider pose (θ_k, p_k), one contact point a_j, and per step a pusher force
f = −n + f_t,k t (normal component 1, |f_t| ≤ margin · μ) and a scale s_k ≥ 0. In the
planner's non-dimensional units the step's twist is V_k = s_k ∇H(w_k), w_k = (f, r(a) × f),
H the force–motion model (:mod:`contactplan.pushing.force_motion`: the quartic fitted to the
exact limit surface, or the planner's ellipsoid), and the knots follow the trapezoidal rule
p_{k+1} − p_k = ½ (R(θ_k) + R(θ_{k+1})) V_xy, sin(θ_{k+1} − θ_k) = V_ω (the checker's
semantics). Consecutive contacts share the resting pose; the first starts at the given pose,
the last ends at the goal. Cost Σ ‖V_k‖² + w_f f_t². :func:`resolve_sequence` solves it with
SNOPT from the plan's own knots (resampled), within the friction margin, then larger ones,
and if none reaches the goal, minimizes the distance to it (reported). Used

* before execution, with more knots per contact (steps of at most ``step_rotation_rad``):
  a reference inside the friction cone that a controller can track;
* during execution, from the measured state, after each contact and during contacts.

Free motion between contacts: :mod:`contactplan.pushing.sequence_free`. The plan states the
original friction coefficient; its forces satisfy the smaller cone.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from contactplan.errors import ContactPlanError, InputError
from contactplan.pushing.config import ModelOptions, PhysicsConfig, PushingConfig
from contactplan.pushing.geometry import Slider
from contactplan.pushing.graph import face_modes
from contactplan.pushing.modes import FaceContactMode, symbolic
from contactplan.pushing.plan import physical_knots, problem_header
from contactplan.pushing.problem import PushingProblem, rotation
from contactplan.pushing.reference import contact_intervals, interpolate_knots
from contactplan.pushing.sequence_free import clear_of, free_path
from contactplan.pushing.sequence_options import SequenceConfig, SequenceSolution, SequenceStatus  # noqa: F401 (re-exported)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Segment:
    """A run of consecutive knots of one mode: ``face`` None for free motion."""

    mode: str
    face: int | None
    knots: tuple[int, ...]


def model_of(name: str, document: dict, rho: float):
    """The force–motion model ``name`` of the plan's slider, in the units of ``rho``."""
    from contactplan.pushing.force_motion import EllipsoidalSurface, quartic_surface

    if name == "ellipsoid":
        return EllipsoidalSurface()
    return quartic_surface([np.asarray(part, dtype=float) for part in document["slider"]["parts"]], rho)


def segments(document: dict) -> list[Segment]:
    """The plan's modes in order, as runs of knots with the same ``mode`` name."""
    result: list[Segment] = []
    for k, knot in enumerate(document["knots"]):
        face = knot.get("contact_face")
        face = None if face is None else int(face)
        if result and result[-1].mode == knot["mode"]:
            result[-1] = Segment(result[-1].mode, result[-1].face, result[-1].knots + (k,))
        else:
            result.append(Segment(knot["mode"], face, (k,)))
    return result


def _problem(document: dict, config: SequenceConfig, pose, pusher) -> PushingProblem:
    geometry = document["slider"]
    # The plan's own outline: its face indices are the plan's contact faces.
    slider = Slider(
        str(geometry.get("name", "slider")),
        tuple(np.asarray(part, dtype=float) for part in geometry["parts"]),
        np.asarray(geometry["vertices"], dtype=float),
    )
    physics = PhysicsConfig(
        mass_kg=float(document["mass"]),
        friction_table=float(document["friction"]["table"]),
        friction_pusher=config.friction_margin * float(document["friction"]["pusher"]),
        pusher_radius_m=float(document["pusher_radius"]),
    )
    settings = PushingConfig(
        physics=physics,
        model=ModelOptions(integration="trapezoidal", workspace_m=config.workspace_m, max_step_rotation_rad=config.max_step_rotation_rad),
    )
    goal = np.asarray(document["goal"], dtype=float)
    radius = float(document["pusher_radius"])
    p_SG = rotation(goal[2]).T @ (np.asarray(document["pusher_goal"], dtype=float) - goal[:2])
    pusher_goal = goal[:2] + rotation(goal[2]) @ clear_of(document["slider"]["parts"], p_SG, radius + config.pusher_clearance_m)
    return PushingProblem(slider, np.asarray(pose, dtype=float), goal, np.asarray(pusher, dtype=float), pusher_goal, settings)


class _Chain:
    """The NLP of the contacts of ``segments[first:]`` from ``problem.start`` to its goal."""

    def __init__(self, problem: PushingProblem, document: dict, segs: list[Segment], config: SequenceConfig, progress: float | None = None) -> None:
        self.problem, self.document, self.segments, self.config = problem, document, segs, config
        self.progress = progress
        self.model = model_of(config.model, document, problem.rho)
        self.contacts = [j for j, s in enumerate(segs) if s.face is not None]
        by_face = {m.face: m for m in face_modes(problem)}
        rho = problem.rho
        self.modes: dict[str, FaceContactMode] = {}
        self.knots: list[int] = []
        start, goal = problem.start, problem.goal
        for n, j in enumerate(self.contacts):
            seg = segs[j]
            if seg.face not in by_face:
                raise InputError(f"face {seg.face} of the plan cannot be touched by its pusher")
            turn = abs(document["knots"][seg.knots[-1]]["slider"][2] - document["knots"][seg.knots[0]]["slider"][2])
            if n == 0 and progress is not None:
                turn *= 1.0 - progress
            count = int(np.clip(math.ceil(turn / config.step_rotation_rad) + 1, config.min_knots, config.max_knots))
            first = (start[0] / rho, start[1] / rho, math.cos(start[2]), math.sin(start[2])) if n == 0 else None
            last = (goal[0] / rho, goal[1] / rho, math.cos(goal[2]), math.sin(goal[2])) if n == len(self.contacts) - 1 else None
            mode = replace(by_face[seg.face], name=seg.mode, num_knots=count, first_pose=first, last_pose=last)
            if n == 0 and progress is not None:  # the pusher is on the face
                p_SP = problem.pusher_in_slider_frame(start, problem.pusher_start) / rho
                edge = mode.v1 - mode.v0
                a = float(np.clip((p_SP - mode.radius * mode.normal - mode.v0) @ edge / (edge @ edge), *mode.contact_range))
                mode = replace(mode, contact_range=(a, a))
            self.modes[seg.mode] = mode
            self.knots.append(count)

    def _guess(self, mode: FaceContactMode, seg: Segment) -> dict[str, np.ndarray]:
        """The plan's contact resampled at the mode's knots (SE(2) geodesic between knots):
        θ, p, and per step the twist V, the tangential force f_t (f_n = 1) and the scale s."""
        doc, rho = self.document, self.problem.rho
        t = np.array([k["t"] for k in doc["knots"]])
        q = np.array([k["slider"] for k in doc["knots"]], dtype=float)
        p = np.array([k["pusher"] for k in doc["knots"]], dtype=float)
        contact = contact_intervals(np.array([k["force"] for k in doc["knots"]], dtype=float))
        t0, t1 = t[seg.knots[0]], t[seg.knots[-1]]
        if self.progress is not None and seg is self.segments[self.contacts[0]]:
            t0 += self.progress * (t1 - t0)
        poses = np.array([interpolate_knots(t, q, p, contact, s)[0] for s in np.linspace(t0, t1 - 1e-9, mode.num_knots)])
        position = poses[:, :2] / rho
        p_SP = rotation(q[seg.knots[0], 2]).T @ (p[seg.knots[0]] - q[seg.knots[0], :2]) / rho
        edge = mode.v1 - mode.v0
        a = float(np.clip((p_SP - mode.radius * mode.normal - mode.v0) @ edge / (edge @ edge), *mode.contact_range))
        mu = mode.mu
        tangential, scale = np.zeros(mode.num_knots - 1), np.zeros(mode.num_knots - 1)
        for k in range(mode.num_knots - 1):
            mean = 0.5 * (rotation(poses[k, 2]) + rotation(poses[k + 1, 2]))
            v = np.linalg.solve(mean, position[k + 1] - position[k])
            twist = np.array([v[0], v[1], math.sin(poses[k + 1, 2] - poses[k, 2])])
            normal = max(1e-9, float(-v @ mode.normal))
            tangential[k] = float(np.clip((v @ mode.tangent) / normal, -mu, mu))
            gradient = np.asarray(self.model.gradient(self._wrench(mode, a, tangential[k])), dtype=float)
            scale[k] = float(np.linalg.norm(twist) / max(np.linalg.norm(gradient), 1e-12))
        return {"theta": poses[:, 2], "p": position, "ft": tangential, "scale": scale, "a": a}

    @staticmethod
    def _wrench(mode: FaceContactMode, a, tangential):
        """w = (f_S, r(a) × f_S) of the pusher force f_S = −n + f_t t (unit normal component)."""
        r = mode.contact_point(a)
        f = -mode.normal + tangential * mode.tangent
        return [f[0], f[1], r[0] * f[1] - r[1] * f[0]]

    @symbolic
    def _contact(self, prog, n: int, mode: FaceContactMode, soft: bool):
        """Variables and constraints of contact n (see module docstring); returns (θ, p, f_t, s, a)."""
        from pydrake.symbolic import cos, sin

        K = mode.num_knots
        theta = np.empty(K, dtype=object)
        p = np.empty((K, 2), dtype=object)
        fixed = {0: mode.first_pose, K - 1: None if soft else mode.last_pose}
        for k in range(K):
            pose = fixed.get(k)
            if pose is None:
                theta[k] = prog.NewContinuousVariables(1, f"{mode.name}_th{k}")[0]
                p[k] = prog.NewContinuousVariables(2, f"{mode.name}_p{k}")
                prog.AddBoundingBoxConstraint(-mode.half_workspace, mode.half_workspace, p[k])
            else:
                p[k] = pose[:2]
                theta[k] = math.atan2(pose[3], pose[2])
        ft = prog.NewContinuousVariables(K - 1, f"{mode.name}_ft")
        scale = prog.NewContinuousVariables(K - 1, f"{mode.name}_s")
        a = prog.NewContinuousVariables(1, f"{mode.name}_a")[0]
        prog.AddBoundingBoxConstraint(mode.contact_range[0], mode.contact_range[1], a)
        prog.AddBoundingBoxConstraint(-mode.mu, mode.mu, ft)
        prog.AddBoundingBoxConstraint(0.0, mode.max_force, scale)
        for k in range(K - 1):
            twist = scale[k] * self.model.gradient(self._wrench(mode, a, ft[k]))
            c0, s0, c1, s1 = cos(theta[k]), sin(theta[k]), cos(theta[k + 1]), sin(theta[k + 1])
            step = (0.5 * (c0 + c1) * twist[0] - 0.5 * (s0 + s1) * twist[1], 0.5 * (s0 + s1) * twist[0] + 0.5 * (c0 + c1) * twist[1])
            for d in range(2):
                prog.AddConstraint(p[k + 1, d] - p[k, d] - step[d] == 0)
            prog.AddConstraint(s1 * c0 - c1 * s0 - twist[2] == 0)
            prog.AddConstraint(theta[k + 1] - theta[k], -mode.max_rotation, mode.max_rotation)
            prog.AddCost(twist[0] ** 2 + twist[1] ** 2 + twist[2] ** 2 + self.config.force_weight * ft[k] ** 2)
        if soft:
            goal = np.asarray(mode.last_pose, dtype=float)
            w = self.config.goal_weight
            prog.AddCost(w * ((p[-1, 0] - goal[0]) ** 2 + (p[-1, 1] - goal[1]) ** 2 + 2.0 - 2.0 * (cos(theta[-1]) * goal[2] + sin(theta[-1]) * goal[3])))
        return theta, p, ft, scale, a

    def solve(self, soft_goal: bool = False) -> tuple[dict | None, str, float]:
        """{mode: {p, c, s, lam, a}} of the solution (None on failure), SNOPT's status, the cost.

        ``soft_goal``: the last contact's final pose is free and its squared distance to the
        goal, (‖Δp‖² + ‖Δ(c, s)‖²) · ``goal_weight`` in non-dimensional units, joins the cost."""
        from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions
        from pydrake.symbolic import Variable

        prog = MathematicalProgram()
        handles, previous = {}, None
        for n, j in enumerate(self.contacts):
            seg = self.segments[j]
            mode = self.modes[seg.mode]
            theta, p, ft, scale, a = self._contact(prog, n, mode, soft_goal and n == len(self.contacts) - 1)
            handles[seg.mode] = (theta, p, ft, scale, a)
            guess = self._guess(mode, seg)
            for var, value in zip(np.concatenate([theta, p.ravel()]), np.concatenate([guess["theta"], guess["p"].ravel()])):
                if isinstance(var, Variable):
                    prog.SetInitialGuess(var, float(value))
            prog.SetInitialGuess(ft, guess["ft"])
            prog.SetInitialGuess(scale, guess["scale"])
            prog.SetInitialGuess(a, guess["a"])
            if previous is not None:
                for x, y in [(previous[1][-1, 0], p[0, 0]), (previous[1][-1, 1], p[0, 1]), (previous[0][-1], theta[0])]:
                    prog.AddLinearEqualityConstraint(x - y == 0)
            previous = (theta, p)
        options = SolverOptions()
        options.SetOption(SnoptSolver.id(), "Major feasibility tolerance", 1e-9)
        options.SetOption(SnoptSolver.id(), "Major optimality tolerance", 1e-6)
        options.SetOption(SnoptSolver.id(), "Major iterations limit", self.config.major_iterations)
        result = SnoptSolver().Solve(prog, None, options)
        status = str(result.get_solution_result()).split(".")[-1]
        if not result.is_success():
            return None, status, math.inf

        def value(x):
            return float(result.GetSolution(x)) if isinstance(x, Variable) else float(x)

        values = {}
        for name, (theta, p, ft, scale, a) in handles.items():
            th = np.array([value(x) for x in theta])
            sc, tf = result.GetSolution(scale), result.GetSolution(ft)
            values[name] = {
                "p": np.array([[value(x) for x in row] for row in p]),
                "c": np.cos(th),
                "s": np.sin(th),
                "lam": np.column_stack([sc, sc * tf]),
                "a": np.array([value(a)]),
            }
        return values, status, float(result.get_optimal_cost())


def _free_values(chain: _Chain, values: dict, run: list[Segment], before: str | None, after: str | None) -> dict:
    """Values of one free mode replacing the consecutive free segments ``run`` between the
    contacts ``before`` and ``after`` (mode names; None: the start or the goal): the slider at
    rest where ``before`` ends, the pusher on :func:`~contactplan.pushing.sequence_free.free_path`."""
    problem, rho = chain.problem, chain.problem.rho
    if before is None:
        pose = problem.start
        first = problem.pusher_in_slider_frame(pose, problem.pusher_start)
    else:
        v = values[before]
        pose = np.array([v["p"][-1, 0] * rho, v["p"][-1, 1] * rho, math.atan2(v["s"][-1], v["c"][-1])])
        first = chain.modes[before].pusher_position(float(v["a"][0])) * rho
    if after is None:
        last = problem.pusher_in_slider_frame(problem.goal, problem.pusher_goal)
    else:
        last = chain.modes[after].pusher_position(float(values[after]["a"][0])) * rho
    path = free_path(problem, chain.document, chain.config, [k for seg in run for k in seg.knots], first, last)
    return {"p": pose[:2] / rho, "c": np.array([math.cos(pose[2])]), "s": np.array([math.sin(pose[2])]), "q": path / rho}


def _chains(document: dict, config: SequenceConfig, keep: list[Segment], start_pose, pusher, progress):
    """(margin, problem, chain) for the friction margin and each larger fallback one, built when
    asked for (the first at once, so that an invalid start raises here)."""
    radius = float(document["pusher_radius"])
    p_SP = rotation(start_pose[2]).T @ (pusher - start_pose[:2])
    pusher = start_pose[:2] + rotation(start_pose[2]) @ clear_of(document["slider"]["parts"], p_SP, radius + config.pusher_clearance_m)

    def build(margin: float):
        settings = replace(config, friction_margin=margin)
        problem = _problem(document, settings, start_pose, pusher)
        return margin, problem, _Chain(problem, document, keep, settings, progress)

    first = build(config.friction_margin)

    def chains():
        yield first
        for margin in config.fallback_margins:
            if margin > config.friction_margin:
                yield build(margin)

    return first, chains()


def _solve(first, chains, document: dict, config: SequenceConfig):
    """Solve the chains in turn until one reaches the goal; else the first with the goal soft.
    Returns (margin, problem, chain, values or None, status, cost, goal error in m)."""
    for margin, problem, chain in chains:
        values, status, cost = chain.solve()
        if values is not None:
            return margin, problem, chain, values, status, cost, 0.0
    margin, problem, chain = first
    if config.goal_weight <= 0:
        return margin, problem, chain, None, status, cost, math.inf
    values, status, cost = chain.solve(soft_goal=True)
    if values is None:
        return margin, problem, chain, None, status, cost, math.inf
    last = values[chain.segments[chain.contacts[-1]].mode]
    reached = np.array([last["p"][-1, 0] * problem.rho, last["p"][-1, 1] * problem.rho, math.atan2(last["s"][-1], last["c"][-1])])
    p_SG = rotation(reached[2]).T @ (problem.pusher_goal - reached[:2])
    gap = float(document["pusher_radius"]) + config.pusher_clearance_m
    pusher_goal = reached[:2] + rotation(reached[2]) @ clear_of(document["slider"]["parts"], p_SG, gap)
    try:
        problem = replace(problem, goal=reached, pusher_goal=pusher_goal)
    except InputError as exc:  # the reached pose leaves the workspace
        return margin, problem, chain, None, str(exc), cost, math.inf
    chain.problem = problem
    return margin, problem, chain, values, status, cost, float(np.linalg.norm(reached[:2] - np.asarray(document["goal"][:2])))


def _document(document: dict, chain: _Chain, problem, values: dict, keep: list[Segment]) -> tuple[dict, list[str]]:
    """The plan of the solved chain: its contacts and the free motions between them."""
    names: list[str] = []
    modes: dict = dict(chain.modes)
    j = 0
    while j < len(keep):
        if keep[j].face is not None:
            names.append(keep[j].mode)
            j += 1
            continue
        end = j
        while end < len(keep) and keep[end].face is None:
            end += 1
        before = keep[j - 1].mode if j > 0 else None
        after = keep[end].mode if end < len(keep) else None
        values[keep[j].mode] = _free_values(chain, values, keep[j:end], before, after)
        modes[keep[j].mode] = None
        names.append(keep[j].mode)
        j = end
    knots = physical_knots(problem, modes, values, ("source", *names, "target"))
    header = problem_header(problem)
    header["friction"] = dict(document["friction"])
    header["goal"] = list(map(float, document["goal"]))
    return {**header, "lower_bound": None, "gap": None, "modes": names, "knots": [k.to_json() for k in knots]}, names


def resolve_sequence(
    document: dict,
    config: SequenceConfig | None = None,
    start_pose=None,
    pusher=None,
    first_contact: int = 0,
    progress: float | None = None,
) -> SequenceSolution:
    """Solve the contacts ``first_contact``, ``first_contact + 1``, … of plan ``document`` again,
    from slider pose ``start_pose`` (default the plan's start) and pusher centre ``pusher``
    (default the plan's pusher start; moved clear of the slider if it touches it), on the plan's
    faces, to its goal. The free motion before contact ``first_contact`` is the plan's one,
    from ``pusher``. With ``progress`` (a fraction in [0, 1)), the state is instead inside
    contact ``first_contact``, that much of it done: the new plan starts with the rest of that
    contact, the contact point fixed where the pusher is. Never raises for an unsolvable state
    (see :class:`SequenceStatus`).

    Raises:
        InputError: ``document`` is not a pushing plan.
    """
    config = config or SequenceConfig()
    started = time.perf_counter()
    try:
        segs = segments(document)
        start_pose = np.asarray(document["start"] if start_pose is None else start_pose, dtype=float)
        pusher = np.asarray(document["pusher_start"] if pusher is None else pusher, dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"malformed pushing plan: {exc!r}") from None
    contact_segments = [j for j, s in enumerate(segs) if s.face is not None]
    if first_contact >= len(contact_segments):
        return SequenceSolution(SequenceStatus.NO_CONTACT, None, 0.0, "no contact left")
    begin = contact_segments[first_contact - 1] + 1 if first_contact > 0 else 0
    keep = segs[contact_segments[first_contact] if progress is not None else begin :]
    try:
        first, chains = _chains(document, config, keep, start_pose, pusher, progress)
    except (InputError, ContactPlanError) as exc:
        return SequenceSolution(SequenceStatus.INVALID_START, None, time.perf_counter() - started, str(exc))
    try:
        margin, problem, chain, values, status, cost, goal_error = _solve(first, chains, document, config)
    except (InputError, ContactPlanError) as exc:  # a fallback problem refused the state
        return SequenceSolution(SequenceStatus.FAILED, None, time.perf_counter() - started, str(exc), tuple(first[2].knots))
    elapsed = time.perf_counter() - started
    if values is None:
        log.info("fixed-sequence solve from contact %d failed: %s (%.2f s)", first_contact, status, elapsed)
        return SequenceSolution(SequenceStatus.FAILED, None, elapsed, status, tuple(chain.knots))
    new, names = _document(document, chain, problem, values, keep)
    new["cost"] = None  # the re-solve minimizes its own objective, not the planner's cost: no claim to check
    new["stats"] = {
        "sequence": {
            "objective": cost,
            "source_modes": list(document.get("modes", [])),
            "first_contact": first_contact,
            "contacts": [seg.mode for seg in keep if seg.face is not None],
            "knots_per_contact": chain.knots,
            "model": config.model,
            "friction_margin": margin,
            "solve_time_s": elapsed,
            "solver_status": status,
            "goal_reached": goal_error == 0.0,
            "goal_error_m": goal_error,
        }
    }
    return SequenceSolution(SequenceStatus.SOLVED, new, elapsed, status, tuple(chain.knots))
