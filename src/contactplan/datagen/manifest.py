"""A dataset directory: its manifest, its journal of attempts, its staged episodes.

Besides the format's own files, a dataset directory holds ``.contactplan/``:

* ``dataset.json`` — the manifest: the dataset format and the :class:`DatasetSpec` that
  fixes the content (or, for a merge, the specs of its sources). Written once, when the
  directory is created; a later run with another spec is refused.
* ``journal.jsonl`` — one line per resolved episode draw, in draw order: its status,
  whether it is in the dataset, its errors, times and attempts (times live only here, so
  that the dataset's files do not depend on how fast it was made). A line is appended
  after the dataset commits the episode; a torn last line (the run was killed while
  writing it) is ignored.
* ``staging/<id>.pkl`` — finished episodes waiting for an earlier draw, so that the
  dataset receives episodes in draw order (the same order on any engine); a killed run
  keeps them for the next.
* ``lock`` — held (``flock``) by the run writing the directory.

Episodes are resolved in draw order, so the resolved draws are always 0 … c − 1: those
in the journal and those committed to the dataset (a run killed between the two commits
is repaired from the dataset's own per-episode metadata).
"""

from __future__ import annotations

import fcntl
import json
import os
import pickle
from dataclasses import dataclass, field
from pathlib import Path

from contactplan.datagen.formats import atomic_write
from contactplan.datagen.spec import DatasetSpec
from contactplan.errors import InputError

MANIFEST_FORMAT = "contactplan.datagen/1"
FOLDER = ".contactplan"


@dataclass(frozen=True)
class Manifest:
    """The identity of a dataset directory.

    Attributes:
        dataset_format: ``"zarr"`` or ``"lerobot"``.
        spec: the spec of a generated dataset (None for a merge).
        merged_from: for a merge, the manifests of its sources (JSON), in order.
    """

    dataset_format: str
    spec: DatasetSpec | None
    merged_from: tuple[dict, ...] = field(default_factory=tuple)

    def to_json(self) -> dict:
        out = {"format": MANIFEST_FORMAT, "dataset_format": self.dataset_format}
        if self.spec is not None:
            out.update(spec=self.spec.to_json(), spec_digest=self.spec.digest)
        if self.merged_from:
            out["merged_from"] = list(self.merged_from)
        return out

    @classmethod
    def from_json(cls, data: dict, where: str) -> "Manifest":
        if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
            raise InputError(f"{where} is not a contactplan dataset manifest (format {MANIFEST_FORMAT}).")
        spec = DatasetSpec.from_json(data["spec"]) if "spec" in data else None
        return cls(str(data["dataset_format"]), spec, tuple(data.get("merged_from", ())))

    @property
    def reference_spec(self) -> DatasetSpec:
        """The spec whose layout the files follow (a merge's first source's)."""
        if self.spec is not None:
            return self.spec
        return Manifest.from_json(self.merged_from[0], "merged_from[0]").reference_spec


def manifest_path(root: Path) -> Path:
    return Path(root) / FOLDER / "dataset.json"


def read_manifest(root: Path) -> Manifest | None:
    """The manifest of ``root`` (None if it has none)."""
    path = manifest_path(root)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read the manifest {path}: {exc}") from None
    return Manifest.from_json(data, str(path))


def write_manifest(root: Path, manifest: Manifest) -> None:
    atomic_write(manifest_path(root), json.dumps(manifest.to_json(), indent=1, sort_keys=True).encode())


def _unborn(root: Path) -> bool:
    """Whether ``root`` is empty but for a ``.contactplan/`` that holds no manifest, only a
    lock and ``*.partial`` files."""
    entries = list(root.iterdir())
    if not entries:
        return True
    if [e.name for e in entries] != [FOLDER] or not entries[0].is_dir():
        return False
    return all(p.is_file() and (p.name == "lock" or p.name.endswith(".partial")) for p in entries[0].iterdir())


def check_target(root: Path, manifest: Manifest) -> bool:
    """Whether ``root`` already holds this dataset (True: continue it) or is free for it
    (False: absent, empty, or holding only what a run killed before its manifest was
    written leaves: ``.contactplan/`` with a lock and temporary files); InputError if it
    holds anything else."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise InputError(f"{root} exists and is not a directory.")
    if not root.exists() or _unborn(root):
        return False
    existing = read_manifest(root)
    if existing is None:
        raise InputError(f"{root} is not empty and holds no contactplan dataset; choose an empty or new directory.")
    if existing.spec is None:
        raise InputError(f"{root} holds a merged dataset; generate into a new directory.")
    if existing.dataset_format != manifest.dataset_format or existing.spec != manifest.spec:
        theirs, ours = existing.spec.to_json(), manifest.spec.to_json()
        differ = sorted(k for k in ours if theirs.get(k) != ours.get(k)) or ["format"]
        raise InputError(
            f"{root} holds another dataset (its {', '.join(differ)} differ from this run's); "
            "use another directory, or run with the same settings (or --resume) to continue it."
        )
    return True


class DirectoryLock:
    """An exclusive ``flock`` on ``root/.contactplan/lock`` for the life of a run."""

    def __init__(self, root: Path) -> None:
        path = Path(root) / FOLDER / "lock"
        path.parent.mkdir(parents=True, exist_ok=True)
        self.handle = open(path, "a+")
        try:
            fcntl.flock(self.handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.handle.close()
            raise InputError(f"{root} is being written by another run.") from None

    def release(self) -> None:
        fcntl.flock(self.handle, fcntl.LOCK_UN)
        self.handle.close()


class Journal:
    """``journal.jsonl``: one JSON line per resolved draw (see module docstring)."""

    def __init__(self, root: Path) -> None:
        self.path = Path(root) / FOLDER / "journal.jsonl"

    def entries(self) -> dict[int, dict]:
        """Resolved draws: episode id → entry (a torn last line is ignored)."""
        out: dict[int, dict] = {}
        if not self.path.exists():
            return out
        for line in self.path.read_text().splitlines():
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            out[int(entry["episode_id"])] = entry
        return out

    def append(self, entry: dict) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(entry, sort_keys=True, default=float)
        with open(self.path, "a") as handle:
            if handle.tell() and not self._ends_with_newline():
                handle.write("\n")  # a torn line from a killed run stays on its own
            handle.write(text + "\n")
            handle.flush()
            os.fsync(handle.fileno())

    def _ends_with_newline(self) -> bool:
        with open(self.path, "rb") as handle:
            handle.seek(-1, os.SEEK_END)
            return handle.read(1) == b"\n"


class Staging:
    """``staging/``: finished episodes waiting for their turn (see module docstring)."""

    def __init__(self, root: Path) -> None:
        self.folder = Path(root) / FOLDER / "staging"

    def _path(self, episode_id: int) -> Path:
        return self.folder / f"{episode_id:08d}.pkl"

    def put(self, result) -> None:
        atomic_write(self._path(result.task.episode_id), pickle.dumps(result))

    def ids(self) -> list[int]:
        return sorted(int(p.stem) for p in self.folder.glob("*.pkl")) if self.folder.exists() else []

    def take(self, episode_id: int):
        """The staged result of ``episode_id`` (None if absent or unreadable); the file stays
        until :meth:`drop`."""
        try:
            return pickle.loads(self._path(episode_id).read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError):
            return None

    def drop(self, episode_id: int) -> None:
        self._path(episode_id).unlink(missing_ok=True)
