"""Seeded episode tasks: what episode k of a dataset plans and executes.

Episode k's random stream is ``numpy.random.default_rng(episode_seed(seed, k))``, where the
episode seed comes from NumPy's ``SeedSequence(seed, spawn_key=(k,))``: streams of
different episodes are independent, and each is reproducible from the stored episode
seed alone, whatever order or machine the episodes run in. The draws, in order: slider
(uniform over the spec's list); table friction, pusher friction, mass and scale where
they are randomized; the start pose (rejection sampling, see
:mod:`contactplan.datagen.spec`); the start offset where it is randomized.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contactplan.datagen.spec import DatasetSpec, Randomization
from contactplan.errors import InputError
from contactplan.pushing.config import PhysicsConfig
from contactplan.pushing.geometry import Slider, standard_slider

MAX_START_DRAWS = 10_000
"""Start poses drawn at most before the ranges are declared unusable."""


@dataclass(frozen=True)
class EpisodeTask:
    """One episode's draw (SI units; poses (x m, y m, θ rad) in the world frame W).

    Attributes:
        episode_id: index k of the draw within its dataset.
        episode_seed: seed of the draw's random stream.
        slider_name: shipped slider name.
        scale: factor applied to the slider's outline.
        start, goal: slider start and goal poses.
        pusher_start: pusher centre at the start and at the end.
        friction_table, friction_pusher, mass_kg: physics of the planner and the world.
        start_offset: (dx, dy, dθ) of the simulated slider from the planned start.
    """

    episode_id: int
    episode_seed: int
    slider_name: str
    scale: float
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    pusher_start: tuple[float, float]
    friction_table: float
    friction_pusher: float
    mass_kg: float
    start_offset: tuple[float, float, float]

    def slider(self) -> Slider:
        """The (scaled) slider geometry."""
        return scaled_slider(self.slider_name, self.scale)

    def physics(self) -> PhysicsConfig:
        return PhysicsConfig(mass_kg=self.mass_kg, friction_table=self.friction_table, friction_pusher=self.friction_pusher)


def scaled_slider(name: str, scale: float) -> Slider:
    """The shipped slider ``name`` with its outline multiplied by ``scale`` (about its centroid)."""
    base = standard_slider(name)
    if scale == 1.0:
        return base
    return Slider.union(base.name, [part * scale for part in base.parts], recenter=False)


def episode_seed(seed: int, episode_id: int) -> int:
    """The 63-bit seed of episode ``episode_id``'s random stream in a run seeded ``seed``."""
    state = np.random.SeedSequence(int(seed), spawn_key=(int(episode_id),)).generate_state(2, np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1])) & (2**63 - 1)


def _uniform(rng: np.random.Generator, bounds: tuple[float, float] | None, nominal: float) -> float:
    if bounds is None:
        return nominal
    return float(rng.uniform(bounds[0], bounds[1]))


def _start_pose(rng: np.random.Generator, slider: Slider, r: Randomization, workspace_m: float, pusher_radius_m: float) -> np.ndarray:
    """A start pose inside the ranges whose slider lies in the workspace and clears the pusher."""
    half = 0.5 * workspace_m
    for _ in range(MAX_START_DRAWS):
        pose = np.array([rng.uniform(*r.start_x_m), rng.uniform(*r.start_y_m), rng.uniform(*r.start_theta_rad)])
        if np.any(np.abs(slider.vertices_world(pose)) > half):
            continue
        c, s = np.cos(pose[2]), np.sin(pose[2])
        p_SP = np.array([[c, s], [-s, c]]) @ (np.asarray(r.pusher_start) - pose[:2])
        if slider.distance(p_SP) >= pusher_radius_m + r.clearance_m:
            return pose
    raise InputError(
        f"randomize: no start pose of slider {slider.name!r} within the start ranges keeps the slider in the "
        f"{workspace_m} m workspace and {r.clearance_m} m clear of the pusher start ({MAX_START_DRAWS} draws)."
    )


def draw_task(spec: DatasetSpec, episode_id: int) -> EpisodeTask:
    """Episode ``episode_id`` of the dataset ``spec`` (see module docstring).

    Raises:
        InputError: the ranges admit no valid start pose.
    """
    from contactplan.pushing.config import PushingConfig

    seed = episode_seed(spec.seed, episode_id)
    rng = np.random.default_rng(seed)
    r = spec.randomization
    nominal = PhysicsConfig()
    name = spec.sliders[int(rng.integers(len(spec.sliders)))]
    friction_table = _uniform(rng, r.friction_table, nominal.friction_table)
    friction_pusher = _uniform(rng, r.friction_pusher, nominal.friction_pusher)
    mass_kg = _uniform(rng, r.mass_kg, nominal.mass_kg)
    scale = _uniform(rng, r.scale, 1.0)
    slider = scaled_slider(name, scale)
    pose = _start_pose(rng, slider, r, PushingConfig().model.workspace_m, nominal.pusher_radius_m)
    offset = tuple(float(rng.uniform(-m, m)) if m > 0 else 0.0 for m in r.start_offset)
    return EpisodeTask(
        episode_id=int(episode_id),
        episode_seed=seed,
        slider_name=name,
        scale=scale,
        start=tuple(float(v) for v in pose),
        goal=tuple(float(v) for v in r.goal),
        pusher_start=tuple(float(v) for v in r.pusher_start),
        friction_table=friction_table,
        friction_pusher=friction_pusher,
        mass_kg=mass_kg,
        start_offset=offset,
    )
