"""One demonstration: plan a task with the GCS planner, execute it in closed loop, record it.

:func:`execute` does it in the calling process; :func:`run_episode` does it in a fresh
child interpreter (:func:`contactplan.isolation.run_in_child`), so that a conic solver or
Drake aborting its process costs that episode a retry, never the run. The retry runs
Clarabel with its iterative refinement on, as :func:`~contactplan.isolation.plan_in_child`
does. The planner then runs inside the episode's child itself (one interpreter per
attempt); planning again from the measured pose (``replans``) uses the closed loop's
replanner, in a child of its own.

An episode succeeds when the slider ends within ``success_position_m`` and
``success_angle_rad`` of the goal; failed executions are recorded only when the dataset
keeps failures (rendering is most of an episode's recording time).
"""

from __future__ import annotations

import enum
import logging
import resource
import time
from dataclasses import dataclass, field, replace
from typing import Callable

from contactplan.datagen.record import EpisodeData
from contactplan.datagen.spec import DatasetSpec
from contactplan.datagen.tasks import EpisodeTask
from contactplan.errors import ContactPlanError

log = logging.getLogger(__name__)


class EpisodeStatus(str, enum.Enum):
    """How an episode ended."""

    SUCCESS = "success"
    OFF_GOAL = "off_goal"
    """Executed, but the slider ended outside the success tolerance."""
    PLANNING_FAILED = "planning_failed"
    """No plan: infeasible, or the solver failed."""
    SIMULATION_FAILED = "simulation_failed"
    """The simulation raised an error."""
    UNREACHABLE = "unreachable"
    """The plan's pusher path leaves the arm's reach (iiwa): not executed."""
    CRASHED = "crashed"
    """The episode's process died on every attempt."""
    INTERNAL_ERROR = "internal_error"
    """A bug: an unexpected exception (its trace in the message)."""


@dataclass(frozen=True)
class EpisodeOptions:
    """What an episode's process needs: its dataset's spec and the log level to run at."""

    spec: DatasetSpec
    log_level: int = logging.WARNING


@dataclass(frozen=True)
class EpisodeResult:
    """An episode's outcome.

    Attributes:
        task: the episode's draw.
        status: how it ended.
        message: why it failed ("" on success).
        plan_cost, lower_bound: the first plan's cost and certified lower bound (None
            without a plan).
        final_position_error_m, final_angle_error_rad: the slider's final error against
            the goal (None without an execution).
        replans: plans made again from the measured pose.
        attempts: processes started for it.
        times: wall times (s) of ``plan``, ``simulate``, ``record``; ``cpu``, the CPU time
            (s) of the episode's process from its start (interpreter and imports included)
            and of the replanner's processes, split in ``cpu_start`` (interpreter, imports),
            ``cpu_plan``, ``cpu_simulate`` (closed loop, re-solves and replans) and
            ``cpu_record`` (frames and images); ``peak_rss_mb``, their peak memory. Not
            part of the dataset.
        data: the recorded frames (None if not recorded).
    """

    task: EpisodeTask
    status: EpisodeStatus
    message: str = ""
    plan_cost: float | None = None
    lower_bound: float | None = None
    final_position_error_m: float | None = None
    final_angle_error_rad: float | None = None
    replans: int = 0
    attempts: int = 1
    times: dict = field(default_factory=dict)
    data: EpisodeData | None = None

    @property
    def success(self) -> bool:
        return self.status is EpisodeStatus.SUCCESS


def _sim_config(task: EpisodeTask, options: EpisodeOptions):
    """The simulation of ``task``: the spec's robot, the plant and the arm's differential IK
    stepped every ``spec.sim_time_step_s``, the slider misplaced by the draw's offset."""
    from contactplan.sim import SimConfig
    from contactplan.sim.iiwa import IiwaConfig

    step = options.spec.sim_time_step_s
    return SimConfig(
        robot=options.spec.robot, start_offset=task.start_offset, time_step_s=step, iiwa=IiwaConfig(ik_time_step_s=step)
    )


def _peak_rss_mb() -> float:
    """Peak resident memory (MB) of this process and of its children that ended."""
    return max(resource.getrusage(who).ru_maxrss for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)) / 1024.0


def _cpu_s() -> float:
    """CPU time (s) of this process since it started, and of its children that ended."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _quiet(level: int) -> None:
    logging.getLogger("contactplan").setLevel(level)
    import pydrake.common  # noqa: F401  (configures the "drake" logger on import)

    logging.getLogger("drake").setLevel(max(level, logging.ERROR))


def execute(request: tuple[EpisodeTask, EpisodeOptions, int]) -> EpisodeResult:
    """Plan, execute and record one episode in this process; ``request`` = (task, options,
    attempt), attempt ≥ 1 turning Clarabel's iterative refinement on. Never raises for a
    planning or simulation failure: it is the result's status."""
    from contactplan.isolation import with_iterative_refinement
    from contactplan.pushing.config import PushingConfig
    from contactplan.pushing.planner import PushingPlanner
    from contactplan.pushing.problem import PushingProblem

    task, options, attempt = request
    spec = options.spec
    _quiet(options.log_level)
    started, times = time.perf_counter(), {"cpu_start": _cpu_s()}
    from contactplan.datagen.spec import PLANNERS

    threads = spec.planner_threads
    config = PushingConfig(physics=task.physics(), threads=threads, **PLANNERS[spec.planner])
    if attempt > 0 and config.solver.name == "clarabel":
        config = with_iterative_refinement(config)
    slider = task.slider()
    try:
        problem = PushingProblem(slider, task.start, task.goal, task.pusher_start, None, config)
        plan = PushingPlanner().plan(problem)
    except ContactPlanError as exc:
        times["cpu"] = _cpu_s()
        times["cpu_plan"] = times["cpu"] - times["cpu_start"]
        return EpisodeResult(task, EpisodeStatus.PLANNING_FAILED, f"{type(exc).__name__}: {exc}", times=times)
    times["plan"] = time.perf_counter() - started
    times["cpu_plan"] = _cpu_s() - times["cpu_start"]
    outcome = dict(plan_cost=float(plan.cost), lower_bound=float(plan.lower_bound))
    try:
        simulation = _simulate(plan.document, task, options, config)
    except (ContactPlanError, RuntimeError) as exc:
        times["cpu"] = _cpu_s()
        times["cpu_simulate"] = times["cpu"] - times["cpu_start"] - times["cpu_plan"]
        return EpisodeResult(task, EpisodeStatus.SIMULATION_FAILED, f"{type(exc).__name__}: {exc}", times=times, **outcome)
    times["simulate"] = time.perf_counter() - started - times["plan"]
    times["cpu_simulate"] = _cpu_s() - times["cpu_start"] - times["cpu_plan"]
    if not simulation.metrics.get("reachable", True):
        point = simulation.metrics.get("unreachable_point")
        times["cpu"] = _cpu_s()
        return EpisodeResult(task, EpisodeStatus.UNREACHABLE, f"the plan leaves the {spec.robot}'s reach at {point} m", times=times, **outcome)
    position_error = float(simulation.metrics["final_position_error_m"])
    angle_error = float(simulation.metrics["final_angle_error_rad"])
    success = position_error <= spec.success_position_m and angle_error <= spec.success_angle_rad
    status = EpisodeStatus.SUCCESS if success else EpisodeStatus.OFF_GOAL
    message = "" if success else f"ended {1e3 * position_error:.1f} mm / {angle_error * 57.29578:.2f} deg from the goal"
    data = None
    if success or spec.keep_failures:
        data = _record(simulation, slider, task, plan.document, spec)
    times["record"] = time.perf_counter() - started - times["plan"] - times["simulate"]
    times["cpu"], times["peak_rss_mb"] = _cpu_s(), _peak_rss_mb()
    times["cpu_record"] = times["cpu"] - times["cpu_start"] - times["cpu_plan"] - times["cpu_simulate"]
    return EpisodeResult(
        task, status, message, final_position_error_m=position_error, final_angle_error_rad=angle_error,
        replans=int(simulation.metrics.get("replans", 0)), times=times, data=data, **outcome,
    )


def _simulate(document: dict, task: EpisodeTask, options: EpisodeOptions, config):
    from contactplan.sim import MPCConfig, simulate_closed_loop

    replans = options.spec.replans
    replan = None
    if replans:
        from contactplan.sim.replan import replanner

        replan = replanner(document, config)
    return simulate_closed_loop(document, _sim_config(task, options), MPCConfig(max_replans=replans), replan)


def _record(simulation, slider, task: EpisodeTask, document: dict, spec: DatasetSpec) -> EpisodeData:
    from contactplan.datagen.record import record_episode
    from contactplan.datagen.render import TopDownView

    view = TopDownView(size_px=spec.image_size)
    radius = float(document["pusher_radius"])
    return record_episode(simulation, slider, task.goal, radius, spec.fps, spec.keypoints, view)


def run_episode(task: EpisodeTask, options: EpisodeOptions, retries: int = 1, work: Callable = execute) -> EpisodeResult:
    """``work((task, options, attempt))`` (by default :func:`execute`; a picklable
    module-level function) in a child interpreter, started again (at most ``retries``
    times) when it dies; a result with status ``CRASHED`` if it died every time."""
    from contactplan.isolation import ChildBug, ChildDied, run_in_child

    started = time.perf_counter()
    for attempt in range(retries + 1):
        try:
            value = run_in_child(work, (task, options, attempt)).value
        except ChildDied:
            log.warning("episode %d: its process died (attempt %d of %d)", task.episode_id, attempt + 1, retries + 1)
            continue
        except (ChildBug, ContactPlanError) as exc:
            message = exc.trace.strip().splitlines()[-1] if isinstance(exc, ChildBug) else str(exc)
            return EpisodeResult(task, EpisodeStatus.INTERNAL_ERROR, message, attempts=attempt + 1, times={"wall": time.perf_counter() - started})
        return replace(value, attempts=attempt + 1)
    return EpisodeResult(task, EpisodeStatus.CRASHED, f"the episode's process died {retries + 1} time(s)", attempts=retries + 1, times={"wall": time.perf_counter() - started})
