"""LeRobotDataset v3.0, written with pyarrow and PyAV.

Layout (the feature names of ``lerobot/pusht``, plus the pushing task's own)::

    meta/info.json                 codebase_version "v3.0", fps, features, totals, path templates
    meta/stats.json                dataset statistics (formats.lerobot_stats)
    meta/tasks.parquet             one task per slider ("push the tee onto its goal outline")
    meta/episodes/chunk-000/file-000.parquet   per-episode rows: length, index range,
                                   file indices, video timestamps, stats/…, contactplan/…
    data/chunk-000/file-000.parquet            per-frame rows
    videos/observation.image/chunk-000/file-000.mp4   one H.264 file per episode

Per frame: ``observation.image`` (video, H × W × 3), ``observation.state`` (2: pusher x, y),
``action`` (2: the next commanded pusher position), ``observation.environment_state``
(2K: the outline keypoints, flattened), ``observation.slider_pose`` (3),
``observation.goal`` (3), ``observation.pusher_command`` (2), ``observation.contact``,
``next.reward`` / ``next.success`` (1 / True where the next frame's slider lies within the
success tolerance of the goal), ``next.done`` (True on the last frame), and LeRobot's
``timestamp``, ``frame_index``, ``episode_index``, ``index``, ``task_index``.

Data and episode rows are packed ``EPISODES_PER_FILE`` episodes to a file, each file
rewritten whole (through a temporary file and one rename) as an episode joins it; every
episode's video is its own file. The commit of an episode is the rename of
``meta/info.json`` with the new totals: LeRobot reads ``total_episodes`` and
``total_frames`` from it and finds every earlier episode's rows and video in place, so
rows of a later, uncommitted episode in the packed files are never reached. Opening the
dataset for writing removes them.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contactplan.datagen.formats import EPISODE_FIELDS, atomic_write, remove_partials
from contactplan.datagen.formats.lerobot_stats import StatsAggregate, feature_stats, to_json
from contactplan.datagen.formats.video import decode_mp4, encode_mp4, video_info
from contactplan.datagen.record import EpisodeData

CODEBASE_VERSION = "v3.0"
IMAGE_KEY = "observation.image"
EPISODES_PER_FILE = 100
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
VECTORS = {
    "observation.state": 2, "action": 2, "observation.slider_pose": 3, "observation.goal": 3, "observation.pusher_command": 2,
}
SCALARS = {
    "observation.contact": "float32", "next.reward": "float32", "next.done": "bool", "next.success": "bool",
    "timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64", "task_index": "int64",
}


@dataclass(frozen=True)
class Layout:
    """What a LeRobot dataset's files depend on besides its episodes."""

    fps: int
    image_size: int
    keypoints: int
    tasks: tuple[str, ...]
    success_position_m: float
    success_angle_rad: float
    robot: str = "finger"


def task_text(slider: str) -> str:
    return f"Push the {slider.replace('_', ' ')} onto the green outline of its goal pose."


def features(layout: Layout, info: dict | None = None) -> dict:
    """The ``features`` entry of ``meta/info.json``."""
    s = layout.image_size
    out = {IMAGE_KEY: {"dtype": "video", "shape": [s, s, 3], "names": ["height", "width", "channel"], "info": info}}
    names = {
        "observation.state": ["pusher_x", "pusher_y"], "action": ["pusher_x", "pusher_y"],
        "observation.slider_pose": ["x", "y", "theta"], "observation.goal": ["x", "y", "theta"],
        "observation.pusher_command": ["pusher_x", "pusher_y"],
    }
    for key, size in VECTORS.items():
        out[key] = {"dtype": "float32", "shape": [size], "names": names[key]}
    out["observation.environment_state"] = {
        "dtype": "float32", "shape": [2 * layout.keypoints],
        "names": [f"keypoint_{k}_{axis}" for k in range(layout.keypoints) for axis in "xy"],
    }
    for key, dtype in SCALARS.items():
        out[key] = {"dtype": dtype, "shape": [1], "names": None}
    return out


def _group(index: int) -> tuple[int, int]:
    """(chunk index, file index) of the packed file holding episode ``index``."""
    return divmod(index // EPISODES_PER_FILE, CHUNKS_SIZE)


def frame_columns(data: EpisodeData, episode: int, first_index: int, task_index: int, layout: Layout) -> dict[str, np.ndarray]:
    """An episode's per-frame columns (see module docstring)."""
    from contactplan.pushing.reference import wrap_angle

    state, goal = np.asarray(data.state), np.asarray(data.goal)
    close = (np.linalg.norm(state[:, 2:4] - goal[:, :2], axis=1) <= layout.success_position_m) & (
        np.abs(wrap_angle(state[:, 4] - goal[:, 2])) <= layout.success_angle_rad
    )
    reached = np.append(close[1:], close[-1:])
    t = data.length
    return {
        "observation.state": state[:, :2], "action": data.action, "observation.slider_pose": state[:, 2:5],
        "observation.goal": goal, "observation.pusher_command": data.pusher_command,
        "observation.environment_state": np.asarray(data.keypoint).reshape(t, -1),
        "observation.contact": data.contact[:, 0], "next.reward": reached.astype(np.float32),
        "next.done": np.arange(t) == t - 1, "next.success": reached,
        "timestamp": data.timestamp, "frame_index": np.arange(t), "episode_index": np.full(t, episode),
        "index": first_index + np.arange(t), "task_index": np.full(t, task_index),
    }


def _frame_table(columns: dict[str, np.ndarray]):
    import pyarrow as pa

    arrays = {}
    for key, values in columns.items():
        if key in SCALARS:
            arrays[key] = pa.array(np.asarray(values).astype(SCALARS[key]))
        else:
            flat = np.ascontiguousarray(values, dtype=np.float32)
            arrays[key] = pa.FixedSizeListArray.from_arrays(pa.array(flat.reshape(-1)), flat.shape[1])
    return pa.table(arrays)


def _parquet_bytes(table) -> bytes:
    import pyarrow.parquet as pq

    buffer = io.BytesIO()
    pq.write_table(table, buffer)
    return buffer.getvalue()


class LeRobotStore:
    """A LeRobotDataset v3.0 at ``root`` (see module docstring)."""

    def __init__(self, root: Path, layout: Layout) -> None:
        self.root, self.layout = Path(root), layout
        self.info = json.loads((self.root / "meta/info.json").read_text())
        self._stats = StatsAggregate()

    @classmethod
    def create(cls, root: Path, layout: Layout) -> "LeRobotStore":
        import pandas as pd

        root = Path(root)
        info = {
            "codebase_version": CODEBASE_VERSION, "robot_type": layout.robot, "total_episodes": 0, "total_frames": 0,
            "total_tasks": len(layout.tasks), "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200, "fps": layout.fps, "splits": {}, "data_path": DATA_PATH,
            "video_path": VIDEO_PATH, "features": features(layout),
        }
        buffer = io.BytesIO()
        pd.DataFrame({"task_index": np.arange(len(layout.tasks), dtype=np.int64)}, index=list(layout.tasks)).to_parquet(buffer)
        atomic_write(root / "meta/tasks.parquet", buffer.getvalue())
        atomic_write(root / "meta/stats.json", b"{}")
        atomic_write(root / "meta/info.json", json.dumps(info, indent=2).encode())
        return cls(root, layout)

    @classmethod
    def open(cls, root: Path, layout: Layout, mode: str = "r+") -> "LeRobotStore":
        """Open the dataset; in ``"r+"`` mode remove what an interrupted append left."""
        store = cls(root, layout)
        for row in store.episode_rows():
            store._stats.add(row_stats(row))
        if mode != "r":
            store.recover()
        return store

    @property
    def num_episodes(self) -> int:
        return int(self.info["total_episodes"])

    @property
    def num_steps(self) -> int:
        return int(self.info["total_frames"])

    def read_rows(self, folder: str, committed: bool = True):
        """The rows of every parquet file under ``folder`` ("data" or "meta/episodes"),
        sorted by path and concatenated as LeRobot does; only the committed episodes'
        unless ``committed`` is False. None if there is no file."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        paths = sorted((self.root / folder).glob("*/*.parquet"))
        tables = [pq.read_table(p) for p in paths]
        if not tables:
            return None
        table = pa.concat_tables(tables, promote_options="default")
        if committed:
            import pyarrow.compute as pc

            table = table.filter(pc.less(table["episode_index"], self.num_episodes))
        return table

    def episode_rows(self) -> list[dict]:
        """The committed episodes' rows of ``meta/episodes``, in order."""
        table = self.read_rows("meta/episodes")
        return [] if table is None else table.to_pylist()

    def recover(self) -> list[str]:
        """Remove rows, files and statistics of episodes past the committed total."""
        count, cut = self.num_episodes, []
        for folder in ("data", "meta/episodes"):
            for path in sorted((self.root / folder).glob("*/*.parquet")):
                cut += self._trim(path, count)
        for path in sorted((self.root / "videos").glob("*/*/*.mp4")):
            chunk, index = int(path.parent.name.split("-")[1]), int(path.stem.split("-")[1])
            if chunk * CHUNKS_SIZE + index >= count:
                path.unlink()
                cut.append(f"{path.relative_to(self.root)}: uncommitted episode")
        stats = json.dumps(to_json(self._stats.result()), indent=2).encode()
        if (self.root / "meta/stats.json").read_bytes() != stats:
            atomic_write(self.root / "meta/stats.json", stats)
            cut.append("meta/stats.json: statistics of uncommitted episodes")
        if remove_partials(self.root):
            cut.append("temporary files of an interrupted write")
        return cut

    def _trim(self, path: Path, count: int) -> list[str]:
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        keep = table.filter(pc.less(table["episode_index"], count))
        if keep.num_rows == table.num_rows:
            return []
        if keep.num_rows == 0:
            path.unlink()
        else:
            atomic_write(path, _parquet_bytes(keep))
        return [f"{path.relative_to(self.root)}: {table.num_rows - keep.num_rows} uncommitted rows"]

    def append(self, metadata: dict, data: EpisodeData, video: bytes | None = None, stats: dict | None = None) -> None:
        """Append one episode and commit it; ``video`` (its MP4 file) and ``stats`` (its
        statistics) are made from ``data`` unless given (a merge copies them)."""
        import pyarrow as pa

        e, first = self.num_episodes, int(self.info["total_frames"])
        slider = str(metadata["slider"])
        task_index = self.layout.tasks.index(task_text(slider))
        columns = frame_columns(data, e, first, task_index, self.layout)
        if stats is None:
            stats = {IMAGE_KEY: feature_stats(np.asarray(data.img), image=True)}
            stats.update({key: feature_stats(np.asarray(value).reshape(data.length, -1)) for key, value in columns.items()})
        chunk, index = divmod(e, CHUNKS_SIZE)
        video_path = self.root / VIDEO_PATH.format(video_key=IMAGE_KEY, chunk_index=chunk, file_index=index)
        atomic_write(video_path, encode_mp4(np.asarray(data.img), self.layout.fps) if video is None else video)
        group_chunk, group_file = _group(e)
        self._extend(self.root / DATA_PATH.format(chunk_index=group_chunk, file_index=group_file), _frame_table(columns), e)
        row = {
            "episode_index": e, "tasks": [task_text(slider)], "length": data.length,
            "data/chunk_index": group_chunk, "data/file_index": group_file,
            "dataset_from_index": first, "dataset_to_index": first + data.length,
            f"videos/{IMAGE_KEY}/chunk_index": chunk, f"videos/{IMAGE_KEY}/file_index": index,
            f"videos/{IMAGE_KEY}/from_timestamp": 0.0, f"videos/{IMAGE_KEY}/to_timestamp": data.length / self.layout.fps,
            "meta/episodes/chunk_index": group_chunk, "meta/episodes/file_index": group_file,
            **{f"stats/{key}/{name}": np.asarray(value).tolist() for key, values in stats.items() for name, value in values.items()},
            **{f"contactplan/{name}": np.asarray(metadata[name]).tolist() for name in EPISODE_FIELDS},
        }
        self._extend(self.root / EPISODES_PATH.format(chunk_index=group_chunk, file_index=group_file), pa.Table.from_pylist([row]), e)
        self._stats.add(stats)
        atomic_write(self.root / "meta/stats.json", json.dumps(to_json(self._stats.result()), indent=2).encode())
        if self.info["features"][IMAGE_KEY]["info"] is None:
            self.info["features"][IMAGE_KEY]["info"] = video_info(video_path)
        self.info.update(total_episodes=e + 1, total_frames=first + data.length, splits={"train": f"0:{e + 1}"})
        atomic_write(self.root / "meta/info.json", json.dumps(self.info, indent=2).encode())

    def _extend(self, path: Path, table, episode: int) -> None:
        """Rewrite the packed file ``path`` with its rows of earlier episodes and ``table``."""
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        if path.exists():
            old = pq.read_table(path)
            old = old.filter(pc.less(old["episode_index"], episode))
            table = pa.concat_tables([old, table.cast(old.schema)]) if old.num_rows else table
        atomic_write(path, _parquet_bytes(table))

    def metadata(self) -> list[dict]:
        """The committed episodes' :data:`EPISODE_FIELDS`, in order."""
        out = []
        for row in self.episode_rows():
            out.append({name: np.asarray(row[f"contactplan/{name}"], dtype=dtype).reshape(shape) for name, (dtype, shape) in EPISODE_FIELDS.items()})
        return out

    def video_path(self, index: int) -> Path:
        chunk, file = divmod(index, CHUNKS_SIZE)
        return self.root / VIDEO_PATH.format(video_key=IMAGE_KEY, chunk_index=chunk, file_index=file)

    def frames(self, index: int) -> dict[str, np.ndarray]:
        """Episode ``index``'s per-frame columns (NumPy arrays, in frame order)."""
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        chunk, file = _group(index)
        table = pq.read_table(self.root / DATA_PATH.format(chunk_index=chunk, file_index=file))
        table = table.filter(pc.equal(table["episode_index"], index))
        return {name: np.asarray(table[name].to_pylist()) for name in table.column_names}

    def episode(self, index: int) -> EpisodeData:
        """Episode ``index``'s frames (images decoded from its video)."""
        return episode_data(self.frames(index), decode_mp4(self.video_path(index))[0])


def episode_data(columns: dict[str, np.ndarray], images: np.ndarray) -> EpisodeData:
    """:class:`EpisodeData` of an episode's per-frame columns and decoded images."""
    t = len(columns["timestamp"])
    return EpisodeData(
        timestamp=columns["timestamp"].astype(np.float32),
        state=np.hstack([columns["observation.state"], columns["observation.slider_pose"]]).astype(np.float32),
        pusher_command=columns["observation.pusher_command"].astype(np.float32),
        action=columns["action"].astype(np.float32),
        keypoint=columns["observation.environment_state"].reshape(t, -1, 2).astype(np.float32),
        goal=columns["observation.goal"].astype(np.float32),
        contact=columns["observation.contact"].reshape(t, 1).astype(np.float32),
        img=images,
    )


def row_stats(row: dict) -> dict[str, dict[str, np.ndarray]]:
    """An episode row's ``stats/<feature>/<stat>`` columns as arrays."""
    stats: dict[str, dict[str, np.ndarray]] = {}
    for key, value in row.items():
        if key.startswith("stats/"):
            feature, name = key[len("stats/"):].rsplit("/", 1)
            stats.setdefault(feature, {})[name] = np.asarray(value)
    return stats
