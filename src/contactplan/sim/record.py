"""What an execution records and how it is scored (format ``contactplan.sim/1``).

Every ``SimConfig.sample_period_s`` the :class:`Recorder` stores the slider pose, the
pusher centre, the pusher command and the plan's pose and pusher at that moment, and
watches two things:

* *unintended contacts*: the robot touching the slider while the plan keeps the pusher more
  than ``FREE_GAP_M`` from it, any other part of the robot than the finger touching
  anything, or the finger touching the table; counted as episodes (a run of consecutive
  samples counts once);
* *saturations*: samples at which the robot cannot do what it is told (the arm's
  differential IK at a joint limit or missing its target, see :mod:`contactplan.sim.arm`),
  counted as episodes as well.

Metrics of a run: final position and angle error against the goal, ``success`` (within
``SUCCESS_POSITION_M`` and ``SUCCESS_ANGLE_RAD`` at the end of the run, i.e. after the plan's
end and the settling time), the largest deviation from the plan, the pusher's tracking error
(RMS of ‖p_WP − command‖), the counts above, tilt, wall time.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from contactplan.errors import check_finite
from contactplan.pushing.reference import wrap_angle
from contactplan.sim.scene import SimConfig

log = logging.getLogger(__name__)

SIM_FORMAT = "contactplan.sim/1"
SUCCESS_POSITION_M = 0.01
SUCCESS_ANGLE_RAD = math.radians(5.0)
FREE_GAP_M = 0.005
"""A robot–slider contact is unintended while the plan keeps the pusher at least this far away."""


@dataclass
class Simulation:
    """An executed plan: recorded trajectory, the plan's at the same times, metrics.

    Attributes:
        t: (M,) sample times (s); the plan starts at ``config.hold_s``.
        slider: (M, 3) simulated slider pose (x, y, θ unwrapped) in W.
        pusher: (M, 2) simulated pusher centre (finger axis) in W.
        slider_plan: (M, 3) the executed plan's slider pose at the same times.
        pusher_plan: (M, 2) the executed plan's pusher centre at the same times.
        pusher_command: (M, 2) the pusher centre commanded to the robot.
        metrics: see module docstring.
        config: the simulation parameters.
        mode: ``"open_loop"`` or ``"closed_loop"``.
        robot: ``"iiwa"`` or ``"finger"``.
        reference: the plan that was executed (after the dense re-solve), a plan document.
    """

    t: np.ndarray
    slider: np.ndarray
    pusher: np.ndarray
    slider_plan: np.ndarray
    pusher_plan: np.ndarray
    pusher_command: np.ndarray
    metrics: dict
    config: SimConfig = field(default_factory=SimConfig)
    mode: str = "open_loop"
    robot: str = "iiwa"
    reference: dict | None = None

    def to_json(self) -> dict:
        return {
            "format": SIM_FORMAT,
            "robot": self.robot,
            "mode": self.mode,
            "metrics": self.metrics,
            "config": asdict(self.config),
            "t": self.t.tolist(),
            "slider": self.slider.tolist(),
            "pusher": self.pusher.tolist(),
            "slider_plan": self.slider_plan.tolist(),
            "pusher_plan": self.pusher_plan.tolist(),
            "pusher_command": self.pusher_command.tolist(),
        }


def goal_errors(pose, goal) -> tuple[float, float]:
    """Distance (m) and absolute heading difference (rad, wrapped to [0, π]) of slider pose
    (x, y, θ) ``pose`` from ``goal``."""
    pose, goal = np.asarray(pose, dtype=float), np.asarray(goal, dtype=float)
    return float(np.linalg.norm(pose[:2] - goal[:2])), abs(float(wrap_angle(pose[2] - goal[2])))


def success(metrics: dict) -> bool:
    return metrics["final_position_error_m"] <= SUCCESS_POSITION_M and metrics["final_angle_error_rad"] <= SUCCESS_ANGLE_RAD


class Recorder:
    """Samples a running simulation against ``motion``, the plan being executed (the closed
    loop swaps it when it solves the rest of the plan again)."""

    def __init__(self, scene, root_context, motion, outline) -> None:
        from shapely.geometry import Polygon

        self.scene, self.root = scene, root_context
        self.context = scene.plant.GetMyMutableContextFromRoot(root_context)
        self.motion = motion
        self.goal = np.asarray(motion.goal, dtype=float)
        self.outline = Polygon(np.asarray(outline, dtype=float))
        self.theta0 = float(motion.q[0, 2])
        self.t, self.slider, self.pusher, self.plan_states, self.commands = [], [], [], [], []
        self.tilt = 0.0
        self.contact_episodes = self.saturation_episodes = 0
        self.saturated_samples = 0
        self._touching = self._saturated = False
        self.finger = scene.robot.finger_bodies()
        self.arm = scene.robot.arm_bodies()
        self.robot = self.finger | self.arm
        self.slider_index = scene.slider.index()

    def pose(self) -> np.ndarray:
        """Current (x, y, θ) of the slider in W (θ in (−π, π])."""
        from pydrake.math import RollPitchYaw

        X_WS = self.scene.plant.EvalBodyPoseInWorld(self.context, self.scene.slider)
        return np.array([*X_WS.translation()[:2], RollPitchYaw(X_WS.rotation()).yaw_angle()])

    def pusher_position(self) -> np.ndarray:
        return self.scene.robot.pusher_position(self.scene.plant, self.context)

    def _plan_gap(self, t_plan: float) -> float:
        from shapely.geometry import Point

        pose, pusher = self.motion.state_at(max(0.0, t_plan))
        c, s = math.cos(pose[2]), math.sin(pose[2])
        d = pusher - pose[:2]
        point = Point(c * d[0] + s * d[1], -s * d[0] + c * d[1])
        radius = self.motion.radius_m
        return -radius if self.outline.contains(point) else float(self.outline.exterior.distance(point)) - radius

    def _unintended(self, t_plan: float) -> bool:
        results = self.scene.plant.get_contact_results_output_port().Eval(self.context)
        free = None
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pair = {info.bodyA_index(), info.bodyB_index()}
            if not pair & self.robot:
                continue
            if pair & self.arm:
                return True
            if self.slider_index not in pair:
                return True
            if free is None:
                free = self._plan_gap(t_plan) > FREE_GAP_M
            if free:
                return True
        return False

    def sample(self, t: float, t_plan: float, command: np.ndarray) -> None:
        """Record the state at simulation time ``t``, when the plan is at ``t_plan``, with the
        pusher centre ``command`` commanded."""
        from pydrake.math import RollPitchYaw

        X_WS = self.scene.plant.EvalBodyPoseInWorld(self.context, self.scene.slider)
        rpy = RollPitchYaw(X_WS.rotation())
        self.t.append(t)
        self.slider.append([*X_WS.translation()[:2], rpy.yaw_angle()])
        self.pusher.append(self.pusher_position())
        self.plan_states.append(self.motion.state_at(max(0.0, t_plan)))
        self.commands.append(np.asarray(command, dtype=float)[:2].copy())
        self.tilt = max(self.tilt, abs(rpy.roll_angle()), abs(rpy.pitch_angle()))
        touching = self._unintended(t_plan)
        self.contact_episodes += touching and not self._touching
        self._touching = touching
        saturated = self.scene.robot.saturated(self.scene.diagram, self.root, self.scene.plant)
        self.saturation_episodes += saturated and not self._saturated
        self.saturated_samples += saturated
        self._saturated = saturated

    def result(self, config: SimConfig, wall_s: float, mode: str) -> Simulation:
        """The recorded run against the plan, with its metrics (and a log line)."""
        t = np.array(self.t)
        slider = np.array(self.slider)
        slider[:, 2] = np.unwrap(np.concatenate([[self.theta0], slider[:, 2]]))[1:]
        pusher = np.array(self.pusher)
        check_finite("simulated slider poses", slider, "simulation")
        slider_plan = np.array([s[0] for s in self.plan_states])
        pusher_plan = np.array([s[1] for s in self.plan_states])
        pusher_command = np.array(self.commands)
        metrics = plan_metrics(slider, slider_plan, self.goal, self.tilt)
        metrics.update(
            success=success(metrics),
            reachable=True,
            tracking_rms_m=float(np.sqrt(np.mean(np.sum((pusher - pusher_command) ** 2, axis=1)))),
            unintended_contacts=int(self.contact_episodes),
            saturations=int(self.saturation_episodes),
            saturated_time_s=float(self.saturated_samples * config.sample_period_s),
            wall_time_s=wall_s,
            simulated_time_s=float(t[-1]),
        )
        log.info(
            "%s: final error %.1f mm, %.2f deg; largest deviation from the plan %.1f mm, %.2f deg (%.1f s wall)",
            mode.replace("_", " "),
            1e3 * metrics["final_position_error_m"],
            math.degrees(metrics["final_angle_error_rad"]),
            1e3 * metrics["max_position_deviation_m"],
            math.degrees(metrics["max_angle_deviation_rad"]),
            wall_s,
        )
        return Simulation(t, slider, pusher, slider_plan, pusher_plan, pusher_command, metrics, config, mode, config.robot)


def plan_metrics(slider, slider_plan, goal, tilt) -> dict:
    """Final error against ``goal`` and largest deviation from the plan of a simulated run."""
    deviation = np.linalg.norm(slider[:, :2] - slider_plan[:, :2], axis=1)
    angle_deviation = np.abs(wrap_angle(slider[:, 2] - slider_plan[:, 2]))
    final = goal_errors(slider[-1], goal)
    return {
        "final_position_error_m": final[0],
        "final_angle_error_rad": final[1],
        "max_position_deviation_m": float(deviation.max()),
        "max_angle_deviation_rad": float(angle_deviation.max()),
        "max_tilt_rad": float(tilt),
    }
