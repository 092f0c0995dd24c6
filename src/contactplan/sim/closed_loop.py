"""Closed-loop execution of a pushing plan in Drake: hybrid MPC in contact, re-anchored free motion.

The plan is cut into phases: contact phases (consecutive intervals on the same face)
and free phases. Every ``control_period_s`` the controller reads the simulated slider
pose and pusher position and

* in a contact phase, runs the face's hybrid MPC (:class:`contactplan.sim.mpc.FaceMPC`)
  on x = (x_WS, y_WS, θ_WS, a) against the plan's reference and integrates the chosen
  pusher velocity into the pusher command;
* in a free phase, sends the pusher along the plan's path expressed in the *planned*
  slider frame and placed on the *measured* slider pose, p_WP = p_WS + R_WS p_SP(t), so
  that it reaches the face where the plan touches it even when the slider has drifted.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from contactplan.pushing.problem import rotation
from contactplan.sim.mpc import FaceMPC, MPCConfig
from contactplan.sim.open_loop import PlanMotion, Recorder, Simulation, place
from contactplan.sim.pusher_slider import FaceModel
from contactplan.sim.scene import SimConfig, build_scene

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


def face_model(document: dict, face: int) -> FaceModel:
    """The pusher–slider model of outline face ``face`` of the plan's slider."""
    vertices = np.asarray(document["slider"]["vertices"], dtype=float)
    ls = document["limit_surface"]
    return FaceModel(
        vertices[face], vertices[(face + 1) % len(vertices)], float(ls["f_max"]), float(ls["tau_max"]), float(document["friction"]["pusher"])
    )


def _body(pose: np.ndarray, point_W: np.ndarray) -> np.ndarray:
    """A world point in the frame of a slider at ``pose``."""
    return rotation(pose[2]).T @ (point_W - pose[:2])


class PlanFollower:
    """The controller: the pusher's desired state from the measured slider pose and pusher."""

    def __init__(self, document: dict, motion: PlanMotion, mpc: MPCConfig) -> None:
        self.document, self.motion, self.mpc_config = document, motion, mpc
        self.phases = phases(motion)
        self.active: tuple[int, FaceMPC] | None = None
        self.command = motion.p[0].astype(float).copy()
        self.families: Counter = Counter()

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

    def desired_state(self, t_plan: float, pose: np.ndarray, pusher: np.ndarray, dt: float) -> np.ndarray:
        """[x, y, ẋ, ẏ] of the pusher for the next ``dt`` seconds."""
        index = self._phase(t_plan)
        phase = self.phases[index]
        if t_plan < 0 or phase.face is None or t_plan >= self.phases[-1].t_end_s:
            self.active = None
            later = min(max(t_plan, 0.0) + dt, self.motion.t[-1])
            target = self._free_point(max(t_plan, 0.0), pose) if t_plan >= 0 else self.motion.p[0]
            ahead = self._free_point(later, pose) if t_plan >= 0 else self.motion.p[0]
            self.command = np.asarray(ahead, dtype=float)
            return np.concatenate([ahead, (ahead - target) / dt])
        face = face_model(self.document, phase.face)
        if self.active is None or self.active[0] != index:
            plan_pose, plan_pusher = self.motion.state_at(phase.t_start_s + 1e-9)
            a_plan = face.position_of(_body(plan_pose, plan_pusher))
            self.active = (index, FaceMPC(face, self._reference(face, a_plan), phase.t_start_s, phase.t_end_s, self.mpc_config))
            self.command = np.asarray(pusher, dtype=float).copy()
        controller = self.active[1]
        a = face.position_of(_body(pose, pusher))
        u, family = controller.control(t_plan, np.append(pose, a))
        self.families[family] += 1
        velocity = rotation(pose[2]) @ (u[0] * face.inward_normal + u[1] * face.tangent)
        self.command = self.command + velocity * dt
        return np.concatenate([self.command, velocity])

    def _free_point(self, t_plan: float, pose: np.ndarray) -> np.ndarray:
        """The plan's pusher at ``t_plan``, moved with the slider from its planned to its measured pose."""
        plan_pose, plan_pusher = self.motion.state_at(t_plan)
        return pose[:2] + rotation(pose[2]) @ _body(plan_pose, plan_pusher)


def simulate_closed_loop(document: dict, config: SimConfig | None = None, mpc: MPCConfig | None = None) -> Simulation:
    """Execute the plan ``document`` under feedback (see module docstring).

    Raises:
        InputError: the plan is malformed.
    """
    config, mpc = config or SimConfig(), mpc or MPCConfig()
    motion = PlanMotion.from_document(document)
    scene = build_scene(document, config)
    simulator, plant_context = place(scene, motion, config)
    follower = PlanFollower(document, motion, mpc)
    recorder = Recorder(scene, plant_context, float(motion.q[0, 2]))
    duration = config.hold_s + motion.t[-1] + config.settle_s
    period = mpc.control_period_s
    samples_per_period = max(1, int(round(period / config.sample_period_s)))
    log.info("closed loop: %d phases, control every %.3f s, %.1f s to simulate", len(follower.phases), period, duration)
    started = time.perf_counter()
    t, report_at = 0.0, 0.0
    recorder.sample(0.0)
    while t < duration - 1e-9:
        desired = follower.desired_state(t - config.hold_s, recorder.pose(), recorder.pusher_position(), period)
        scene.desired_state.FixValue(plant_context, desired)
        for j in range(1, samples_per_period + 1):
            simulator.AdvanceTo(t + period * j / samples_per_period)
            recorder.sample(t + period * j / samples_per_period)
        t += period
        if t >= report_at:
            log.info("  t = %.2f s of %.2f s", t, duration)
            report_at += duration / 10
    result = recorder.result(motion, config, time.perf_counter() - started, "closed_loop")
    result.metrics["mpc_families"] = dict(follower.families)
    return result
