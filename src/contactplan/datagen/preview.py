"""``contactplan dataset preview DIR``: a PNG grid of a few episodes.

One row per episode (the first ``count``, or evenly spread over the dataset): its first
frame, its last frame (as a policy sees them), and its paths over the table — the
slider's centre (blue) and the pusher's centre (red) at every frame, with the slider's
start (grey) and goal (green) outlines.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contactplan.datagen.formats import open_store
from contactplan.datagen.manifest import read_manifest
from contactplan.errors import InputError


def _outline(meta: dict, pose: np.ndarray) -> np.ndarray:
    from contactplan.datagen.tasks import scaled_slider

    outline = scaled_slider(str(meta["slider"]), float(meta["scale"])).outline
    c, s = np.cos(pose[2]), np.sin(pose[2])
    points = outline @ np.array([[c, s], [-s, c]]) + pose[:2]
    return np.vstack([points, points[:1]])


def preview(root: Path, out: Path | None = None, count: int = 6) -> Path:
    """Write the grid to ``out`` (default ``root/preview.png``); returns its path.

    Raises:
        InputError: ``root`` holds no dataset, or no episode.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = Path(root)
    manifest = read_manifest(root) if root.is_dir() else None
    if manifest is None:
        raise InputError(f"{root} holds no contactplan dataset.")
    store = open_store(root, manifest, "r")
    if store.num_episodes == 0:
        raise InputError(f"{root} holds no episode yet.")
    metadata = store.metadata()
    shown = np.unique(np.linspace(0, store.num_episodes - 1, min(count, store.num_episodes)).round().astype(int))
    figure, axes = plt.subplots(len(shown), 3, figsize=(7.5, 2.5 * len(shown)), squeeze=False)
    for row, k in zip(axes, shown):
        data, meta = store.episode(int(k)), metadata[int(k)]
        for axis, frame, label in ((row[0], 0, "first"), (row[1], data.length - 1, "last")):
            axis.imshow(data.img[frame], interpolation="nearest")
            axis.set_title(f"episode {k} ({meta['slider']}): {label} frame", fontsize=8)
            axis.axis("off")
        axis = row[2]
        axis.plot(*_outline(meta, data.state[0, 2:5]).T, color="0.5", lw=1)
        axis.plot(*_outline(meta, np.asarray(meta["goal"], dtype=float)).T, color="tab:green", lw=1)
        axis.plot(data.state[:, 2], data.state[:, 3], color="tab:blue", lw=1)
        axis.plot(data.state[:, 0], data.state[:, 1], color="tab:red", lw=1)
        axis.set_xlim(-0.35, 0.35)
        axis.set_ylim(-0.35, 0.35)
        axis.set_aspect("equal")
        axis.tick_params(labelsize=6)
        outcome = "success" if bool(meta["success"]) else "failed"
        axis.set_title(f"{data.length} frames, {outcome}, {1e3 * float(meta['final_position_error_m']):.1f} mm", fontsize=8)
    figure.tight_layout()
    out = Path(out) if out is not None else root / "preview.png"
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out
