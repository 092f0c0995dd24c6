"""Feature statistics of a LeRobot dataset (``meta/stats.json``, and per episode).

Per episode and feature: ``min``, ``max``, ``mean``, ``std`` (population), ``count`` and
the quantiles ``q01``, ``q10``, ``q50``, ``q90``, ``q99`` over its frames, elementwise for
vectors and per channel for images (pixels scaled to [0, 1], arrays of shape (3, 1, 1)),
as LeRobot keeps them. The dataset's statistics aggregate the episodes' exactly for
count, min, max, mean and std (pooled variance); its quantiles are the count-weighted
means of the episodes' quantiles, an approximation (LeRobot aggregates them the same way).
Aggregating in episode order makes the result independent of how the run was split.
"""

from __future__ import annotations

import numpy as np

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


def _image_stats(images: np.ndarray) -> dict[str, np.ndarray]:
    """Per-channel statistics of uint8 images on [0, 1] from their histograms: the same
    order statistics (linearly interpolated quantiles, as ``numpy.quantile``) without sorting."""
    flat = np.asarray(images, dtype=np.uint8).reshape(-1, 3)
    n, levels = len(flat), np.arange(256, dtype=np.float64)
    out: dict[str, list] = {key: [] for key in ("min", "max", "mean", "std", *QUANTILES)}
    for channel in range(3):
        counts = np.bincount(flat[:, channel], minlength=256).astype(np.float64)
        cumulative = np.cumsum(counts)
        mean = float(counts @ levels) / n
        present = np.flatnonzero(counts)
        out["min"].append(levels[present[0]])
        out["max"].append(levels[present[-1]])
        out["mean"].append(mean)
        out["std"].append(np.sqrt(max(float(counts @ levels**2) / n - mean**2, 0.0)))
        for key, q in QUANTILES.items():
            h = (n - 1) * q
            low, high = np.searchsorted(cumulative, [np.floor(h), np.ceil(h)], side="right")
            out[key].append(levels[low] + (h - np.floor(h)) * (levels[high] - levels[low]))
    stats = {key: np.asarray(values).reshape(3, 1, 1) / 255.0 for key, values in out.items()}
    stats["count"] = np.array([len(images)], dtype=np.int64)
    return stats


def feature_stats(values: np.ndarray, image: bool = False) -> dict[str, np.ndarray]:
    """Statistics of one feature over an episode's frames: ``values`` is (T, d), or
    (T, H, W, 3) uint8 for an image."""
    if image:
        return _image_stats(values)
    flat = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    shape = flat.shape[1:]
    stats = {
        "min": flat.min(axis=0),
        "max": flat.max(axis=0),
        "mean": flat.mean(axis=0),
        "std": flat.std(axis=0),
    }
    stats.update({key: np.quantile(flat, q, axis=0) for key, q in QUANTILES.items()})
    stats = {key: value.reshape(shape) for key, value in stats.items()}
    stats["count"] = np.array([len(values)], dtype=np.int64)
    return stats


class StatsAggregate:
    """Running aggregate of episodes' :func:`feature_stats` (see module docstring)."""

    def __init__(self) -> None:
        self._sums: dict[str, dict[str, np.ndarray]] = {}

    def add(self, episode: dict[str, dict[str, np.ndarray]]) -> None:
        for feature, stats in episode.items():
            n = float(stats["count"][0])
            moments = {
                "n": np.array(n),
                "mean": n * stats["mean"],
                "square": n * (stats["std"] ** 2 + stats["mean"] ** 2),
                **{key: n * stats[key] for key in QUANTILES},
            }
            current = self._sums.get(feature)
            if current is None:
                self._sums[feature] = {**moments, "min": stats["min"].copy(), "max": stats["max"].copy()}
                continue
            for key, value in moments.items():
                current[key] = current[key] + value
            current["min"] = np.minimum(current["min"], stats["min"])
            current["max"] = np.maximum(current["max"], stats["max"])

    def result(self) -> dict[str, dict[str, np.ndarray]]:
        out = {}
        for feature, sums in self._sums.items():
            n = float(sums["n"])
            mean = sums["mean"] / n
            variance = np.maximum(sums["square"] / n - mean**2, 0.0)
            out[feature] = {
                "min": sums["min"], "max": sums["max"], "mean": mean, "std": np.sqrt(variance),
                "count": np.array([int(round(n))], dtype=np.int64),
                **{key: sums[key] / n for key in QUANTILES},
            }
        return out


def to_json(stats: dict[str, dict[str, np.ndarray]]) -> dict:
    return {feature: {key: np.asarray(value).tolist() for key, value in values.items()} for feature, values in stats.items()}
