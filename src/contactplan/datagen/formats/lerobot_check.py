"""Checks of a LeRobotDataset v3.0 (see :mod:`contactplan.datagen.validate`).

The files are read as LeRobot reads them: ``meta/info.json`` for the totals and path
templates, every ``meta/episodes/*/*.parquet`` and ``data/*/*.parquet`` file (sorted, then
concatenated), ``meta/tasks.parquet`` with pandas, videos decoded with PyAV (frames must
sit at k / fps, as LeRobot's decoders look them up within 1e-4 s).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from contactplan.datagen.formats import EPISODE_FIELDS, lerobot_layout
from contactplan.datagen.formats.lerobot_stats import QUANTILES
from contactplan.datagen.formats.lerobot_store import CODEBASE_VERSION, IMAGE_KEY, LeRobotStore, episode_data, features
from contactplan.datagen.formats.video import decode_mp4
from contactplan.datagen.validate import TIME_TOLERANCE_S, ValidationReport, check_episode, check_images

STATS_KEYS = ("min", "max", "mean", "std", "count", *QUANTILES)


def _info(root: Path, layout, report: ValidationReport) -> dict | None:
    try:
        info = json.loads((root / "meta/info.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        report.errors.append(f"meta/info.json: {exc}")
        return None
    if info.get("codebase_version") != CODEBASE_VERSION:
        report.errors.append(f"meta/info.json: codebase_version {info.get('codebase_version')!r}, expected {CODEBASE_VERSION!r}")
    if info.get("fps") != layout.fps:
        report.errors.append(f"meta/info.json: fps {info.get('fps')!r}, expected {layout.fps}")
    expected = features(layout)
    found = {k: {**v, "info": None} if k == IMAGE_KEY else v for k, v in info.get("features", {}).items()}
    if found != expected:
        differ = sorted(set(found) ^ set(expected) | {k for k in set(found) & set(expected) if found[k] != expected[k]})
        report.errors.append(f"meta/info.json: features differ from the layout at {', '.join(differ)}")
    for key in ("total_episodes", "total_frames", "data_path", "video_path", "chunks_size"):
        if key not in info:
            report.errors.append(f"meta/info.json: {key} is missing")
            return None
    return info


def _tasks(root: Path, layout, report: ValidationReport) -> None:
    import pandas as pd

    try:
        tasks = pd.read_parquet(root / "meta/tasks.parquet")
    except (OSError, ValueError) as exc:
        report.errors.append(f"meta/tasks.parquet: {exc}")
        return
    if list(tasks.index) != list(layout.tasks) or list(tasks["task_index"]) != list(range(len(layout.tasks))):
        report.errors.append("meta/tasks.parquet: tasks differ from the dataset's sliders")


def _rows(store: LeRobotStore, report: ValidationReport) -> list[dict]:
    rows = store.episode_rows()
    first = 0
    for k, row in enumerate(rows):
        if row["episode_index"] != k or row["dataset_from_index"] != first or row["dataset_to_index"] != first + row["length"]:
            report.errors.append(f"meta/episodes row {k}: episode index or index range out of sequence")
        first = row["dataset_to_index"]
        if abs(row[f"videos/{IMAGE_KEY}/to_timestamp"] - row["length"] / store.layout.fps) > TIME_TOLERANCE_S:
            report.errors.append(f"meta/episodes row {k}: video to_timestamp is not length / fps")
    if len(rows) != store.num_episodes:
        report.errors.append(f"meta/episodes holds {len(rows)} committed episodes, meta/info.json {store.num_episodes}")
    if first != store.num_steps:
        report.errors.append(f"meta/episodes covers {first} frames, meta/info.json {store.num_steps}")
    uncommitted = store.read_rows("meta/episodes", committed=False)
    if uncommitted is not None and uncommitted.num_rows > len(rows):
        report.warnings.append(f"meta/episodes: {uncommitted.num_rows - len(rows)} rows past the last commit (an interrupted append)")
    return rows


def _stats(root: Path, store: LeRobotStore, report: ValidationReport) -> None:
    try:
        stats = json.loads((root / "meta/stats.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        report.errors.append(f"meta/stats.json: {exc}")
        return
    if store.num_episodes == 0:
        return
    for feature in store.info["features"]:
        if feature not in stats or set(STATS_KEYS) - set(stats[feature]):
            report.errors.append(f"meta/stats.json: statistics of {feature} missing or incomplete")
            return
    count = stats["index"]["count"][0]
    if count != store.num_steps:
        all_rows = store.read_rows("data", committed=False)
        if all_rows is not None and count == all_rows.num_rows:
            report.warnings.append("meta/stats.json counts an episode past the last commit (an interrupted append)")
        else:
            report.errors.append(f"meta/stats.json counts {count} frames, the dataset holds {store.num_steps}")


def check_lerobot(root: Path, manifest, report: ValidationReport) -> list[dict] | None:
    """Check the LeRobot dataset at ``root``; its committed episodes' metadata (None if unreadable)."""
    layout = lerobot_layout(manifest.reference_spec)
    info = _info(root, layout, report)
    if info is None:
        return None
    _tasks(root, layout, report)
    store = LeRobotStore(root, layout)
    report.episodes, report.steps = store.num_episodes, store.num_steps
    rows = _rows(store, report)
    table = store.read_rows("data")
    if table is None and store.num_episodes:
        report.errors.append("data/ holds no parquet file")
        return None
    if table is not None:
        if table.num_rows != store.num_steps or table["index"].to_pylist() != list(range(store.num_steps)):
            report.errors.append(f"data/: {table.num_rows} committed rows with indices not 0 … {store.num_steps - 1}")
            return None
        everything = store.read_rows("data", committed=False)
        if everything.num_rows > table.num_rows:
            report.warnings.append(f"data/: {everything.num_rows - table.num_rows} rows past the last commit (an interrupted append)")
    _stats(root, store, report)
    metadata = [{n: np.asarray(r[f"contactplan/{n}"], dtype=d).reshape(s) for n, (d, s) in EPISODE_FIELDS.items()} for r in rows]
    for k, row in enumerate(rows):
        if not store.video_path(k).exists():
            report.errors.append(f"episode {k}: video {store.video_path(k).relative_to(root)} is missing")
            continue
        columns = store.frames(k)
        if not np.array_equal(columns["frame_index"], np.arange(row["length"])):
            report.errors.append(f"episode {k}: frame indices are not 0 … {row['length'] - 1}")
        try:
            images, times = decode_mp4(store.video_path(k))
        except Exception as exc:  # PyAV raises its own error types for a damaged file
            report.errors.append(f"episode {k}: video cannot be decoded: {exc}")
            continue
        check_images(k, images, layout.image_size, row["length"], report)
        check_episode(k, episode_data(columns, images), metadata[k], layout.fps, report)
        if len(times) == row["length"] and np.max(np.abs(times - np.arange(row["length"]) / layout.fps)) > TIME_TOLERANCE_S:
            report.errors.append(f"episode {k}: video frames are not at k / {layout.fps} s")
    return metadata
