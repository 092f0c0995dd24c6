"""Dataset formats: the arrays of an episode and how each format lays them out on disk.

Both formats hold the same episodes: per-frame arrays (:class:`~contactplan.datagen.record.EpisodeData`)
and per-episode metadata (:data:`EPISODE_FIELDS`). A writer appends one episode at a time
and commits it with a single atomic file replacement, so a reader (Diffusion Policy,
LeRobot, ``contactplan dataset validate``) sees either the dataset before the episode or
after it; what a killed write leaves past the commit point is ignored by readers and
removed when the writer next opens the dataset.

* :mod:`~contactplan.datagen.formats.zarr_store`: Diffusion Policy's ReplayBuffer layout,
  zarr format 2.
* :mod:`~contactplan.datagen.formats.lerobot_store`: LeRobotDataset v3.0.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

EPISODE_FIELDS: dict[str, tuple[str, tuple[int, ...]]] = {
    "episode_id": ("int64", ()),
    "episode_seed": ("int64", ()),
    "slider": ("<U16", ()),
    "success": ("bool", ()),
    "plan_cost": ("float64", ()),
    "lower_bound": ("float64", ()),
    "final_position_error_m": ("float64", ()),
    "final_angle_error_rad": ("float64", ()),
    "replans": ("int64", ()),
    "start": ("float64", (3,)),
    "goal": ("float64", (3,)),
    "pusher_start": ("float64", (2,)),
    "friction_table": ("float64", ()),
    "friction_pusher": ("float64", ()),
    "mass_kg": ("float64", ()),
    "scale": ("float64", ()),
    "start_offset": ("float64", (3,)),
}
"""Per-episode metadata: name → (NumPy dtype, shape of one episode's value)."""

STATE_NAMES = ("pusher_x", "pusher_y", "slider_x", "slider_y", "slider_theta")


def episode_metadata(result) -> dict:
    """The :data:`EPISODE_FIELDS` of an :class:`~contactplan.datagen.episode.EpisodeResult`."""
    task = result.task
    nan = float("nan")
    values = {
        "episode_id": task.episode_id,
        "episode_seed": task.episode_seed,
        "slider": task.slider_name,
        "success": result.success,
        "plan_cost": nan if result.plan_cost is None else result.plan_cost,
        "lower_bound": nan if result.lower_bound is None else result.lower_bound,
        "final_position_error_m": nan if result.final_position_error_m is None else result.final_position_error_m,
        "final_angle_error_rad": nan if result.final_angle_error_rad is None else result.final_angle_error_rad,
        "replans": result.replans,
        "start": task.start,
        "goal": task.goal,
        "pusher_start": task.pusher_start,
        "friction_table": task.friction_table,
        "friction_pusher": task.friction_pusher,
        "mass_kg": task.mass_kg,
        "scale": task.scale,
        "start_offset": task.start_offset,
    }
    return {name: np.asarray(values[name], dtype=dtype).reshape(shape) for name, (dtype, shape) in EPISODE_FIELDS.items()}


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and one
    ``os.replace``: a reader sees the old file or the new one, never a part."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f".{path.name}.{os.getpid()}.partial")
    with open(temp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temp, path)


def remove_partials(root: Path) -> int:
    """Delete the temporary files of interrupted writes under ``root``; returns how many."""
    removed = 0
    for path in root.rglob("*.partial"):
        path.unlink(missing_ok=True)
        removed += 1
    return removed


def lerobot_layout(spec):
    """The :class:`~contactplan.datagen.formats.lerobot_store.Layout` of a dataset spec."""
    from contactplan.datagen.formats.lerobot_store import Layout, task_text

    return Layout(
        fps=spec.fps, image_size=spec.image_size, keypoints=spec.keypoints, tasks=tuple(task_text(s) for s in spec.sliders),
        success_position_m=spec.success_position_m, success_angle_rad=spec.success_angle_rad, robot=spec.robot,
    )


def create_store(root: Path, manifest):
    """A new, empty dataset of ``manifest``'s format and layout at ``root``."""
    spec = manifest.reference_spec
    if manifest.dataset_format == "zarr":
        from contactplan.datagen.formats.zarr_store import ZarrDataset

        attrs = {"fps": spec.fps, "image_size": spec.image_size, "keypoints": spec.keypoints, "robot": spec.robot}
        return ZarrDataset.create(Path(root), spec.image_size, spec.keypoints, attrs)
    from contactplan.datagen.formats.lerobot_store import LeRobotStore

    return LeRobotStore.create(Path(root), lerobot_layout(spec))


def open_store(root: Path, manifest, mode: str = "r"):
    """The dataset at ``root``; ``mode="r+"`` removes what an interrupted write left."""
    if manifest.dataset_format == "zarr":
        from contactplan.datagen.formats.zarr_store import ZarrDataset

        return ZarrDataset.open(Path(root), mode)
    from contactplan.datagen.formats.lerobot_store import LeRobotStore

    return LeRobotStore.open(Path(root), lerobot_layout(manifest.reference_spec), mode)
