"""The set of media files written next to a plan: a PNG figure and an animation."""

from __future__ import annotations

import logging
import shutil
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


def write_media(
    plot: Callable[[Mapping[str, Any], Path], Path],
    animate: Callable[[Mapping[str, Any], Path], Path],
    plan: Mapping[str, Any],
    out_dir: str | Path,
    stem: str = "plan",
) -> dict[str, Path]:
    """Write ``<stem>.png`` with ``plot``, ``<stem>.gif`` and, if ffmpeg is installed, ``<stem>.mp4``.

    Returns:
        {"png": ..., "gif": ..., "mp4": ...} (no "mp4" without ffmpeg).
    """
    out_dir = Path(out_dir)
    media = {"png": plot(plan, out_dir / f"{stem}.png"), "gif": animate(plan, out_dir / f"{stem}.gif")}
    if shutil.which("ffmpeg"):
        media["mp4"] = animate(plan, out_dir / f"{stem}.mp4")
    else:
        log.info("ffmpeg not found: skipping %s.mp4", stem)
    return media
