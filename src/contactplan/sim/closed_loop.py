"""Closed-loop execution of a pushing plan in Drake: hybrid MPC in contact, re-anchored free motion.

The plan is cut into phases: contact phases (consecutive intervals on the same face)
and free phases. Every ``control_period_s`` the controller reads the simulated slider
pose and pusher position and

* in a contact phase, runs the face's hybrid MPC (:class:`contactplan.sim.mpc.FaceMPC`)
  on x = (x_WS, y_WS, θ_WS, a) against the plan's reference and integrates the chosen
  pusher velocity into the pusher command;
* in a free phase, sends the pusher along the plan's path expressed in the *planned*
  slider frame and placed on the slider pose measured when the phase began,
  p_WP = p_WS + R_WS p_SP(t), so that it reaches the face where the plan touches it
  even when the slider has drifted. The path starts from where the pusher actually is
  (the offset fades out over the phase), and its speed is capped: a free pusher never
  jumps through the slider, nor chases it. The command is kept ``free_clearance_m``
  outside the *measured* slider (moved to the nearest point at that distance), or as
  close as the plan itself comes where it approaches or leaves a face: the blend and
  the speed cap alone would let it cut corners and shove the slider.

A contact phase whose pusher is off its face (farther than ``contact_gap_m``, or past an
end) first brings it back, with the rest of the plan waiting, before the MPC runs again.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass
from typing import Callable

import numpy as np

from contactplan.pushing.problem import rotation
from contactplan.pushing.reference import wrap_angle
from contactplan.sim.mpc import FaceMPC, MPCConfig
from contactplan.sim.open_loop import PlanMotion, place, prepare, run_recorded, unreachable
from contactplan.sim.pusher_slider import FaceModel, SurfaceFaceModel
from contactplan.sim.record import Recorder, Simulation
from contactplan.sim.scene import SimConfig, build_scene, make_robot

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Phase:
    """A stretch [t_start_s, t_end_s] of plan time in contact with ``face`` (None: free)."""

    t_start_s: float
    t_end_s: float
    face: int | None


def phases(motion: PlanMotion) -> list[Phase]:
    """Contact and free phases of the plan, in time order (zero-length intervals dropped)."""
    result: list[Phase] = []
    for k in range(len(motion.t) - 1):
        t0, t1 = float(motion.t[k]), float(motion.t[k + 1])
        if t1 <= t0:
            continue
        face = motion.faces[k] if motion.contact[k] else None
        if result and result[-1].face == face:
            result[-1] = Phase(result[-1].t_start_s, t1, face)
        else:
            result.append(Phase(t0, t1, face))
    return result


def face_model(document: dict, face: int, mu: float | None = None, model: str = "ellipsoid") -> FaceModel:
    """The pusher–slider model of outline face ``face`` of the plan's slider (friction
    coefficient ``mu``, default the plan's) under force–motion model ``model``."""
    vertices = np.asarray(document["slider"]["vertices"], dtype=float)
    ls = document["limit_surface"]
    mu = float(document["friction"]["pusher"]) if mu is None else float(mu)
    args = (vertices[face], vertices[(face + 1) % len(vertices)], float(ls["f_max"]), float(ls["tau_max"]), mu)
    if model == "ellipsoid":
        return FaceModel(*args)
    from contactplan.pushing.sequence import model_of

    rho = float(ls["tau_max"]) / float(ls["f_max"])
    return SurfaceFaceModel(*args, model_of(model, document, rho), rho)


def keep_clear(outline, point_S: np.ndarray, distance_m: float) -> np.ndarray:
    """``point_S`` if it lies at least ``distance_m`` from the polygon ``outline`` (shapely, slider
    frame), else the nearest point of the outline grown by ``distance_m``."""
    from shapely.geometry import Point

    point = Point(float(point_S[0]), float(point_S[1]))
    grown = outline.buffer(distance_m) if distance_m > 0 else outline
    if not grown.contains(point):
        return np.asarray(point_S, dtype=float)
    nearest = grown.exterior.interpolate(grown.exterior.project(point))
    return np.array([nearest.x, nearest.y])


def _body(pose: np.ndarray, point_W: np.ndarray) -> np.ndarray:
    """A world point in the frame of a slider at ``pose``."""
    return rotation(pose[2]).T @ (point_W - pose[:2])


class PlanFollower:
    """The controller: the pusher's desired state from the measured slider pose and pusher."""

    def __init__(self, document: dict, motion: PlanMotion, mpc: MPCConfig, mu: float | None = None) -> None:
        from shapely.geometry import Polygon

        self.document, self.motion, self.mpc_config, self.mu = document, motion, mpc, mu
        self.outline = Polygon(np.asarray(document["slider"]["vertices"], dtype=float))
        self.radius_m = float(document["pusher_radius"])
        self.phases = phases(motion)
        self.active: tuple[int, FaceMPC | tuple] | None = None  # (phase index, controller or free-motion anchor)
        self.command = motion.p[0].astype(float).copy()
        self.families: Counter = Counter()
        self.delay_s = 0.0

    def _phase(self, t_plan: float) -> int:
        for index, phase in enumerate(self.phases):
            if t_plan < phase.t_end_s:
                return index
        return len(self.phases) - 1

    def _reference(self, face: FaceModel, a_plan: float):
        def reference(t: float) -> tuple[np.ndarray, np.ndarray]:
            eps = 1e-4
            pose = self.motion.state_at(t)[0]
            ahead, behind = self.motion.state_at(t + eps)[0], self.motion.state_at(t - eps)[0]
            return np.append(pose, a_plan), np.append((ahead - behind) / (2 * eps), 0.0)

        return reference

    def desired_state(self, t_elapsed: float, pose: np.ndarray, pusher: np.ndarray, dt: float) -> np.ndarray:
        """[x, y, ẋ, ẏ] of the pusher for the next ``dt`` seconds, ``t_elapsed`` after the plan's start."""
        t_plan = t_elapsed - self.delay_s
        index = self._phase(t_plan)
        phase = self.phases[index]
        controller = self.active[1] if self.active is not None and self.active[0] == index else None
        if phase.face is not None and t_plan + dt > phase.t_end_s and isinstance(controller, FaceMPC):
            end_pose = self.motion.state_at(phase.t_end_s)[0]
            error = pose - end_pose
            settled = (
                np.linalg.norm(error[:2]) <= self.mpc_config.settle_position_m
                and abs(float(wrap_angle(error[2]))) <= self.mpc_config.settle_angle_rad
            )
            if not settled and controller.extension_s < self.mpc_config.max_extension_s:
                controller.extension_s += dt
                self.delay_s += dt
                t_plan -= dt
        if t_plan < 0 or phase.face is None or t_plan >= self.phases[-1].t_end_s:
            return self._free(index, max(t_plan, 0.0), pose, pusher, dt)
        if self.active is None or self.active[0] != index or not isinstance(self.active[1], FaceMPC):
            face = face_model(self.document, phase.face, self.mu, self.mpc_config.model)
            plan_pose, plan_pusher = self.motion.state_at(phase.t_start_s + 1e-9)
            a_plan = face.position_of(_body(plan_pose, plan_pusher))
            self.active = (index, FaceMPC(face, self._reference(face, a_plan), phase.t_start_s, phase.t_end_s, self.mpc_config))
            self.command = np.asarray(pusher, dtype=float).copy()
        controller = self.active[1]
        face = controller.face
        p_SP = _body(pose, pusher)
        a = face.position_of(p_SP)
        if self._lost(face, p_SP, a) and controller.extension_s < self.mpc_config.max_extension_s:
            controller.extension_s += dt
            self.delay_s += dt
            self.families["approach"] += 1
            velocity = rotation(pose[2]) @ self._approach(face, p_SP, a)
        else:
            u, family = controller.control(t_plan, np.append(pose, a))
            self.families[family] += 1
            velocity = rotation(pose[2]) @ (u[0] * face.inward_normal + u[1] * face.tangent)
        self.command = self.command + velocity * dt
        return np.concatenate([self.command, velocity])

    def on_face(self, pose: np.ndarray, pusher: np.ndarray) -> bool:
        """Whether a contact phase's controller is running and the pusher is on its face."""
        if self.active is None or not isinstance(self.active[1], FaceMPC):
            return False
        face = self.active[1].face
        p_SP = _body(pose, pusher)
        return not self._lost(face, p_SP, face.position_of(p_SP))

    def _lost(self, face: FaceModel, p_SP: np.ndarray, a: float) -> bool:
        """Whether the pusher at ``p_SP`` (slider frame) is off ``face``: farther than
        ``contact_gap_m`` from it, or beyond one of its ends."""
        gap = float((face.v0 - p_SP) @ face.inward_normal) - self.radius_m
        return gap > self.mpc_config.contact_gap_m or not 0.0 <= a <= face.length_m

    def _approach(self, face: FaceModel, p_SP: np.ndarray, a: float) -> np.ndarray:
        """Pusher velocity (slider frame) back onto ``face``: towards the face point nearest
        to the pusher at least ``contact_margin_m`` from the ends, pressed in by 1 mm, at
        most ``approach_speed_mps``."""
        c = self.mpc_config
        margin = min(c.contact_margin_m, 0.25 * face.length_m)
        target = face.contact_point(float(np.clip(a, margin, face.length_m - margin)))
        target = target - (self.radius_m - 1e-3) * face.inward_normal
        step = (target - p_SP) / c.step_s
        speed = float(np.linalg.norm(step))
        return step if speed <= c.approach_speed_mps else step * (c.approach_speed_mps / speed)

    def _free(self, index: int, t_plan: float, pose: np.ndarray, pusher: np.ndarray, dt: float) -> np.ndarray:
        """Free motion: the plan's pusher path in the planned slider frame, placed on the slider
        pose measured when the phase began, and blended from where the pusher actually was then
        (the blend fades out over the phase). The command moves at most ``max_free_speed_mps``."""
        phase = self.phases[index]
        if self.active is None or self.active[0] != index or not isinstance(self.active[1], tuple):
            start = min(max(t_plan, phase.t_start_s), self.motion.t[-1])
            offset = _body(pose, pusher) - self._plan_body(start)
            self.active = (index, (pose.copy(), offset, start))
            self.command = np.asarray(pusher, dtype=float).copy()
        anchor, offset, start = self.active[1]
        later = min(t_plan + dt, self.motion.t[-1])
        fade = 0.0 if phase.t_end_s <= start else float(np.clip((later - start) / (phase.t_end_s - start), 0.0, 1.0))
        target = anchor[:2] + rotation(anchor[2]) @ (self._plan_body(later) + (1.0 - fade) * offset)
        step = target - self.command
        limit = self.mpc_config.max_free_speed_mps * dt
        if np.linalg.norm(step) > limit:
            step *= limit / np.linalg.norm(step)
        plan_gap = self._plan_gap(later)
        clearance = self.radius_m + min(self.mpc_config.free_clearance_m, plan_gap)
        moved = pose[:2] + rotation(pose[2]) @ keep_clear(self.outline, _body(pose, self.command + step), clearance)
        velocity = (moved - self.command) / dt
        self.command = moved
        return np.concatenate([self.command, velocity])

    def _plan_gap(self, t_plan: float) -> float:
        """The plan's own clearance between pusher and slider at ``t_plan`` (m, ≥ 0)."""
        from shapely.geometry import Point

        point = Point(*self._plan_body(t_plan))
        if self.outline.contains(point):
            return 0.0
        return max(0.0, float(self.outline.exterior.distance(point)) - self.radius_m)

    def _plan_body(self, t_plan: float) -> np.ndarray:
        """The plan's pusher at ``t_plan`` in the plan's slider frame."""
        plan_pose, plan_pusher = self.motion.state_at(t_plan)
        return _body(plan_pose, plan_pusher)


def simulate_closed_loop(
    document: dict,
    config: SimConfig | None = None,
    mpc: MPCConfig | None = None,
    replan: Callable[[np.ndarray, np.ndarray], dict] | None = None,
    meshcat=None,
) -> Simulation:
    """Execute the plan ``document`` under feedback (see module docstring).

    After each contact that another one follows, the rest of the plan's mode sequence is
    solved again from the measured slider pose and pusher position
    (``mpc.resolve_contacts``, :func:`contactplan.pushing.sequence.resolve_sequence`): the
    next contact absorbs what the last one missed. The new plan replaces the old one once the
    fixed budget ``mpc.solve_latency_s`` has passed in simulated time (the robot meanwhile goes
    on with the old plan), as on a robot whose controller solves while it moves, and it is then
    followed from that far into it; the solves' measured wall times are in the metrics
    (``resolve_times_s``), to compare with that budget.

    A plan that ends with the slider more than ``mpc.goal_position_m`` or ``mpc.goal_angle_rad``
    from the goal is followed by a corrective contact (:func:`contactplan.sim.correct.corrective_plan`,
    the fixed-sequence NLP with one contact more; the planner is not run), at most
    ``mpc.max_corrections`` times. After those, with ``replan`` (e.g.
    :func:`contactplan.sim.replan.replanner`), by a new plan ``replan(pose, pusher)`` from the
    measured slider pose and pusher position, at most ``mpc.max_replans`` times. A failed replan ends the
    run (logged), it does not raise. ``meshcat``: a pydrake Meshcat to draw in and record the run.

    Raises:
        InputError: the plan is malformed.
    """
    from contactplan.sim.closed_run import ClosedLoopRun

    config, mpc = config or SimConfig(), mpc or MPCConfig()
    prepared = prepare(document, config)
    if not prepared.reachable:
        return unreachable(prepared, config, "closed_loop")
    scene = build_scene(prepared.reference, config, None, make_robot(config, prepared.start_q), meshcat)
    simulator, root = place(scene, prepared.motion, config)
    start = prepared.motion.p[0]
    scene.ramp.FixValue(root, np.array([start[0], start[1], 0.0, 0.0, 0.0]))
    recorder = Recorder(scene, root, prepared.motion, prepared.reference["slider"]["vertices"])
    loop = ClosedLoopRun(scene, simulator, root, recorder, prepared.reference, config, mpc, replan, PlanFollower)
    log.info("closed loop on the %s: control every %.3f s, %.1f s of plan", config.robot, mpc.control_period_s, prepared.motion.t[-1])
    started = time.perf_counter()
    run_recorded(scene, simulator, loop.run, meshcat)
    result = recorder.result(config, time.perf_counter() - started, "closed_loop")
    result.reference = prepared.reference
    result.metrics.update(reference=prepared.reference_status, **loop.metrics())
    return result
