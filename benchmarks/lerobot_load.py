"""Load a contactplan LeRobot dataset with LeRobot's own ``LeRobotDataset`` and check it.

Run with the Python of LeRobot's environment (benchmarks/lerobot_env.sh makes one):

    /work/venvs/lerobot311/bin/python benchmarks/lerobot_load.py DIR

Checks, for every frame: LeRobot's item against the dataset's own parquet rows (read with
pyarrow) — every low-dimensional feature equal; its ``observation.image`` (decoded by
LeRobot's video backend) against the same frame decoded by PyAV, within 3/255 in mean;
then a training-style query with ``delta_timestamps`` (two images, sixteen actions) through
a torch DataLoader. Prints one JSON line: versions, counts, the largest differences.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main(root: Path) -> dict:
    import av
    import numpy as np
    import pyarrow.parquet as pq
    import torch

    import lerobot
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset("contactplan/demonstrations", root=root)
    table = pq.read_table(sorted((root / "data").glob("*/*.parquet")))
    rows = table.to_pylist()
    videos: dict[int, np.ndarray] = {}
    worst_image, checked = 0.0, 0
    for index in range(len(dataset)):
        item, row = dataset[index], rows[index]
        for key, value in row.items():
            if key in item:
                assert np.allclose(item[key].numpy(), np.asarray(value, dtype=np.float64), atol=0), (index, key)
        episode = int(row["episode_index"])
        if episode not in videos:
            path = root / dataset.meta.get_video_file_path(episode, "observation.image")
            with av.open(str(path)) as container:
                videos[episode] = np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])
        reference = torch.from_numpy(videos[episode][row["frame_index"]]).permute(2, 0, 1).float() / 255.0
        image = item["observation.image"]
        assert image.shape == reference.shape and float(image.min()) >= 0.0 and float(image.max()) <= 1.0
        worst_image = max(worst_image, float((image - reference).abs().mean()))
        checked += 1
    assert worst_image <= 3 / 255, worst_image
    horizon = LeRobotDataset(
        "contactplan/demonstrations", root=root,
        delta_timestamps={"observation.image": [-0.1, 0.0], "observation.state": [-0.1, 0.0], "action": [k / dataset.fps for k in range(16)]},
    )
    batch = next(iter(torch.utils.data.DataLoader(horizon, batch_size=8, shuffle=True, num_workers=0)))
    assert tuple(batch["observation.image"].shape[1:]) == (2, 3, dataset.meta.shapes["observation.image"][0], dataset.meta.shapes["observation.image"][1])
    assert tuple(batch["action"].shape[1:]) == (16, 2)
    return {
        "lerobot": lerobot.__version__, "torch": torch.__version__, "codebase_version": dataset.meta.info["codebase_version"],
        "video_backend": dataset.video_backend, "episodes": dataset.num_episodes, "frames": len(dataset),
        "frames_checked": checked, "largest_image_difference": worst_image, "batch_action_shape": list(batch["action"].shape),
    }


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: lerobot_load.py DATASET_DIR")
    print(json.dumps(main(Path(sys.argv[1]))))
