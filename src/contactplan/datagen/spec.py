"""What a demonstration dataset is made of: the settings that fix its content.

A :class:`DatasetSpec` is the identity of a dataset: every episode ``k`` of it is a pure
function of the spec and ``k`` (:func:`contactplan.datagen.tasks.draw_task`), so two runs
with equal specs write the same episodes, on any engine, in any number of sittings. How
many episodes to make, with how many workers and on which engine, is not part of it
(:class:`RunOptions`): a dataset can be extended later with a larger ``--episodes``.

:class:`Randomization` (the ``--randomize SPEC.json`` file) says how each episode's task
is drawn. Its JSON form, every key optional::

    {"start": {"x": [-0.3, 0.3], "y": [-0.3, 0.3], "theta": [-3.14159, 3.14159]},
     "goal": [0, 0, 0], "pusher_start": [-0.3, 0],
     "friction_table": [0.4, 0.6], "friction_pusher": [0.08, 0.12],
     "mass_kg": [0.08, 0.12], "scale": [0.95, 1.05],
     "start_offset": [0.005, 0.005, 0.05], "clearance_m": 0.01}

Ranges are [lo, hi] drawn uniformly; ``start_offset`` is the largest |dx| (m), |dy| (m),
|dθ| (rad) by which the simulated slider is misplaced from the planned start. Without a
file, starts follow the public benchmark protocol: x, y uniform in the 0.6 m workspace,
θ uniform in (−π, π), goal at the origin, pusher from and back to (−0.3, 0), draws
rejected where a slider vertex leaves the workspace or the pusher start lies within
pusher radius + ``clearance_m`` of the slider.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from contactplan.errors import InputError
from contactplan.pushing.config import BuildOptions, RefineOptions, RoundOptions

FORMATS = ("zarr", "lerobot")
PLANNERS = {
    "default": {},
    "fast": {
        "build": BuildOptions(localize="none"),
        "refine": RefineOptions(gap=None),
        "round": RoundOptions(improvement_rounds=0),
    },
}
"""Planner presets: PushingConfig stage options set over its defaults. ``fast`` skips what only
tightens the certificate or polishes a plan with a weak one (localizing matrices, the
refinement, improvement rounds): on four public box instances, planning CPU time
4.5 / 19.5 / 10.4 / 12.6 s → 4.5 / 8.1 / 5.2 / 4.6 s, costs +0 / 0 / 4.6 / 8.8 %."""
ROBOTS = ("finger", "iiwa")
MAX_SIM_TIME_STEP_S = 0.01
"""The coarsest plant step a dataset accepts (s): the simulation records every 20 ms."""
LEGACY_SIM_TIME_STEP_S = 0.001
"""The simulation's step of a stored spec that names none (made before the spec held it)."""
ENGINES = ("local", "ray")
RANGE_KEYS = ("friction_table", "friction_pusher", "mass_kg", "scale")


def _range(name: str, value, low: float = -math.inf, high: float = math.inf) -> tuple[float, float]:
    """``value`` as a validated (lo, hi) pair inside [low, high]."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"randomize: {name} must be a range [lo, hi]; got {value!r}.") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo <= hi <= high):
        raise InputError(f"randomize: {name} must be a range [lo, hi] with {low:g} ≤ lo ≤ hi ≤ {high:g}; got {[lo, hi]}.")
    return lo, hi


def _vector(name: str, value, size: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"randomize: {name} must be {size} numbers; got {value!r}.") from None
    if len(out) != size or not all(math.isfinite(v) for v in out):
        raise InputError(f"randomize: {name} must be {size} finite numbers; got {value!r}.")
    return out


@dataclass(frozen=True)
class Randomization:
    """How an episode's task is drawn (see module docstring; SI units in the names).

    Attributes:
        start_x_m, start_y_m, start_theta_rad: ranges of the slider's start pose.
        goal: slider goal pose (x m, y m, θ rad).
        pusher_start: pusher centre at the start and the end (m).
        friction_table, friction_pusher, mass_kg, scale: ranges, or None for the
            planner's nominal value (0.5, 0.1, 0.1 kg, 1). ``scale`` multiplies the
            slider's outline.
        start_offset: largest (|dx| m, |dy| m, |dθ| rad) of the simulated slider's
            misplacement from the planned start.
        clearance_m: least gap between the pusher start and the slider at its start.
    """

    start_x_m: tuple[float, float] = (-0.3, 0.3)
    start_y_m: tuple[float, float] = (-0.3, 0.3)
    start_theta_rad: tuple[float, float] = (-math.pi, math.pi)
    goal: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pusher_start: tuple[float, float] = (-0.3, 0.0)
    friction_table: tuple[float, float] | None = None
    friction_pusher: tuple[float, float] | None = None
    mass_kg: tuple[float, float] | None = None
    scale: tuple[float, float] | None = None
    start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    clearance_m: float = 0.01

    def __post_init__(self) -> None:
        for name, value in (("start.x", self.start_x_m), ("start.y", self.start_y_m)):
            _range(name, value, -0.3, 0.3)
        _range("start.theta", self.start_theta_rad, -4 * math.pi, 4 * math.pi)
        _vector("goal", self.goal, 3)
        _vector("pusher_start", self.pusher_start, 2)
        limits = {"friction_table": (1e-3, 10.0), "friction_pusher": (1e-3, 10.0), "mass_kg": (1e-3, 100.0), "scale": (0.5, 1.5)}
        for key in RANGE_KEYS:
            value = getattr(self, key)
            if value is not None:
                _range(key, value, *limits[key])
        if any(v < 0 for v in _vector("start_offset", self.start_offset, 3)):
            raise InputError(f"randomize: start_offset holds largest magnitudes, ≥ 0; got {list(self.start_offset)}.")
        if not (math.isfinite(self.clearance_m) and self.clearance_m >= 0):
            raise InputError(f"randomize: clearance_m must be ≥ 0; got {self.clearance_m!r}.")

    @classmethod
    def from_json(cls, data: dict, source: str = "randomize") -> "Randomization":
        """Parse the JSON form of the module docstring; unknown keys are an error."""
        if not isinstance(data, dict):
            raise InputError(f"{source}: expected a JSON object; got {type(data).__name__}.")
        known = {"start", "goal", "pusher_start", "start_offset", "clearance_m", *RANGE_KEYS}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(f"{source}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}.")
        kwargs: dict = {}
        start = data.get("start", {})
        if not isinstance(start, dict) or set(start) - {"x", "y", "theta"}:
            raise InputError(f'{source}: "start" must be an object with keys among x, y, theta; got {start!r}.')
        for key, attr in (("x", "start_x_m"), ("y", "start_y_m"), ("theta", "start_theta_rad")):
            if key in start:
                kwargs[attr] = _range(f"start.{key}", start[key])
        if "goal" in data:
            kwargs["goal"] = _vector("goal", data["goal"], 3)
        if "pusher_start" in data:
            kwargs["pusher_start"] = _vector("pusher_start", data["pusher_start"], 2)
        if "start_offset" in data:
            kwargs["start_offset"] = _vector("start_offset", data["start_offset"], 3)
        for key in RANGE_KEYS:
            if data.get(key) is not None:
                kwargs[key] = _range(key, data[key])
        if "clearance_m" in data:
            try:
                kwargs["clearance_m"] = float(data["clearance_m"])
            except (TypeError, ValueError):
                raise InputError(f"{source}: clearance_m must be a number; got {data['clearance_m']!r}.") from None
        return cls(**kwargs)

    @classmethod
    def load(cls, path: str | Path) -> "Randomization":
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(f"cannot read --randomize file {str(path)!r}: {exc}") from None
        return cls.from_json(data, f"--randomize {path}")


@dataclass(frozen=True)
class DatasetSpec:
    """The settings that fix a dataset's content (its identity; see module docstring).

    Attributes:
        seed: run seed; episode k draws its task from (seed, k).
        sliders: shipped slider names, one drawn uniformly per episode.
        robot: the simulated robot (``contactplan simulate``'s choices).
        format: ``"zarr"`` (Diffusion Policy's ReplayBuffer layout) or ``"lerobot"``
            (LeRobotDataset v3.0).
        image_size: side of the square top-down image (px).
        fps: recording rate (Hz), at most 40 (the closed loop samples every 25 ms).
        keypoints: points recorded along the slider outline (evenly spaced by arc length).
        keep_failures: keep executions that end off the goal (flagged), instead of
            leaving them out of the dataset.
        success_position_m, success_angle_rad: the success tolerance on the final pose.
        replans: times the closed loop may plan again from the measured pose when a
            plan ends off the goal (``contactplan simulate --replan``). Default 2: it
            raises the success rate and lowers the CPU time per successful episode
            (benchmarks/results/history.md, demonstration datasets).
        sim_time_step_s: period of the simulation's discrete MultibodyPlant and of the
            arm's differential IK (``SimConfig.time_step_s``, ``IiwaConfig.ik_time_step_s``;
            the simulation's own defaults are 1 ms). Default 4 ms: the same closed-loop
            success as at 1 ms for a fraction of the CPU time; a dataset made at 4 ms
            follows slightly different contact dynamics than one at 1 ms (open loop, the
            same plans end apart; benchmarks/RESULTS.md, demonstration datasets).
        planner_threads: threads one episode's planner uses (relaxation, rounding).
        planner: a preset of :data:`PLANNERS` (default ``"fast"``: a dataset needs plans,
            not tight certificates).
        randomization: how tasks are drawn.
    """

    seed: int = 0
    sliders: tuple[str, ...] = ("tee",)
    robot: str = "finger"
    format: str = "zarr"
    image_size: int = 96
    fps: int = 10
    keypoints: int = 9
    keep_failures: bool = False
    success_position_m: float = 0.01
    success_angle_rad: float = math.radians(5.0)
    replans: int = 2
    sim_time_step_s: float = 0.004
    planner_threads: int = 1
    planner: str = "fast"
    randomization: Randomization = field(default_factory=Randomization)

    def __post_init__(self) -> None:
        from contactplan.pushing.geometry import STANDARD_SLIDERS

        object.__setattr__(self, "sliders", tuple(self.sliders))
        if not self.sliders:
            raise InputError("--sliders needs at least one slider name.")
        for name in self.sliders:
            if name not in STANDARD_SLIDERS:
                raise InputError(f"unknown slider {name!r}; choose among {', '.join(STANDARD_SLIDERS)}.")
        if self.robot not in ROBOTS:
            raise InputError(f"unknown robot {self.robot!r}; choose one of {', '.join(ROBOTS)}.")
        if self.planner not in PLANNERS:
            raise InputError(f"unknown planner preset {self.planner!r}; choose one of {', '.join(PLANNERS)}.")
        if self.format not in FORMATS:
            raise InputError(f"unknown dataset format {self.format!r}; choose one of {', '.join(FORMATS)}.")
        for name, low, high in (("seed", 0, 2**63 - 1), ("image_size", 16, 1024), ("fps", 1, 40), ("keypoints", 3, 64), ("replans", 0, 10), ("planner_threads", 1, 64)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
                raise InputError(f"{name} must be an integer in [{low}, {high}]; got {value!r}.")
        for name in ("success_position_m", "success_angle_rad", "sim_time_step_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a positive number; got {value!r}.")
        if self.sim_time_step_s > MAX_SIM_TIME_STEP_S:
            raise InputError(f"the simulation's time step must be at most {1e3 * MAX_SIM_TIME_STEP_S:g} ms; got {1e3 * self.sim_time_step_s:g} ms.")

    def to_json(self) -> dict:
        data = asdict(self)
        data["sliders"] = list(self.sliders)
        return data

    @classmethod
    def from_json(cls, data: dict) -> "DatasetSpec":
        try:
            kwargs = {f.name: data[f.name] for f in fields(cls) if f.name in data}
            kwargs.setdefault("sim_time_step_s", LEGACY_SIM_TIME_STEP_S)
            kwargs["randomization"] = Randomization(**{k: _tuple(v) for k, v in data.get("randomization", {}).items()})
        except TypeError as exc:
            raise InputError(f"malformed dataset spec: {exc}") from None
        return cls(**kwargs)

    @property
    def digest(self) -> str:
        """SHA-256 of the spec's canonical JSON: equal digests, equal datasets."""
        return hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode()).hexdigest()


def _tuple(value):
    return tuple(value) if isinstance(value, list) else value


@dataclass(frozen=True)
class RunOptions:
    """How one run makes (or extends) a dataset; not part of its identity.

    Attributes:
        episodes: episodes the dataset should hold when the run ends.
        workers: episodes executed at the same time.
        engine: ``"local"`` (a process per episode on this machine) or ``"ray"``.
        address: Ray cluster address (None: a local Ray started for the run).
        max_attempts: episode draws tried at most (None: 5 × episodes + 10), so that a
            task whose executions keep failing cannot run forever.
        retries: further attempts of an episode whose process died.
        progress: show a progress bar.
    """

    episodes: int
    workers: int = 2
    engine: str = "local"
    address: str | None = None
    max_attempts: int | None = None
    retries: int = 1
    progress: bool = True

    def __post_init__(self) -> None:
        for name, low in (("episodes", 1), ("workers", 1), ("retries", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise InputError(f"--{name} must be an integer ≥ {low}; got {value!r}.")
        if self.engine not in ENGINES:
            raise InputError(f"unknown engine {self.engine!r}; choose one of {', '.join(ENGINES)}.")
        if self.address is not None and self.engine != "ray":
            raise InputError("--address needs --engine ray.")
        if self.max_attempts is not None and (not isinstance(self.max_attempts, int) or self.max_attempts < self.episodes):
            raise InputError(f"--max-attempts must be an integer ≥ --episodes ({self.episodes}); got {self.max_attempts!r}.")

    @property
    def attempt_limit(self) -> int:
        return self.max_attempts if self.max_attempts is not None else 5 * self.episodes + 10
