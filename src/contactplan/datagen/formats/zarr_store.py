"""Diffusion Policy's ReplayBuffer layout in zarr format 2.

Diffusion Policy's ``ReplayBuffer`` opens a dataset with the zarr 2 API
(``zarr.open(path, "r")``, ``zarr.DirectoryStore``, ``zarr.copy_store``), which reads zarr
format 2 only, so that is the format written here (with zarr-python 2.18). The root
directory is the dataset::

    data/img            (N, H, W, 3) uint8    top-down image
    data/state          (N, 5) float32        [pusher x, y, slider x, y, θ]
    data/action         (N, 2) float32        next commanded pusher position
    data/pusher_command (N, 2) float32        commanded pusher position
    data/keypoint       (N, K, 2) float32     points along the slider outline
    data/goal           (N, 3) float32        slider goal pose
    data/n_contacts     (N, 1) float32        pusher–slider contact flag (0 / 1)
    data/timestamp      (N,) float32          time in the episode (s)
    meta/episode_ends   (E,) int64            exclusive end of each episode in data/*
    meta/<field>        (E, ...)              per-episode metadata (formats.EPISODE_FIELDS)

Appending an episode writes the data arrays, then the metadata arrays, then
``meta/episode_ends``, whose new chunks are written before its ``.zarray`` (each a single
atomic file replacement by zarr's DirectoryStore): the new shape of ``episode_ends`` is the
commit. Rows past ``episode_ends[-1]`` (or metadata past its length) belong to an
interrupted append; readers ignore them (Diffusion Policy's ReplayBuffer reads
``value[:episode_ends[-1]]``) and :meth:`ZarrDataset.open` cuts them off.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contactplan.datagen.formats import EPISODE_FIELDS, STATE_NAMES, remove_partials
from contactplan.datagen.record import EpisodeData

ENDS_CHUNK = 1024
META_CHUNK = 1024
LOW_DIM_CHUNK_ROWS = 4096
IMAGE_CHUNK_BYTES = 2_000_000

DATA_KEYS = {
    "img": "img",
    "state": "state",
    "action": "action",
    "pusher_command": "pusher_command",
    "keypoint": "keypoint",
    "goal": "goal",
    "n_contacts": "contact",
    "timestamp": "timestamp",
}
"""zarr array name under data/ → :class:`EpisodeData` field."""


def _compressor():
    import numcodecs

    numcodecs.blosc.use_threads = False  # one writer thread; the bytes do not depend on it
    return numcodecs.Blosc(cname="zstd", clevel=5, shuffle=numcodecs.Blosc.BITSHUFFLE)


def _ends_array(values: np.ndarray, store, path: str | None = None, overwrite: bool = False):
    import zarr

    return zarr.array(
        np.asarray(values, dtype=np.int64), chunks=(ENDS_CHUNK,), dtype=np.int64, compressor=None,
        fill_value=0, store=store, path=path, overwrite=overwrite,
    )


class ZarrDataset:
    """A Diffusion Policy zarr dataset at ``root`` (see module docstring)."""

    def __init__(self, root: Path, group) -> None:
        self.root, self.group = Path(root), group

    @classmethod
    def create(cls, root: Path, image_size: int, keypoints: int, attrs: dict) -> "ZarrDataset":
        """An empty dataset (``root`` may exist and hold other, non-zarr files)."""
        import zarr

        store = zarr.DirectoryStore(str(root))
        group = zarr.group(store=store, overwrite=False)
        data, meta = group.require_group("data"), group.require_group("meta")
        image_rows = max(1, IMAGE_CHUNK_BYTES // (image_size * image_size * 3))
        shapes = {
            "img": ((image_size, image_size, 3), "uint8", image_rows),
            "state": ((5,), "float32", LOW_DIM_CHUNK_ROWS),
            "action": ((2,), "float32", LOW_DIM_CHUNK_ROWS),
            "pusher_command": ((2,), "float32", LOW_DIM_CHUNK_ROWS),
            "keypoint": ((keypoints, 2), "float32", LOW_DIM_CHUNK_ROWS),
            "goal": ((3,), "float32", LOW_DIM_CHUNK_ROWS),
            "n_contacts": ((1,), "float32", LOW_DIM_CHUNK_ROWS),
            "timestamp": ((), "float32", LOW_DIM_CHUNK_ROWS),
        }
        for name, (shape, dtype, rows) in shapes.items():
            data.zeros(name, shape=(0, *shape), chunks=(rows, *shape), dtype=dtype, compressor=_compressor())
        for name, (dtype, shape) in EPISODE_FIELDS.items():
            meta.zeros(name, shape=(0, *shape), chunks=(META_CHUNK, *shape), dtype=dtype, compressor=None)
        group.attrs["contactplan"] = {**attrs, "state": list(STATE_NAMES), "zarr_format": 2}
        _ends_array(np.zeros(0), store, "meta/episode_ends")  # last: its presence marks a complete creation
        return cls(root, group)

    @classmethod
    def open(cls, root: Path, mode: str = "r+") -> "ZarrDataset":
        """Open the dataset; in ``"r+"`` mode cut off what an interrupted append left."""
        import zarr

        group = zarr.open_group(zarr.DirectoryStore(str(root)), mode=mode)
        dataset = cls(root, group)
        if mode != "r":
            dataset.recover()
        return dataset

    @property
    def episode_ends(self) -> np.ndarray:
        return np.asarray(self.group["meta/episode_ends"][:], dtype=np.int64)

    @property
    def num_episodes(self) -> int:
        return int(self.group["meta/episode_ends"].shape[0])

    @property
    def num_steps(self) -> int:
        ends = self.episode_ends
        return int(ends[-1]) if len(ends) else 0

    def recover(self) -> list[str]:
        """Cut the arrays back to the committed episodes; returns what was cut."""
        ends = self.episode_ends
        steps, count = (int(ends[-1]) if len(ends) else 0), len(ends)
        cut = []
        for name, array in self.group["data"].arrays():
            if array.shape[0] != steps:
                cut.append(f"data/{name}: {array.shape[0] - steps} uncommitted rows")
                array.resize((steps, *array.shape[1:]))
        for name, array in self.group["meta"].arrays():
            if name != "episode_ends" and array.shape[0] != count:
                cut.append(f"meta/{name}: {array.shape[0] - count} uncommitted entries")
                array.resize((count, *array.shape[1:]))
        if remove_partials(self.root):
            cut.append("temporary files of an interrupted write")
        return cut

    def append(self, metadata: dict, data: EpisodeData) -> None:
        """Append one episode and commit it (see module docstring)."""
        for name, field_name in DATA_KEYS.items():
            self.group["data"][name].append(np.asarray(getattr(data, field_name)))
        for name in EPISODE_FIELDS:
            self.group["meta"][name].append(np.asarray(metadata[name])[None])
        ends = self.episode_ends
        self._commit_ends(np.append(ends, (ends[-1] if len(ends) else 0) + data.length))

    def _commit_ends(self, ends: np.ndarray) -> None:
        """Write ``meta/episode_ends`` = ``ends``: its chunks first, its ``.zarray`` last."""
        import zarr

        memory = zarr.MemoryStore()
        _ends_array(ends, memory)
        store = self.group.store
        for key in sorted(k for k in memory if not k.startswith(".")):
            store[f"meta/episode_ends/{key}"] = memory[key]
        store["meta/episode_ends/.zarray"] = memory[".zarray"]

    def metadata(self) -> list[dict]:
        """The committed episodes' metadata, in order."""
        count = self.num_episodes
        columns = {name: self.group["meta"][name][:count] for name in EPISODE_FIELDS}
        return [{name: columns[name][k] for name in EPISODE_FIELDS} for k in range(count)]

    def episode(self, index: int) -> EpisodeData:
        """Episode ``index``'s frames."""
        ends = self.episode_ends
        start, end = (int(ends[index - 1]) if index else 0), int(ends[index])
        return EpisodeData(**{field: np.asarray(self.group["data"][name][start:end]) for name, field in DATA_KEYS.items()})
