"""The media written next to a plan: a PNG figure, and a GIF and an MP4 of one animation.

An animation is a :class:`Frames`: ``render(i)`` draws frame ``i`` as an RGB image. Each
frame is rendered once and handed to every encoder (:func:`encode`):

* GIF by Pillow with one palette for the whole animation (median cut over every
  ``PALETTE_STRIDE``-th pixel of every frame, no dithering), instead of a palette per frame;
* MP4 (H.264, yuv420p) by the ``ffmpeg`` that the ``imageio-ffmpeg`` wheel ships
  (``IMAGEIO_FFMPEG_EXE`` overrides it), so no system ffmpeg is needed.

Every file is written under a temporary name and renamed when complete
(:func:`contactplan.outputs.atomic_path`). ``progress`` draws one tqdm line per animation.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from contactplan.errors import InputError

log = logging.getLogger(__name__)

PALETTE_STRIDE = 4
"""The GIF's palette is made of every PALETTE_STRIDE-th pixel, in both directions, of every frame."""
MP4_CRF = 23
"""x264's constant rate factor (lower: larger and sharper)."""


@dataclass(frozen=True)
class Frames:
    """An animation to encode.

    Attributes:
        count: number of frames.
        fps: frames per second.
        render: frame i as a uint8 array (H, W, 3), the same size for every i.
        close: frees what ``render`` holds (a figure); called by :func:`encode`.
    """

    count: int
    fps: int
    render: Callable[[int], np.ndarray]
    close: Callable[[], None] = lambda: None


def ffmpeg_executable() -> str:
    """The ffmpeg that writes MP4s: ``IMAGEIO_FFMPEG_EXE`` or the one of the imageio-ffmpeg wheel.

    Raises:
        RuntimeError: neither exists (imageio-ffmpeg has no binary for this platform).
    """
    import shutil

    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as exc:
        raise RuntimeError(f"writing an MP4 needs ffmpeg: {exc}; set IMAGEIO_FFMPEG_EXE or write a .gif") from None
    if shutil.which(exe) is None:
        raise RuntimeError(f"writing an MP4 needs ffmpeg; {exe!r} is not an executable (IMAGEIO_FFMPEG_EXE?)")
    return exe


def check_suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise InputError(f"Animation file must end in .gif or .mp4, got {path.name!r}.")
    return suffix


class _Gif:
    """Keeps the frames (as the GIF needs them all for its palette) and writes them at the end."""

    def __init__(self, fps: int) -> None:
        self.fps, self.frames = fps, []

    def add(self, rgb: np.ndarray) -> None:
        self.frames.append(rgb)

    def finish(self, temporary: Path) -> None:
        from PIL import Image

        pixels = np.concatenate([f[::PALETTE_STRIDE, ::PALETTE_STRIDE].reshape(-1, 3) for f in self.frames])
        palette = Image.fromarray(pixels[None, :, :]).quantize(colors=256, method=Image.Quantize.MEDIANCUT)
        first, *rest = (Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in self.frames)
        first.save(temporary, format="GIF", save_all=True, append_images=rest, duration=round(1000 / self.fps), loop=0)

    def close(self) -> None:
        self.frames = []


class _Mp4:
    def __init__(self, temporary: Path, fps: int, shape: tuple[int, ...]) -> None:
        import imageio_ffmpeg

        height, width = shape[0] + shape[0] % 2, shape[1] + shape[1] % 2  # yuv420p: even sizes
        self.size = (height, width)
        self.writer = imageio_ffmpeg.write_frames(
            str(temporary), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
            quality=None, macro_block_size=1, ffmpeg_log_level="error", output_params=["-crf", str(MP4_CRF)],
        )
        self.writer.send(None)

    def add(self, rgb: np.ndarray) -> None:
        height, width = self.size
        if rgb.shape[:2] != (height, width):
            rgb = np.pad(rgb, ((0, height - rgb.shape[0]), (0, width - rgb.shape[1]), (0, 0)), mode="edge")
        self.writer.send(np.ascontiguousarray(rgb))

    def finish(self, temporary: Path) -> None:
        self.close()

    def close(self) -> None:
        """End ffmpeg (it finishes the file); a second call does nothing."""
        self.writer.close()


def encode(frames: Frames, paths: Sequence[str | Path], progress: bool = False) -> list[Path]:
    """Write the animation ``frames`` to every path (``.gif`` or ``.mp4``), rendering each frame once.

    Raises:
        InputError: a path ends in neither .gif nor .mp4.
        RuntimeError: an MP4 was asked for and no ffmpeg exists (see :func:`ffmpeg_executable`).
    """
    from contextlib import ExitStack

    from tqdm import tqdm

    from contactplan.outputs import atomic_path

    paths = [Path(p) for p in paths]
    suffixes = [check_suffix(p) for p in paths]
    if ".mp4" in suffixes:
        ffmpeg_executable()
    try:
        first = frames.render(0)
        with ExitStack() as stack:
            for path in paths:
                path.parent.mkdir(parents=True, exist_ok=True)
            temporaries = [stack.enter_context(atomic_path(p)) for p in paths]
            encoders = [_Gif(frames.fps) if s == ".gif" else _Mp4(t, frames.fps, first.shape) for s, t in zip(suffixes, temporaries)]
            for encoder in encoders:  # unwound first: ffmpeg has ended before a temporary file is removed
                stack.callback(encoder.close)
            names = ", ".join(p.name for p in paths)
            bar = tqdm(range(frames.count), desc=f"writing {names}", unit="frame", disable=not progress, leave=True)
            with bar:
                for i in bar:
                    rgb = first if i == 0 else frames.render(i)
                    for encoder in encoders:
                        encoder.add(rgb)
            for encoder, temporary in zip(encoders, temporaries):
                encoder.finish(temporary)
    finally:
        frames.close()
    log.info("wrote %s (%d frames at %d fps)", ", ".join(str(p) for p in paths), frames.count, frames.fps)
    return paths


def write_media(
    plot: Callable[[Mapping[str, Any], Path], Path],
    animation: Callable[[Mapping[str, Any]], Frames],
    plan: Mapping[str, Any],
    out_dir: str | Path,
    stem: str = "plan",
    progress: bool = False,
) -> dict[str, Path]:
    """Write ``<stem>.png`` with ``plot``, and ``<stem>.gif`` and ``<stem>.mp4`` from one
    rendering of ``animation(plan)``; every file atomically. Without an ffmpeg (a platform the
    imageio-ffmpeg wheel has no binary for) the MP4 is skipped with a warning.

    Returns:
        {"png": ..., "gif": ..., "mp4": ...} ("mp4" missing without ffmpeg).
    """
    from contactplan.outputs import atomic_path

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    media = {"png": out_dir / f"{stem}.png", "gif": out_dir / f"{stem}.gif", "mp4": out_dir / f"{stem}.mp4"}
    try:
        ffmpeg_executable()
    except RuntimeError as exc:
        log.warning("%s: writing %s.gif only", exc, stem)
        del media["mp4"]
    with atomic_path(media["png"]) as temporary:
        plot(plan, temporary)
    encode(animation(plan), [media[kind] for kind in ("gif", "mp4") if kind in media], progress)
    return media
