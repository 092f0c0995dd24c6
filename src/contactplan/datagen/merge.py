"""``contactplan dataset merge OUT DIR...``: one dataset from shards.

Shards made by separate runs (say, one per cluster node, each with its own ``--seed``)
are concatenated in the order given: every episode of the first, then of the second, …
Their specs must agree except for the seed, and no shard may appear twice. LeRobot
videos and per-episode statistics are copied as they are (no re-encoding); zarr arrays
are copied row for row. The result is written beside ``OUT`` and renamed into place at
the end, so ``OUT`` never holds half a merge.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np

from contactplan.datagen.formats import create_store, open_store
from contactplan.datagen.manifest import Manifest, read_manifest, write_manifest
from contactplan.errors import InputError


def _sources(sources: list[Path]) -> list[Manifest]:
    manifests = []
    for path in sources:
        manifest = read_manifest(path) if Path(path).is_dir() else None
        if manifest is None:
            raise InputError(f"{path} holds no contactplan dataset.")
        manifests.append(manifest)
    first = manifests[0]
    reference = replace(first.reference_spec, seed=0)
    for path, manifest in zip(sources[1:], manifests[1:]):
        if manifest.dataset_format != first.dataset_format:
            raise InputError(f"{path} is a {manifest.dataset_format} dataset, {sources[0]} a {first.dataset_format} one.")
        if replace(manifest.reference_spec, seed=0) != reference:
            raise InputError(f"{path} was made with other settings than {sources[0]} (only --seed may differ).")
    digests = [json_key(m) for m in manifests]
    if len(set(digests)) != len(digests) or len({Path(p).resolve() for p in sources}) != len(sources):
        raise InputError("a dataset appears twice among the sources: its episodes would be duplicated.")
    return manifests


def json_key(manifest: Manifest) -> str:
    import json

    return json.dumps(manifest.to_json(), sort_keys=True)


def _copy_episodes(target, source, dataset_format: str) -> None:
    if dataset_format == "zarr":
        for k, meta in enumerate(source.metadata()):
            target.append(meta, source.episode(k))
        return
    from contactplan.datagen.formats.lerobot_store import episode_data, row_stats

    for k, (meta, row) in enumerate(zip(source.metadata(), source.episode_rows())):
        columns = source.frames(k)
        data = episode_data(columns, np.zeros((len(columns["timestamp"]), 0, 0, 3), np.uint8))
        target.append(meta, data, video=source.video_path(k).read_bytes(), stats=row_stats(row))


def merge(out: Path, sources: list[Path]) -> dict:
    """Merge ``sources`` into a new dataset ``out``; a summary.

    Raises:
        InputError: ``out`` exists and is not empty, fewer than one source, a source that
            is no dataset, shards of different formats or settings, a shard given twice.
    """
    out, sources = Path(out), [Path(p) for p in sources]
    if not sources:
        raise InputError("merge needs at least one dataset to merge.")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"{out} exists and is not empty; merge writes a new dataset.")
    manifests = _sources(sources)
    manifest = Manifest(manifests[0].dataset_format, None, tuple(m.to_json() for m in manifests))
    work = out.with_name(f".{out.name}.merging-{os.getpid()}")
    shutil.rmtree(work, ignore_errors=True)
    try:
        work.mkdir(parents=True)
        write_manifest(work, manifest)
        target = create_store(work, manifest)
        for path, source_manifest in zip(sources, manifests):
            _copy_episodes(target, open_store(path, source_manifest, "r"), manifest.dataset_format)
        episodes, steps = target.num_episodes, target.num_steps
        if out.exists():
            out.rmdir()
        os.replace(work, out)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {"dataset": str(out), "format": manifest.dataset_format, "episodes": episodes, "steps": steps, "sources": [str(p) for p in sources]}
