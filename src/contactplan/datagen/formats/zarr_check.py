"""Checks of a Diffusion Policy zarr dataset (see :mod:`contactplan.datagen.validate`).

The store is opened read-only with the zarr 2 API, ``zarr.open(path, "r")``, as
Diffusion Policy's ``ReplayBuffer.copy_from_path`` does, and read the way it reads it:
``data/*`` up to ``meta/episode_ends[-1]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contactplan.datagen.formats import EPISODE_FIELDS
from contactplan.datagen.formats.zarr_store import DATA_KEYS
from contactplan.datagen.record import EpisodeData
from contactplan.datagen.validate import ValidationReport, check_episode, check_images

IMAGE_BLOCK_FRAMES = 512


def _expected(spec) -> dict[str, tuple[tuple[int, ...], str]]:
    s, k = spec.image_size, spec.keypoints
    return {
        "img": ((s, s, 3), "uint8"), "state": ((5,), "float32"), "action": ((2,), "float32"),
        "pusher_command": ((2,), "float32"), "keypoint": ((k, 2), "float32"), "goal": ((3,), "float32"),
        "n_contacts": ((1,), "float32"), "timestamp": ((), "float32"),
    }


def _ends(meta, report: ValidationReport) -> np.ndarray | None:
    if "episode_ends" not in meta:
        report.errors.append("meta/episode_ends is missing")
        return None
    ends = meta["episode_ends"][:]
    if ends.dtype != np.int64 or ends.ndim != 1:
        report.errors.append(f"meta/episode_ends is {ends.dtype} {ends.shape}, expected (E,) int64")
        return None
    if len(ends) and (ends[0] <= 0 or np.any(np.diff(ends) <= 0)):
        report.errors.append("meta/episode_ends is not strictly increasing from a positive first end")
        return None
    return ends


def _arrays(group, name: str, expected: dict, length: int, report: ValidationReport) -> bool:
    """Presence, dtype, shape and length (≥ ``length``) of ``group``'s arrays."""
    ok = True
    for key, (shape, dtype) in expected.items():
        if key not in group:
            report.errors.append(f"{name}/{key} is missing")
            ok = False
            continue
        array = group[key]
        if array.dtype != np.dtype(dtype) or tuple(array.shape[1:]) != tuple(shape):
            report.errors.append(f"{name}/{key} is {array.dtype} {array.shape}, expected (n, {', '.join(map(str, shape))}) {dtype}")
            ok = False
        elif array.shape[0] < length:
            report.errors.append(f"{name}/{key} holds {array.shape[0]} rows, fewer than the {length} committed")
            ok = False
        elif array.shape[0] > length:
            report.warnings.append(f"{name}/{key}: {array.shape[0] - length} rows past the last commit (an interrupted append)")
    return ok


def check_zarr(root: Path, manifest, report: ValidationReport) -> list[dict] | None:
    """Check the zarr dataset at ``root``; its committed episodes' metadata (None if unreadable)."""
    import zarr

    spec = manifest.reference_spec
    try:
        group = zarr.open(str(root), "r")
        data, meta = group["data"], group["meta"]
    except (KeyError, ValueError, OSError) as exc:
        report.errors.append(f"cannot open as a zarr 2 group with data/ and meta/: {exc}")
        return None
    ends = _ends(meta, report)
    if ends is None:
        return None
    count, steps = len(ends), int(ends[-1]) if len(ends) else 0
    report.episodes, report.steps = count, steps
    fields = {name: (shape, dtype) for name, (dtype, shape) in EPISODE_FIELDS.items()}
    if not (_arrays(data, "data", _expected(spec), steps, report) & _arrays(meta, "meta", fields, count, report)):
        return None
    metadata = [{name: meta[name][k] for name in EPISODE_FIELDS} for k in range(count)]
    low_dim = {key: data[key][:steps] for key in DATA_KEYS if key != "img"}
    starts = np.concatenate([[0], ends[:-1]])
    for k, (start, end) in enumerate(zip(starts, ends)):
        arrays = {field: low_dim[key][start:end] for key, field in DATA_KEYS.items() if key != "img"}
        episode = EpisodeData(img=np.zeros((end - start, 0, 0, 3), np.uint8), **arrays)
        check_episode(k, episode, metadata[k], spec.fps, report)
    for first in range(0, steps, IMAGE_BLOCK_FRAMES):
        last = min(steps, first + IMAGE_BLOCK_FRAMES)
        try:
            images = data["img"][first:last]
        except Exception as exc:  # a chunk that does not decompress
            report.errors.append(f"data/img rows {first}–{last}: cannot be decoded: {exc}")
            continue
        for k in np.flatnonzero((starts < last) & (ends > first)):
            lo, hi = max(starts[k], first), min(ends[k], last)
            check_images(int(k), images[lo - first:hi - first], spec.image_size, hi - lo, report)
    return metadata
