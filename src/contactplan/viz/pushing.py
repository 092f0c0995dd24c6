"""Figures and animations of planar-pushing plans (format ``contactplan.pushing.plan/1``).

* :func:`plot_plan` -- one PNG: the workspace with slider / pusher snapshots, paths,
  goal and contact forces, next to time series of |F|, the slider pose and the modes.
* :func:`plan_frames` -- the animation of the slider and pusher (:class:`~contactplan.viz.media.Frames`);
  :func:`animate_plan` writes it to a GIF or an MP4.
* :func:`write_media` -- the PNG, the GIF and the MP4 in a folder.

Between knots the slider pose is interpolated linearly; the pusher is interpolated
linearly in the slider frame over intervals in contact (nonzero force, the pusher
sticks) and linearly in the world frame otherwise. The same interpolation draws the
paths of the figure and the frames of the animation. matplotlib is imported by each
function with the non-interactive "Agg" backend.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from shapely.errors import ShapelyError
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from contactplan.errors import InputError, check_finite
from contactplan.pushing.problem import rotation
from contactplan.pushing.reference import FORCE_TOL_N, contact_intervals, interpolate_knots
from contactplan.viz import media
from contactplan.viz.media import Frames, check_suffix, encode

logger = logging.getLogger(__name__)

_SNAPSHOTS = 8
_MAX_ARROWS = 16
_PATH_SAMPLES = 400
_TIME_CMAP = "viridis"
_TIME_CMAP_RANGE = (0.0, 0.88)  # avoid the pale end of viridis on white
_FORCE_COLOUR = "#c0392b"
_PUSHER_PATH_COLOUR = "#e67e22"
_SLIDER_PATH_COLOUR = "0.25"
_GIF_FRAMES = (100, 150)
_GIF_DPI = 80
_MODE_FONT_PT = 7


@dataclass(frozen=True)
class _Trajectory:
    """The arrays of a plan, validated."""

    name: str
    outline: Polygon  # slider outline (union of the convex parts), slider frame
    radius: float
    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, 3) slider pose x, y, theta in W
    p: np.ndarray  # (N, 2) pusher centre in W
    f: np.ndarray  # (N, 2) force on the slider in W, held over [t_k, t_k+1]
    modes: list[str]
    goal: np.ndarray
    start: np.ndarray
    cost: float | None
    lower_bound: float | None
    gap: float | None

    @cached_property
    def contact(self) -> np.ndarray:
        """(N,) bool: interval k is in contact (nonzero force)."""
        return contact_intervals(self.f)

    @property
    def corners(self) -> np.ndarray:
        """(M, 2) vertices of the slider outline in the slider frame."""
        return np.asarray(self.outline.exterior.coords)[:-1]

    @cached_property
    def size(self) -> float:
        """Characteristic slider length: the radius of its outline about the origin."""
        return float(np.max(np.linalg.norm(self.corners, axis=1)))

    @cached_property
    def path(self) -> tuple[np.ndarray, np.ndarray]:
        """Densely sampled slider poses (M, 3) and pusher centres (M, 2)."""
        times = np.union1d(np.linspace(self.t[0], self.t[-1], _PATH_SAMPLES), self.t)
        states = [_state_at(self, time) for time in times]
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    @cached_property
    def limits(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Workspace axis limits containing every slider pose, the goal and every pusher disk."""
        poses, pushers = self.path
        points = [
            _to_world(self.corners, pose)
            for pose in (*poses[:: max(1, len(poses) // 50)], poses[-1], self.goal)
        ]
        points += [pushers + d for d in self.radius * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])]
        points = np.vstack(points)
        lo, hi = points.min(axis=0), points.max(axis=0)
        margin = 0.08 * max(hi - lo) + self.radius
        return (lo[0] - margin, hi[0] + margin), (lo[1] - margin, hi[1] + margin)

    def workspace_width(self, height: float) -> float:
        """Width (in) of a workspace axes of ``height`` (in) at equal aspect, kept readable."""
        (x0, x1), (y0, y1) = self.limits
        return float(np.clip(height * (x1 - x0) / (y1 - y0), 0.6 * height, 1.4 * height))


def _optional_float(plan: dict, key: str) -> float | None:
    """``plan[key]`` as a float, or None if absent or null."""
    value = plan.get(key)
    return None if value is None else float(value)


def _parse(plan: dict) -> _Trajectory:
    """Validate ``plan`` and return its arrays; raises :class:`InputError` if malformed."""
    try:
        slider = plan["slider"]
        knots = plan["knots"]
        radius = float(plan["pusher_radius"])
        goal = np.asarray(plan["goal"], dtype=float)
        outlines = [slider["vertices"]] if "vertices" in slider else slider["parts"]
        outline = unary_union([Polygon(np.asarray(part, dtype=float)) for part in outlines])
        t = np.array([k["t"] for k in knots], dtype=float)
        q = np.array([k["slider"] for k in knots], dtype=float).reshape(-1, 3)
        p = np.array([k["pusher"] for k in knots], dtype=float).reshape(-1, 2)
        f = np.array([k["force"] for k in knots], dtype=float).reshape(-1, 2)
        modes = [str(k["mode"]) for k in knots]
    except (KeyError, TypeError, ValueError, ShapelyError) as exc:
        raise InputError(f"Malformed pushing plan: {exc!r}.") from exc
    if len(knots) == 0:
        raise InputError("Pushing plan has no knots.")
    for name, values in (("knot times", t), ("slider poses", q), ("pusher positions", p), ("forces", f)):
        check_finite(name, values, "pushing plan")
    if np.any(np.diff(t) < 0):
        raise InputError(f"Knot times of the pushing plan decrease: {t.tolist()}.")
    if outline.geom_type != "Polygon" or outline.area <= 0:
        raise InputError(f"Slider of the pushing plan is not one polygon of positive area: {outline.wkt}.")
    cost, lower_bound = _optional_float(plan, "cost"), _optional_float(plan, "lower_bound")
    gap = _optional_float(plan, "gap")
    if gap is None and cost is not None and lower_bound:
        gap = (cost - lower_bound) / abs(lower_bound)
    return _Trajectory(
        name=str(slider.get("name", "slider")),
        outline=outline,
        radius=radius,
        t=t,
        q=q,
        p=p,
        f=f,
        modes=modes,
        goal=goal,
        start=np.asarray(plan.get("start", q[0]), dtype=float),
        cost=cost,
        lower_bound=lower_bound,
        gap=gap,
    )


def _to_world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Points (M, 2) in the slider frame -> world frame, slider at ``pose``."""
    return points @ rotation(pose[2]).T + pose[:2]


def _state_at(traj: _Trajectory, time: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Slider pose, pusher centre and interval index at ``time`` (see :mod:`contactplan.pushing.reference`)."""
    return interpolate_knots(traj.t, traj.q, traj.p, traj.contact, time)


def _contact_point(traj: _Trajectory, pose: np.ndarray, pusher: np.ndarray) -> np.ndarray:
    """The point of the slider outline nearest to the pusher centre, in W."""
    local = rotation(pose[2]).T @ (pusher - pose[:2])
    boundary = traj.outline.exterior
    nearest = boundary.interpolate(boundary.project(Point(local)))
    return _to_world(np.array([[nearest.x, nearest.y]]), pose)[0]


def _snapshot_times(traj: _Trajectory, count: int) -> np.ndarray:
    """Times at which the slider has covered equal shares of its motion.

    Motion is measured as centre distance plus ``size * |Δθ|`` so that a pure rotation
    also spreads the snapshots. A plan where the slider never moves gets evenly spaced times.
    """
    steps = np.linalg.norm(np.diff(traj.q[:, :2], axis=0), axis=1) + traj.size * np.abs(np.diff(traj.q[:, 2]))
    cumulative = np.concatenate([[0.0], np.cumsum(steps)])
    if cumulative[-1] <= 1e-9:
        return np.unique(np.linspace(traj.t[0], traj.t[-1], count))
    times = []
    for share in np.linspace(0.0, cumulative[-1], count):
        k = int(np.searchsorted(cumulative, share, side="left"))
        if k == 0:
            times.append(traj.t[0])
            continue
        frac = (share - cumulative[k - 1]) / steps[k - 1]
        times.append(traj.t[k - 1] + frac * (traj.t[k] - traj.t[k - 1]))
    return np.array(times)


def _arrow_scale(traj: _Trajectory) -> float:
    """Metres per newton so that the largest force is drawn 0.7 slider sizes long."""
    f_max = float(np.max(np.linalg.norm(traj.f, axis=1)))
    return 0.7 * traj.size / f_max if f_max > FORCE_TOL_N else 0.0


def _mode_colours(modes: list[str]) -> dict[str, tuple]:
    """Face-contact modes (``face_*``) in shades of red-orange, the others in greys."""
    import matplotlib

    def shades(names: list[str], cmap: str, lo: float, hi: float) -> dict[str, tuple]:
        values = np.linspace(lo, hi, len(names)) if len(names) > 1 else np.full(len(names), 0.5 * (lo + hi))
        return {name: matplotlib.colormaps[cmap](v) for name, v in zip(names, values, strict=True)}

    faces = sorted({m for m in modes if m.startswith("face_")})
    free = sorted(set(modes) - set(faces))
    return shades(faces, "OrRd", 0.45, 0.85) | shades(free, "Greys", 0.2, 0.45)


def _mode_spans(traj: _Trajectory) -> list[tuple[float, float, str]]:
    """Maximal time spans (start, end, mode) of positive length, consecutive modes merged."""
    spans: list[tuple[float, float, str]] = []
    for k in range(len(traj.t) - 1):
        t0, t1, mode = traj.t[k], traj.t[k + 1], traj.modes[k]
        if t1 <= t0:
            continue
        if spans and spans[-1][2] == mode and spans[-1][1] == t0:
            spans[-1] = (spans[-1][0], t1, mode)
        else:
            spans.append((t0, t1, mode))
    return spans


def _draw_mode_band(ax, traj: _Trajectory, width_pt: float) -> None:
    """Coloured time spans, one per mode, labelled where the name fits.

    Face-contact modes too narrow for a horizontal label get a vertical one.
    ``width_pt`` is the approximate width of the axes in points.
    """
    colours = _mode_colours(traj.modes)
    t0, t_end = traj.t[0], traj.t[-1]
    duration = max(t_end - t0, 1e-12)
    for start, end, mode in _mode_spans(traj):
        colour = colours[mode]
        ax.axvspan(start, end, fc=colour, ec="w", lw=0.8)
        span_pt = width_pt * (end - start) / duration
        if _MODE_FONT_PT * 0.6 * len(mode) < span_pt - 2:
            text_angle = 0
        elif mode.startswith("face_") and span_pt > 1.4 * _MODE_FONT_PT:
            text_angle = 90
        else:
            continue
        luminance = float(np.dot(colour[:3], [0.299, 0.587, 0.114]))
        ax.text(
            0.5 * (start + end),
            0.5,
            mode,
            ha="center",
            va="center",
            rotation=text_angle,
            fontsize=_MODE_FONT_PT,
            color="w" if luminance < 0.6 else "k",
            clip_on=True,
        )
    ax.set_yticks([])
    ax.set_ylabel("mode", rotation=0, ha="right", va="center")
    ax.set_xlabel("t (s)")
    ax.set_xlim(t0, t_end if t_end > t0 else t0 + 1.0)


def _draw_scene(ax, traj: _Trajectory) -> None:
    """Static workspace elements shared by the figure and the animation."""
    from matplotlib.patches import Polygon as PolygonPatch

    poses, pushers = traj.path
    for pose, style in (
        (traj.start, {"ls": "-", "lw": 1.0, "ec": "0.45"}),
        (traj.goal, {"ls": "--", "lw": 1.6, "ec": "k"}),
    ):
        ax.add_patch(PolygonPatch(_to_world(traj.corners, pose), closed=True, fill=False, zorder=4, **style))
    ax.plot(poses[:, 0], poses[:, 1], color=_SLIDER_PATH_COLOUR, lw=1.0, ls="-.", zorder=3)
    ax.plot(pushers[:, 0], pushers[:, 1], color=_PUSHER_PATH_COLOUR, lw=1.4, zorder=3)
    xlim, ylim = traj.limits
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.4, alpha=0.4)


def _legend_handles(with_force: bool) -> list:
    """Legend entries of the static workspace elements (and of the force arrows)."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color="0.45", lw=1.0, label="start"),
        Line2D([], [], color="k", lw=1.6, ls="--", label="goal"),
        Line2D([], [], color=_SLIDER_PATH_COLOUR, lw=1.0, ls="-.", label="slider centre"),
        Line2D([], [], color=_PUSHER_PATH_COLOUR, lw=1.4, label="pusher centre"),
    ]
    if with_force:
        handles.append(
            Line2D([], [], color=_FORCE_COLOUR, lw=1.6, marker=">", markersize=5, label="contact force")
        )
    return handles


def _title(traj: _Trajectory) -> str:
    """Slider name, cost, lower bound and optimality gap (%)."""

    def fmt(value: float | None) -> str:
        return "n/a" if value is None else f"{value:.4g}"

    gap = "n/a" if traj.gap is None else f"{100 * traj.gap:.2f} %"
    return f"{traj.name}: cost {fmt(traj.cost)}, lower bound {fmt(traj.lower_bound)}, gap {gap}"


def _draw_snapshots(fig, ax, traj: _Trajectory) -> None:
    """Slider and pusher snapshots coloured by time (with a colour bar) and the contact forces."""
    import matplotlib
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.patches import Circle
    from matplotlib.patches import Polygon as PolygonPatch

    t0, t_end = traj.t[0], traj.t[-1]
    norm = Normalize(t0, t_end if t_end > t0 else t0 + 1.0)
    cmap = ListedColormap(matplotlib.colormaps[_TIME_CMAP](np.linspace(*_TIME_CMAP_RANGE, 256)))
    times = _snapshot_times(traj, _SNAPSHOTS)
    for i, time in enumerate(times):
        pose, pusher, _ = _state_at(traj, time)
        colour = cmap(norm(time))
        alpha = 0.12 + 0.38 * i / max(1, len(times) - 1)
        outline = _to_world(traj.corners, pose)
        ax.add_patch(PolygonPatch(outline, closed=True, fc=(*colour[:3], alpha), ec=colour, lw=1.0, zorder=2))
        ax.add_patch(Circle(pusher, traj.radius, fc=colour, ec="k", lw=0.6, alpha=0.9, zorder=5))
    if not np.isclose(times[-1], t_end):  # the slider stopped before the pusher did
        ax.add_patch(
            Circle(traj.p[-1], traj.radius, fc=cmap(norm(t_end)), ec="k", lw=0.6, alpha=0.9, zorder=5)
        )
    fig.colorbar(ScalarMappable(norm, cmap), ax=ax, shrink=0.6, pad=0.01, label="t (s)")

    in_contact = np.flatnonzero(traj.contact)
    if len(in_contact) > _MAX_ARROWS:
        in_contact = in_contact[np.round(np.linspace(0, len(in_contact) - 1, _MAX_ARROWS)).astype(int)]
    if len(in_contact):
        bases = np.array([_contact_point(traj, traj.q[k], traj.p[k]) for k in in_contact])
        vectors = traj.f[in_contact] * _arrow_scale(traj)
        ax.quiver(
            *bases.T,
            *vectors.T,
            color=_FORCE_COLOUR,
            angles="xy",
            scale_units="xy",
            scale=1.0,
            width=0.004,
            headwidth=4,
            headlength=5,
            zorder=6,
        )
    handles = _legend_handles(bool(len(in_contact)))
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.1),
        ncol=len(handles),
        fontsize=8,
        frameon=False,
        handlelength=1.8,
        columnspacing=1.2,
    )


def _draw_time_series(ax_f, ax_xy, ax_th, traj: _Trajectory) -> None:
    """|F| (held over each interval) and the slider pose (linear between knots) against time."""
    ax_f.step(traj.t, np.linalg.norm(traj.f, axis=1), where="post", color=_FORCE_COLOUR, lw=1.4)
    ax_f.set_ylabel("|F| (N)")
    for i, (label, colour) in enumerate((("x", "tab:blue"), ("y", "tab:green"))):
        ax_xy.plot(traj.t, traj.q[:, i], "-o", ms=2.5, lw=1.3, color=colour, label=label)
        ax_xy.axhline(traj.goal[i], color=colour, lw=0.8, ls="--", alpha=0.6)
    ax_xy.set_ylabel("slider x, y (m)")
    ax_xy.legend(loc="best", fontsize=8, ncol=2)
    ax_th.plot(traj.t, np.degrees(traj.q[:, 2]), "-o", ms=2.5, lw=1.3, color="tab:purple")
    ax_th.axhline(np.degrees(traj.goal[2]), color="tab:purple", lw=0.8, ls="--", alpha=0.6)
    ax_th.set_ylabel("slider θ (deg)")
    for ax in (ax_f, ax_xy, ax_th):
        ax.grid(True, lw=0.4, alpha=0.4)
        ax.tick_params(labelbottom=False)


def plot_plan(plan: dict, path: str | Path) -> Path:
    """Draw a pushing plan as one PNG figure and return its path.

    Left: the workspace in W with ~8 slider and pusher snapshots coloured by time,
    start (solid) and goal (dashed, thick) outlines, slider and pusher centre paths and
    the contact forces. Right: |F|, slider x, y and θ against time (goal values dashed),
    and the mode band. Title: slider name, cost, lower bound and gap.

    Args:
        plan: a plan dict in the ``contactplan.pushing.plan/1`` format.
        path: the PNG to write (parent folders are created).

    Raises:
        InputError: if the plan is malformed.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traj = _parse(plan)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    left, right = traj.workspace_width(5.4) + 1.1, 5.4  # + 1.1 in for labels and colour bar
    fig = plt.figure(figsize=(left + right, 6.4), layout="constrained")
    grid = fig.add_gridspec(4, 2, width_ratios=[left, right], height_ratios=[1.0, 1.0, 1.0, 0.38])
    ax_ws = fig.add_subplot(grid[:, 0])
    ax_f = fig.add_subplot(grid[0, 1])
    ax_xy, ax_th, ax_mode = (fig.add_subplot(grid[row, 1], sharex=ax_f) for row in (1, 2, 3))
    _draw_scene(ax_ws, traj)
    _draw_snapshots(fig, ax_ws, traj)
    _draw_time_series(ax_f, ax_xy, ax_th, traj)
    _draw_mode_band(ax_mode, traj, width_pt=72 * (right - 1.0))
    fig.suptitle(_title(traj), fontsize=12)
    fig.savefig(path, dpi=150, bbox_inches="tight", pad_inches=0.08)
    plt.close(fig)
    logger.info("wrote plan figure %s", path)
    return path


def plan_frames(plan: dict, fps: int = 20, duration_s: float | None = None) -> Frames:
    """The animation of a pushing plan: slider, pusher, contact force, time and mode.

    Frames sample time evenly over [t0, tN] (repeated knot times are skipped over); by default
    the plan's own duration, clamped to 100-150 frames. The scene is drawn once; each frame
    restores it and draws only the moving artists (matplotlib blitting). Raises InputError
    if the plan is malformed or ``fps`` or ``duration_s`` is not positive.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon as PolygonPatch

    if fps <= 0 or (duration_s is not None and duration_s <= 0):
        raise InputError(f"fps and duration_s must be positive, got fps={fps}, duration_s={duration_s}.")
    traj = _parse(plan)
    t0, t_end = traj.t[0], traj.t[-1]
    n_frames = int(np.clip(round((t_end - t0) * fps), *_GIF_FRAMES)) if duration_s is None else max(2, round(duration_s * fps))
    times, arrow_scale = np.linspace(t0, t_end, n_frames), _arrow_scale(traj)

    fig, ax = plt.subplots(figsize=(traj.workspace_width(4.6) + 1.0, 5.2), dpi=_GIF_DPI, layout="constrained")
    _draw_scene(ax, traj)
    ax.set_title(_title(traj), fontsize=9)
    fig.legend(handles=_legend_handles(bool(np.any(traj.contact))), loc="outside lower center", ncol=3, fontsize=7, frameon=False)
    fig.canvas.draw()
    fig.set_layout_engine("none")  # laid out once: the moving artists must not move the axes
    slider = ax.add_patch(PolygonPatch(traj.corners, closed=True, fc="tab:blue", ec="navy", alpha=0.55, lw=1.2, zorder=3.5, animated=True))
    pusher = ax.add_patch(Circle(traj.p[0], traj.radius, fc="0.5", ec="k", lw=0.8, zorder=5, animated=True))
    arrow = ax.quiver([0.0], [0.0], [0.0], [0.0], color=_FORCE_COLOUR, angles="xy", scale_units="xy", scale=1.0,
                      width=0.008, headwidth=4, headlength=5, zorder=6, animated=True)
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9, family="monospace",
                    bbox={"fc": "w", "ec": "0.7", "alpha": 0.85}, animated=True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)  # the scene without the animated artists

    def render(i: int) -> np.ndarray:
        time = times[i]
        pose, centre, k = _state_at(traj, time)
        slider.set_xy(_to_world(traj.corners, pose))
        pusher.set_center(centre)
        touching = bool(traj.contact[k])
        pusher.set_facecolor(_PUSHER_PATH_COLOUR if touching else "0.5")
        arrow.set_visible(touching)
        if touching:
            arrow.set_offsets([_contact_point(traj, pose, centre)])
            arrow.set_UVC(*(traj.f[k] * arrow_scale))
        label.set_text(f"t = {time:5.2f} s\n{traj.modes[k]}" + (f"  |F| = {np.linalg.norm(traj.f[k]):.3f} N" if touching else ""))
        canvas.restore_region(background)
        for artist in (slider, pusher, arrow, label):
            ax.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    return Frames(n_frames, fps, render, lambda: plt.close(fig))


def animate_plan(plan: dict, path: str | Path, fps: int = 20, duration_s: float | None = None, progress: bool = False) -> Path:
    """Animate a pushing plan (:func:`plan_frames`) to a ``.gif`` or ``.mp4`` and return its path.

    Raises InputError for a malformed plan or another suffix (see :func:`contactplan.viz.media.encode`).
    """
    check_suffix(Path(path))
    return encode(plan_frames(plan, fps, duration_s), [path], progress)[0]


def write_media(plan: dict, out_dir: Path, stem: str = "plan", progress: bool = False) -> dict[str, Path]:
    """Write ``<stem>.png``, ``<stem>.gif`` and ``<stem>.mp4`` (see :func:`contactplan.viz.media.write_media`)."""
    return media.write_media(plot_plan, plan_frames, plan, out_dir, stem, progress)
