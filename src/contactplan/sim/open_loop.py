"""Executing a pushing plan in Drake: preparing the reference, and the open-loop replay.

:func:`prepare` is what both executions do first: read the plan, solve its mode sequence
again densely and inside a friction margin (``SimConfig.reference``,
:func:`contactplan.pushing.sequence.resolve_sequence`; the plan's own knots if that fails),
and, for the arm, check by inverse kinematics that the finger can follow the reference's
pusher path (:mod:`contactplan.sim.reach`). A plan out of the arm's reach is not executed;
its :class:`~contactplan.sim.record.Simulation` says ``reachable = False``.

:func:`simulate_plan` then commands the pusher along the reference's continuous-time motion
(:mod:`contactplan.pushing.reference`), and the slider does whatever the simulated contact
dynamics make it do: the final error measures how well the quasi-static model (ellipsoidal
limit surface, sticking contact) predicts a dynamic, compliant, frictional world.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from contactplan.errors import InputError, check_finite
from contactplan.pushing.reference import contact_intervals, interpolate_knots
from contactplan.sim.record import Recorder, Simulation, plan_metrics
from contactplan.sim.scene import SimConfig, build_scene, make_robot

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlanMotion:
    """The arrays of a plan document that an execution needs, validated."""

    t: np.ndarray
    q: np.ndarray
    p: np.ndarray
    contact: np.ndarray
    goal: np.ndarray
    faces: tuple[int | None, ...] = ()
    radius_m: float = 0.015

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
            radius = float(document["pusher_radius"])
            for key in ("mass", "friction", "slider"):
                document[key]
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"malformed pushing plan: {exc!r}") from None
        if len(t) < 2:
            raise InputError("a pushing plan to simulate needs at least two knots.")
        for name, values in (("knot times", t), ("slider poses", q), ("pusher positions", p), ("forces", f), ("goal", goal)):
            check_finite(name, values, "pushing plan")
        if np.any(np.diff(t) < 0) or t[-1] <= t[0]:
            raise InputError("knot times of the pushing plan must increase.")
        return cls(t - t[0], q, p, contact_intervals(f), goal, faces, radius)

    def state_at(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        pose, pusher, _ = interpolate_knots(self.t, self.q, self.p, self.contact, time_s)
        return pose, pusher

    def pusher_path(self, period_s: float = 0.05) -> np.ndarray:
        """The pusher centre every ``period_s`` and at every knot (N × 2)."""
        times = np.union1d(np.arange(0.0, self.t[-1], period_s), self.t)
        return np.array([self.state_at(s)[1] for s in times])


@dataclass(frozen=True)
class Prepared:
    """A plan ready to execute.

    Attributes:
        document: the plan as given.
        reference: the plan executed (the dense re-solve, or ``document``).
        motion: ``reference``'s motion.
        reference_status: ``"resolved"`` (dense re-solve), ``"plan"`` (none asked) or the
            re-solve's failure status (the plan's own knots are executed).
        reachable: the finger can follow the reference's pusher path.
        start_q: the arm's starting joint positions (None for the finger robot).
        unreachable_point: the first pusher point out of reach, or None.
    """

    document: dict
    reference: dict
    motion: PlanMotion
    reference_status: str
    reachable: bool
    start_q: np.ndarray | None
    unreachable_point: tuple[float, float] | None


def prepare(document: dict, config: SimConfig) -> Prepared:
    """The reference to execute and whether the robot can reach it (see module docstring).

    Raises:
        InputError: the plan is malformed.
    """
    PlanMotion.from_document(document)
    reference, status = document, "plan"
    if config.reference is not None:
        from contactplan.pushing.sequence import SequenceStatus, resolve_sequence

        solution = resolve_sequence(document, config.reference)
        if solution.status is SequenceStatus.SOLVED:
            reference, status = solution.document, "resolved"
        else:
            status = f"{solution.status.value}: {solution.solver_status}"
            log.warning("the plan's mode sequence could not be solved again (%s); executing its own knots", status)
    motion = PlanMotion.from_document(reference)
    if config.robot != "iiwa":
        return Prepared(document, reference, motion, status, True, None, None)
    from contactplan.sim.reach import path_reach

    path = motion.pusher_path()
    ik = path_reach(path, config.iiwa, float(reference["pusher_radius"]), config.pusher_clearance_m)
    if not ik.reachable:
        point = tuple(float(v) for v in path[ik.first_failure])
        log.warning("the plan's pusher path leaves the arm's reach at (%.3f, %.3f) m", *point)
        return Prepared(document, reference, motion, status, False, None, point)
    return Prepared(document, reference, motion, status, True, ik.q[0], None)


def unreachable(prepared: Prepared, config: SimConfig, mode: str) -> Simulation:
    """The result of a plan that was not executed because the arm cannot reach it."""
    motion = prepared.motion
    start = motion.q[:1] + np.asarray(config.start_offset, dtype=float)
    metrics = plan_metrics(start, motion.q[:1], motion.goal, 0.0)
    metrics.update(
        success=False, reachable=False, unreachable_point=list(prepared.unreachable_point), tracking_rms_m=0.0,
        unintended_contacts=0, saturations=0, saturated_time_s=0.0, wall_time_s=0.0, simulated_time_s=0.0,
        reference=prepared.reference_status,
    )
    one = np.zeros(1)
    return Simulation(one, start, motion.p[:1], motion.q[:1], motion.p[:1], motion.p[:1], metrics, config, mode, config.robot, prepared.reference)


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
    and the robot's pusher at its start."""
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(scene.diagram)
    root = simulator.get_mutable_context()
    plant_context = scene.plant.GetMyMutableContextFromRoot(root)
    x0, y0, theta0 = motion.q[0] + np.asarray(config.start_offset, dtype=float)
    pose = RigidTransform(RotationMatrix.MakeZRotation(theta0), [x0, y0, 0.5 * config.slider_height_m])
    scene.plant.SetFreeBodyPose(plant_context, scene.slider, pose)
    scene.robot.place(scene.diagram, root, scene.plant, motion.p[0])
    return simulator, root


def run_recorded(scene, simulator, recorder_run, meshcat) -> None:
    """Run ``recorder_run()`` with the Meshcat recording on (if any), then publish it."""
    if scene.visualizer is not None:
        scene.visualizer.StartRecording(False)
    try:
        recorder_run()
    finally:
        if scene.visualizer is not None:
            scene.visualizer.StopRecording()
            scene.visualizer.PublishRecording()


def simulate_plan(document: dict, config: SimConfig | None = None, meshcat=None) -> Simulation:
    """Replay the plan ``document`` open loop (see module docstring); ``meshcat``: a pydrake
    Meshcat to draw in and record the run.

    Raises:
        InputError: the plan is malformed.
    """
    config = config or SimConfig()
    prepared = prepare(document, config)
    if not prepared.reachable:
        return unreachable(prepared, config, "open_loop")
    motion = prepared.motion
    trajectory = _command(motion, config)
    scene = build_scene(prepared.reference, config, trajectory, make_robot(config, prepared.start_q), meshcat)
    simulator, root = place(scene, motion, config)
    duration = config.hold_s + motion.t[-1] + config.settle_s
    samples = np.arange(0.0, duration + 0.5 * config.sample_period_s, config.sample_period_s)
    log.info("simulating %.1f s of plan (+%.1f s hold, %.1f s settle) on the %s", motion.t[-1], config.hold_s, config.settle_s, config.robot)
    recorder = Recorder(scene, root, motion, prepared.reference["slider"]["vertices"])
    started = time.perf_counter()

    def run() -> None:
        for t in samples:
            simulator.AdvanceTo(float(t))
            recorder.sample(float(t), float(t) - config.hold_s, trajectory.value(float(t)).ravel())

    run_recorded(scene, simulator, run, meshcat)
    result = recorder.result(config, time.perf_counter() - started, "open_loop")
    result.reference = prepared.reference
    result.metrics["reference"] = prepared.reference_status
    result.metrics["max_pusher_tracking_error_m"] = float(np.linalg.norm(result.pusher - result.pusher_command, axis=1).max())
    return result
