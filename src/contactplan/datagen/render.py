"""Top-down RGB images of the pushing scene, drawn without a GPU or a display.

Our own rasterizer on Pillow's ``ImageDraw`` (no OpenGL, no X server, no Drake camera):
the table is the background, the goal pose is the slider's outline in green, the slider
is filled (each convex part, so the T is drawn exactly), the pusher is a red disc. The
image covers a square of side ``extent_m`` centred at the world origin, x to the right
and y up; it is drawn at ``supersample`` times the size and box-filtered down, which
antialiases the edges. The same inputs give the same bytes on every machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TABLE_RGB = (236, 236, 232)
GOAL_RGB = (40, 170, 80)
SLIDER_RGB = (110, 130, 165)
PUSHER_RGB = (215, 60, 50)


@dataclass(frozen=True)
class TopDownView:
    """A square top-down camera.

    Attributes:
        size_px: side of the image (pixels).
        extent_m: side of the square of table it shows, centred at the origin (m).
        supersample: drawing resolution factor before the box filter.
    """

    size_px: int = 96
    extent_m: float = 0.7
    supersample: int = 4

    def pixels(self, points_W: np.ndarray) -> list[tuple[float, float]]:
        """World points (m) → coordinates on the supersampled canvas (x right, y down)."""
        scale = self.size_px * self.supersample / self.extent_m
        half = 0.5 * self.extent_m
        p = np.asarray(points_W, dtype=float).reshape(-1, 2)
        return [(float((x + half) * scale), float((half - y) * scale)) for x, y in p]

    def render(self, slider, pose: np.ndarray, goal: np.ndarray, p_WP: np.ndarray, pusher_radius_m: float) -> np.ndarray:
        """(size_px, size_px, 3) uint8 image of ``slider`` (a
        :class:`~contactplan.pushing.geometry.Slider`) at ``pose``, its outline at ``goal``
        and the pusher at ``p_WP``."""
        from PIL import Image, ImageDraw

        side = self.size_px * self.supersample
        image = Image.new("RGB", (side, side), TABLE_RGB)
        draw = ImageDraw.Draw(image)
        line = max(1, self.supersample)
        draw.polygon(self.pixels(_place(slider.outline, goal)), outline=GOAL_RGB, width=line)
        for part in slider.parts:
            draw.polygon(self.pixels(_place(part, pose)), fill=SLIDER_RGB)
        (cx, cy), = self.pixels(np.asarray(p_WP, dtype=float)[:2])
        r = pusher_radius_m * side / self.extent_m
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=PUSHER_RGB)
        if self.supersample > 1:
            image = image.reduce(self.supersample)
        return np.asarray(image, dtype=np.uint8)


def _place(part_S: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Points of the slider frame in W for the pose (x, y, θ)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.asarray(part_S, dtype=float) @ np.array([[c, s], [-s, c]]) + np.asarray(pose[:2], dtype=float)
