"""``contactplan dataset validate``: check a dataset as its users will read it.

The format's files are opened the way their users open them (zarr 2's API for Diffusion
Policy's layout, pyarrow / pandas / PyAV for LeRobot's) and checked for: the arrays and
columns the format promises, with their dtypes and shapes; episode boundaries (strictly
increasing ends, contiguous index ranges, frame indices, timestamps k / fps); the
per-episode metadata; every image decodable, of the right size, and every video holding
one frame per row at the right times; finite values; keypoints that are the slider's
outline points at the recorded pose; success flags consistent with the dataset's
filtering; and the manifest and journal beside them.

An *error* makes the dataset unusable or wrong. A *warning* is what a killed run leaves
past its last commit (rows, files or statistics of an episode readers never reach);
the next run on the directory removes it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from contactplan.datagen.formats import EPISODE_FIELDS
from contactplan.datagen.manifest import Journal, Manifest, read_manifest
from contactplan.datagen.record import EpisodeData, outline_keypoints
from contactplan.errors import InputError

KEYPOINT_TOLERANCE_M = 1e-4
TIME_TOLERANCE_S = 1e-4


@dataclass
class ValidationReport:
    """What :func:`validate` found."""

    root: str
    dataset_format: str = ""
    episodes: int = 0
    steps: int = 0
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.errors

    def to_json(self) -> dict:
        return {"dataset": self.root, "format": self.dataset_format, "valid": self.ok, "episodes": self.episodes,
                "steps": self.steps, "errors": self.errors, "warnings": self.warnings}


def check_metadata(metadata: list[dict], manifest: Manifest, report: ValidationReport) -> None:
    """Per-episode metadata: fields, draw order, filtering."""
    generated, spec = manifest.spec is not None, manifest.reference_spec
    previous = -1
    for k, meta in enumerate(metadata):
        missing = [name for name in EPISODE_FIELDS if name not in meta]
        if missing:
            report.errors.append(f"episode {k}: metadata lacks {', '.join(missing)}")
            return
        episode_id = int(meta["episode_id"])
        if generated and episode_id <= previous:
            report.errors.append(f"episode {k}: draw {episode_id} does not follow draw {previous}")
        previous = episode_id
        if not spec.keep_failures and not bool(meta["success"]):
            report.errors.append(f"episode {k}: a failed execution in a dataset that keeps none")


def check_episode(k: int, data: EpisodeData, meta: dict, fps: int, report: ValidationReport) -> None:
    """One episode's frames against its metadata."""
    from contactplan.datagen.tasks import scaled_slider

    t = data.length
    if t < 1:
        report.errors.append(f"episode {k}: no frames")
        return
    for name, values in data.arrays().items():
        if name != "img" and not np.all(np.isfinite(values)):
            report.errors.append(f"episode {k}: {name} holds NaN or infinity")
    if np.max(np.abs(data.timestamp - np.arange(t) / fps)) > TIME_TOLERANCE_S:
        report.errors.append(f"episode {k}: timestamps are not k / {fps} s")
    if not np.all(np.isin(data.contact, (0.0, 1.0))):
        report.errors.append(f"episode {k}: contact flags other than 0 and 1")
    if np.max(np.abs(data.goal - np.asarray(meta["goal"], dtype=np.float32))) > 1e-6:
        report.errors.append(f"episode {k}: goal differs from the episode's metadata")
    try:
        slider = scaled_slider(str(meta["slider"]), float(meta["scale"]))
    except InputError as exc:
        report.errors.append(f"episode {k}: {exc}")
        return
    points = outline_keypoints(slider.outline, data.keypoint.shape[1])
    pose = data.state[:, 2:5].astype(np.float64)
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    expected = np.stack([c[:, None] * points[:, 0] - s[:, None] * points[:, 1], s[:, None] * points[:, 0] + c[:, None] * points[:, 1]], -1)
    expected += pose[:, None, :2]
    if np.max(np.abs(expected - data.keypoint)) > KEYPOINT_TOLERANCE_M:
        report.errors.append(f"episode {k}: keypoints are not the {slider.name}'s outline points at the recorded pose")


def check_images(k: int, images: np.ndarray, size: int, frames: int, report: ValidationReport) -> None:
    if images.shape != (frames, size, size, 3) or images.dtype != np.uint8:
        report.errors.append(f"episode {k}: images {images.shape} {images.dtype}, expected ({frames}, {size}, {size}, 3) uint8")
    elif frames and np.all(images == images[:1, :1, :1]):
        report.errors.append(f"episode {k}: images are blank")


def check_journal(root: Path, metadata: list[dict], report: ValidationReport) -> None:
    entries = Journal(root).entries()
    missing = [int(m["episode_id"]) for m in metadata if int(m["episode_id"]) not in entries]
    if missing:
        report.warnings.append(f"journal lacks committed draw(s) {missing[:5]} (a run was killed; the next run adds them)")


def validate(root: Path) -> ValidationReport:
    """Check the dataset at ``root`` (see module docstring).

    Raises:
        InputError: ``root`` is not a contactplan dataset (no manifest).
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root} is not a directory.")
    manifest = read_manifest(root)
    if manifest is None:
        raise InputError(f"{root} holds no contactplan dataset (no .contactplan/dataset.json).")
    report = ValidationReport(str(root), manifest.dataset_format)
    if manifest.dataset_format == "zarr":
        from contactplan.datagen.formats.zarr_check import check_zarr

        metadata = check_zarr(root, manifest, report)
    elif manifest.dataset_format == "lerobot":
        from contactplan.datagen.formats.lerobot_check import check_lerobot

        metadata = check_lerobot(root, manifest, report)
    else:
        report.errors.append(f"unknown dataset format {manifest.dataset_format!r}")
        return report
    if metadata is not None:
        check_metadata(metadata, manifest, report)
        if manifest.spec is not None:
            check_journal(root, metadata, report)
    return report
