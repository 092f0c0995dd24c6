"""Open-loop replay of a pushing plan in a Drake simulation.

The pusher is commanded along the plan's continuous-time motion
(:mod:`contactplan.pushing.reference`) and the slider does whatever the simulated
contact dynamics make it do. Comparing the simulated slider pose with the plan's
measures how well the quasi-static model (ellipsoidal limit surface, sticking contact,
forward-Euler knots) predicts a dynamic, compliant, frictional world:

* final error: ‖p_WS(T) − p_goal‖ and |θ(T) − θ_goal| (wrapped to (−π, π]);
* largest deviation from the plan's slider pose along the way;
* pusher tracking error (how well the PD followed its command, a sanity check).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from contactplan.errors import InputError, check_finite
from contactplan.pushing.reference import contact_intervals, interpolate_knots, wrap_angle
from contactplan.sim.scene import SimConfig, build_scene

log = logging.getLogger(__name__)

SIM_FORMAT = "contactplan.pushing.sim/1"


@dataclass(frozen=True)
class PlanMotion:
    """The arrays of a plan document that a replay needs, validated."""

    t: np.ndarray
    q: np.ndarray
    p: np.ndarray
    contact: np.ndarray
    goal: np.ndarray
    faces: tuple[int | None, ...] = ()

    @classmethod
    def from_document(cls, document: dict) -> "PlanMotion":
        try:
            knots = document["knots"]
            t = np.array([k["t"] for k in knots], dtype=float)
            q = np.array([k["slider"] for k in knots], dtype=float).reshape(-1, 3)
            p = np.array([k["pusher"] for k in knots], dtype=float).reshape(-1, 2)
            f = np.array([k["force"] for k in knots], dtype=float).reshape(-1, 2)
            goal = np.asarray(document["goal"], dtype=float).reshape(3)
            faces = tuple(None if k.get("contact_face") is None else int(k["contact_face"]) for k in knots)
            for key in ("mass", "pusher_radius", "friction", "slider"):
                document[key]
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"malformed pushing plan: {exc!r}") from None
        if len(t) < 2:
            raise InputError("a pushing plan to simulate needs at least two knots.")
        for name, values in (("knot times", t), ("slider poses", q), ("pusher positions", p), ("forces", f), ("goal", goal)):
            check_finite(name, values, "pushing plan")
        if np.any(np.diff(t) < 0) or t[-1] <= t[0]:
            raise InputError("knot times of the pushing plan must increase.")
        return cls(t - t[0], q, p, contact_intervals(f), goal, faces)

    def state_at(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        pose, pusher, _ = interpolate_knots(self.t, self.q, self.p, self.contact, time_s)
        return pose, pusher


@dataclass
class Simulation:
    """A simulated replay: recorded trajectory, the plan's at the same times, metrics.

    Attributes:
        t: (M,) sample times (s); the plan starts at ``config.hold_s``.
        slider: (M, 3) simulated slider pose (x, y, θ unwrapped) in W.
        pusher: (M, 2) simulated pusher centre in W.
        slider_plan: (M, 3) the plan's slider pose at the same times.
        pusher_plan: (M, 2) the plan's pusher centre at the same times.
        pusher_command: (M, 2) the pusher centre commanded to the robot (open loop: the
            plan's; closed loop: the controller's).
        metrics: final and largest errors (see module docstring), tilt, times.
        config: the simulation parameters.
        mode: ``"open_loop"`` or ``"closed_loop"``.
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

    def to_json(self) -> dict:
        return {
            "format": SIM_FORMAT,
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


def _command(motion: PlanMotion, config: SimConfig):
    """The pusher command p_WP(t): the plan's motion sampled at ``command_rate_hz`` and at
    every knot, held at the start for ``hold_s``, piecewise linear in between."""
    from pydrake.trajectories import PiecewisePolynomial

    times = np.union1d(np.linspace(0.0, motion.t[-1], int(math.ceil(motion.t[-1] * config.command_rate_hz)) + 1), motion.t)
    times = times[np.concatenate([[True], np.diff(times) > 1e-6])]
    positions = np.array([motion.state_at(s)[1] for s in times])
    times = times + config.hold_s
    if config.hold_s > 0:
        times = np.concatenate([[0.0], times])
        positions = np.vstack([positions[:1], positions])
    end = times[-1] + config.settle_s + 1.0
    times = np.append(times, end)
    positions = np.vstack([positions, positions[-1:]])
    return PiecewisePolynomial.FirstOrderHold(times, positions.T)


def place(scene, motion: PlanMotion, config: SimConfig):
    """A simulator with the slider at the plan's start pose (plus ``config.start_offset``)
    and the pusher at its start."""
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(scene.diagram)
    plant_context = scene.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    x0, y0, theta0 = motion.q[0] + np.asarray(config.start_offset, dtype=float)
    pose = RigidTransform(RotationMatrix.MakeZRotation(theta0), [x0, y0, 0.5 * config.slider_height_m])
    scene.plant.SetFreeBodyPose(plant_context, scene.slider, pose)
    for joint, value in zip(scene.joints, motion.p[0]):
        joint.set_translation(plant_context, float(value))
    return simulator, plant_context


class Recorder:
    """Samples the slider pose and the pusher centre while a simulation runs, with the pose
    and pusher of ``motion`` (the plan being executed; the closed loop swaps it when it
    plans again) at the same moments."""

    def __init__(self, scene, plant_context, motion: PlanMotion) -> None:
        self.scene, self.context, self.motion = scene, plant_context, motion
        self.theta0 = float(motion.q[0, 2])
        self.t, self.slider, self.pusher, self.plan_states, self.commands, self.tilt = [], [], [], [], [], 0.0

    def pose(self) -> np.ndarray:
        """Current (x, y, θ) of the slider in W (θ in (−π, π])."""
        from pydrake.math import RollPitchYaw

        X_WS = self.scene.plant.EvalBodyPoseInWorld(self.context, self.scene.slider)
        return np.array([*X_WS.translation()[:2], RollPitchYaw(X_WS.rotation()).yaw_angle()])

    def pusher_position(self) -> np.ndarray:
        return np.array([joint.get_translation(self.context) for joint in self.scene.joints])

    def sample(self, t: float, t_plan: float, command: np.ndarray | None = None) -> None:
        """Record the state at simulation time ``t``, when the pusher follows the plan at
        ``t_plan``; ``command``: the pusher centre commanded then (default: the plan's)."""
        from pydrake.math import RollPitchYaw

        X_WS = self.scene.plant.EvalBodyPoseInWorld(self.context, self.scene.slider)
        rpy = RollPitchYaw(X_WS.rotation())
        self.t.append(t)
        self.slider.append([*X_WS.translation()[:2], rpy.yaw_angle()])
        self.pusher.append(self.pusher_position())
        self.plan_states.append(self.motion.state_at(max(0.0, t_plan)))
        self.commands.append(self.plan_states[-1][1] if command is None else np.asarray(command, dtype=float)[:2].copy())
        self.tilt = max(self.tilt, abs(rpy.roll_angle()), abs(rpy.pitch_angle()))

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
        metrics = plan_metrics(slider, slider_plan, self.motion.goal, self.tilt)
        metrics.update(wall_time_s=wall_s, simulated_time_s=float(t[-1]))
        log.info(
            "%s: final error %.1f mm, %.2f deg; largest deviation from the plan %.1f mm, %.2f deg (%.1f s wall)",
            mode.replace("_", " "),
            1e3 * metrics["final_position_error_m"],
            math.degrees(metrics["final_angle_error_rad"]),
            1e3 * metrics["max_position_deviation_m"],
            math.degrees(metrics["max_angle_deviation_rad"]),
            wall_s,
        )
        return Simulation(t, slider, pusher, slider_plan, pusher_plan, pusher_command, metrics, config, mode)


def simulate_plan(document: dict, config: SimConfig | None = None) -> Simulation:
    """Replay the plan ``document`` open loop and measure how far the slider ends from the goal.

    Raises:
        InputError: the plan is malformed.
    """
    config = config or SimConfig()
    motion = PlanMotion.from_document(document)
    scene = build_scene(document, config, _command(motion, config))
    simulator, plant_context = place(scene, motion, config)
    duration = config.hold_s + motion.t[-1] + config.settle_s
    samples = np.arange(0.0, duration + 0.5 * config.sample_period_s, config.sample_period_s)
    log.info("simulating %.1f s of plan (+%.1f s hold, %.1f s settle) at dt = %g s", motion.t[-1], config.hold_s, config.settle_s, config.time_step_s)
    recorder = Recorder(scene, plant_context, motion)
    started = time.perf_counter()
    report_every = max(1, len(samples) // 10)
    for k, t in enumerate(samples):
        simulator.AdvanceTo(float(t))
        recorder.sample(float(t), float(t) - config.hold_s)
        if k % report_every == 0:
            log.info("  t = %.2f s of %.2f s", t, duration)
    result = recorder.result(config, time.perf_counter() - started, "open_loop")
    result.metrics["max_pusher_tracking_error_m"] = float(np.linalg.norm(result.pusher - result.pusher_plan, axis=1).max())
    return result


def plan_metrics(slider, slider_plan, goal, tilt) -> dict:
    """Final error against ``goal`` and largest deviation from the plan of a simulated run."""
    deviation = np.linalg.norm(slider[:, :2] - slider_plan[:, :2], axis=1)
    angle_deviation = np.abs(wrap_angle(slider[:, 2] - slider_plan[:, 2]))
    return {
        "final_position_error_m": float(np.linalg.norm(slider[-1, :2] - goal[:2])),
        "final_angle_error_rad": float(abs(wrap_angle(slider[-1, 2] - goal[2]))),
        "max_position_deviation_m": float(deviation.max()),
        "max_angle_deviation_rad": float(angle_deviation.max()),
        "max_tilt_rad": float(tilt),
    }
