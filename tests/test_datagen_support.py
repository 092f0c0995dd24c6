"""Synthetic episodes for the dataset tests: real recording, writers and engines, no solver.

:func:`fake_execute` stands in for :func:`contactplan.datagen.episode.execute` in the
episodes' child processes: the slider glides from its drawn start to the goal with the
pusher behind it, and is recorded exactly as a simulation would be. Draws whose id is
3 mod 4 end off the goal; draw 1 aborts its process on its first attempt (as Clarabel's
panic does) and draw 6 on every attempt.
"""

from __future__ import annotations

import os
from types import SimpleNamespace

import numpy as np

from contactplan.datagen.episode import EpisodeResult, EpisodeStatus
from contactplan.datagen.record import record_episode
from contactplan.datagen.render import TopDownView
from contactplan.datagen.spec import DatasetSpec, Randomization

CRASH_ONCE, CRASH_ALWAYS = 1, 6

NEAR_GOAL = Randomization(start_x_m=(-0.08, -0.04), start_y_m=(-0.02, 0.02), start_theta_rad=(-0.15, 0.15))
"""Starts a few centimetres behind the goal: one push of the face the pusher faces."""


def synthetic_simulation(task, seconds: float = 1.6) -> SimpleNamespace:
    """A trajectory at 25 ms: the slider from the start to the goal, the pusher 0.12 m behind."""
    t = np.arange(0.0, seconds + 1e-9, 0.025)
    s = np.clip(t / (0.8 * seconds), 0.0, 1.0)[:, None]
    start, goal = np.asarray(task.start), np.asarray(task.goal)
    slider = (1 - s) * start + s * goal
    pusher = slider[:, :2] - np.array([0.12, 0.0])
    return SimpleNamespace(t=t, slider=slider, pusher=pusher, pusher_command=pusher + np.array([0.002, 0.0]))


def fake_execute(request) -> EpisodeResult:
    task, options, attempt = request
    if task.episode_id == CRASH_ALWAYS or (task.episode_id == CRASH_ONCE and attempt == 0):
        os.abort()
    success = task.episode_id % 4 != 3
    simulation = synthetic_simulation(task, 1.2 + 0.1 * (task.episode_id % 5))
    if not success:
        simulation.slider[-1, 0] += 0.05
    data = None
    spec = options.spec
    if success or spec.keep_failures:
        view = TopDownView(size_px=spec.image_size)
        data = record_episode(simulation, task.slider(), task.goal, 0.015, spec.fps, spec.keypoints, view)
    error = float(np.linalg.norm(simulation.slider[-1, :2] - np.asarray(task.goal)[:2]))
    return EpisodeResult(
        task, EpisodeStatus.SUCCESS if success else EpisodeStatus.OFF_GOAL, "" if success else "ended off the goal",
        plan_cost=1.0 + task.episode_id, lower_bound=0.9 + task.episode_id, final_position_error_m=error,
        final_angle_error_rad=0.0, times={"cpu": 0.0}, data=data,
    )


def spec(**kwargs) -> DatasetSpec:
    return DatasetSpec(**{"sliders": ("box", "tee"), "randomization": NEAR_GOAL, **kwargs})
