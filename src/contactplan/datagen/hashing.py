"""A content hash of a dataset: equal hashes, the same data for its readers.

SHA-256 over, in a fixed order: the manifest (canonical JSON); for zarr, every array's
path, dtype, shape and committed content (``data/*`` up to ``episode_ends[-1]``,
``meta/*`` up to the number of episodes) and the root attributes; for LeRobot, the path
and bytes of every file under ``meta/``, ``data/`` and ``videos/``. The journal (times,
attempts) and staged episodes are not part of a dataset's content. Decoded zarr content
is hashed rather than its chunk files, whose bytes past an array's end may hold what an
interrupted append left.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from contactplan.datagen.manifest import read_manifest
from contactplan.errors import InputError

BLOCK_ROWS = 1024


def _zarr(root: Path, digest) -> None:
    import zarr

    group = zarr.open(str(root), "r")
    ends = group["meta/episode_ends"][:]
    extents = {"data": int(ends[-1]) if len(ends) else 0, "meta": len(ends)}
    digest.update(json.dumps(dict(group.attrs), sort_keys=True).encode())
    for folder, rows in extents.items():
        for name in sorted(group[folder].array_keys()):
            array = group[folder][name]
            length = len(ends) if name == "episode_ends" else rows
            digest.update(f"{folder}/{name} {array.dtype.str} {(length, *array.shape[1:])}".encode())
            for start in range(0, length, BLOCK_ROWS):
                digest.update(array[start:min(length, start + BLOCK_ROWS)].tobytes())


def _files(root: Path, digest) -> None:
    for folder in ("meta", "data", "videos"):
        for path in sorted(p for p in (root / folder).rglob("*") if p.is_file()):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())


def content_hash(root: Path) -> str:
    """The hex SHA-256 content hash of the dataset at ``root`` (see module docstring)."""
    root = Path(root)
    manifest = read_manifest(root)
    if manifest is None:
        raise InputError(f"{root} holds no contactplan dataset.")
    digest = hashlib.sha256(json.dumps(manifest.to_json(), sort_keys=True).encode())
    (_zarr if manifest.dataset_format == "zarr" else _files)(root, digest)
    return digest.hexdigest()
