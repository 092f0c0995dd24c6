"""Figures and animations of mode-free plans (format ``contactplan.implicit.plan/1``).

* :func:`plot_forces_and_modes` -- one PNG: snapshots of the scene, the normal and
  friction force of every contact over time, and the contact-mode schedule (for every
  contact, non-contact / sticking / sliding left / sliding right at each knot).
* :func:`plan_frames` -- the animation of boxes, fingers and forces; :func:`animate_plan`
  writes it to a GIF or an MP4.
* :func:`write_media` -- the PNG, the GIF and the MP4.

Everything is read from the plan dictionary. Between knots, poses and finger positions
are interpolated linearly (frames only; the plan is defined at the knots). matplotlib is
imported inside each function with the non-interactive "Agg" backend.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from contactplan.viz import media
from contactplan.viz.media import Frames, check_suffix, encode

log = logging.getLogger(__name__)

MODE_COLOURS = {
    "non-contact": "#d9d9d9",
    "sticking": "#2c7fb8",
    "sliding left": "#f03b20",
    "sliding right": "#feb24c",
}
_FORCE_COLOUR = "#c0392b"
_FRAMES_PER_KNOT = 4


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _box_outline(body: Mapping[str, Any], pose: Mapping[str, float]) -> np.ndarray:
    hw, hh = 0.5 * body["width"], 0.5 * body["height"]
    corners = np.array([[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh], [-hw, -hh]])
    c, s = math.cos(pose["theta"]), math.sin(pose["theta"])
    return corners @ np.array([[c, s], [-s, c]]) + np.array([pose["x"], pose["y"]])


def _link_base(plan: Mapping[str, Any], finger: str) -> tuple[float, float] | None:
    """The joint position of a link finger (``"type": "link"``), ``None`` for a point finger."""
    spec = next((f for f in plan["task"]["fingers"] if f["name"] == finger), {})
    return tuple(spec["base"]) if spec.get("type") == "link" else None


def _force_vectors(plan: Mapping[str, Any], step: Mapping[str, Any]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(contact point, force on the box in W) of every contact at one knot (the plan lists
    a knot's contacts in the order of the task's contacts)."""
    normals = {"left": (-1.0, 0.0), "right": (1.0, 0.0), "bottom": (0.0, -1.0), "top": (0.0, 1.0)}
    out = []
    for contact, data in zip(plan["task"]["contacts"], step["contacts"].values()):
        if contact["type"] == "finger":
            theta = step["bodies"][contact["body"]]["theta"]
            nx, ny = normals[contact["face"]]
            c, s = math.cos(theta), math.sin(theta)
            normal = np.array([-(c * nx - s * ny), -(s * nx + c * ny)])
            tangent = np.array([c * ny + s * nx, s * ny - c * nx])
        else:
            normal, tangent = np.array([0.0, 1.0]), np.array([1.0, 0.0])
        out.append((np.array(data["point"]), normal * data["lambda_n"] + tangent * data["lambda_t"]))
    return out


def _limits(plan: Mapping[str, Any]) -> tuple[tuple[float, float], tuple[float, float]]:
    points = []
    bodies = {b["name"]: b for b in plan["task"]["bodies"]}
    for step in plan["steps"]:
        for name, pose in step["bodies"].items():
            points.extend(_box_outline(bodies[name], pose))
        points.extend(np.array(p) for p in step["fingers"].values())
    points.extend(np.array(f["base"]) for f in plan["task"]["fingers"] if f.get("type") == "link")
    pts = np.array(points)
    margin = 0.1 * max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1]), 0.1)
    return ((pts[:, 0].min() - margin, pts[:, 0].max() + margin), (-margin, pts[:, 1].max() + margin))


def _draw_table(ax, xlim) -> None:
    ax.fill_between(xlim, [-1.0, -1.0], [0.0, 0.0], color="0.85", zorder=0)
    ax.axhline(0.0, color="0.3", lw=1.0)


def _title(plan: Mapping[str, Any]) -> str:
    gap = plan.get("gap")
    gap_text = f"{100 * gap:.2f} %" if isinstance(gap, (int, float)) else "n/a"
    return (f"{plan['task']['name']} ({plan['relaxation']['variant']}, {plan['relaxation']['sparsity']}): "
            f"lower bound {plan['lower_bound']:.4g}, cost {plan['cost']:.4g}, gap {gap_text}")


def plot_forces_and_modes(plan: Mapping[str, Any], path: str | Path) -> Path:
    """Write a PNG with scene snapshots, contact forces over time and the mode schedule."""
    plt = _pyplot()
    path = Path(path)
    steps = plan["steps"]
    times = np.array([s["t"] for s in steps])
    names = list(steps[0]["contacts"])
    bodies = {b["name"]: b for b in plan["task"]["bodies"]}
    fig = plt.figure(figsize=(11, 8.5), constrained_layout=True)
    grid = fig.add_gridspec(3, 1, height_ratios=[1.4, 1.0, 0.25 + 0.22 * len(names)])
    ax_scene, ax_force, ax_modes = (fig.add_subplot(grid[i]) for i in range(3))

    xlim, ylim = _limits(plan)
    _draw_table(ax_scene, xlim)
    cmap = plt.get_cmap("viridis")
    for k, step in enumerate(steps):
        colour = cmap(0.85 * k / max(len(steps) - 1, 1))
        for name, pose in step["bodies"].items():
            outline = _box_outline(bodies[name], pose)
            ax_scene.plot(outline[:, 0], outline[:, 1], color=colour, lw=1.0, alpha=0.9)
    for finger in steps[0]["fingers"]:
        track = np.array([s["fingers"][finger] for s in steps])
        ax_scene.plot(track[:, 0], track[:, 1], "o-", ms=3, lw=1.0, label=finger)
        base = _link_base(plan, finger)
        if base is not None:
            for tip in track:
                ax_scene.plot([base[0], tip[0]], [base[1], tip[1]], "-", color="0.6", lw=0.6)
    ax_scene.set_xlim(*xlim)
    ax_scene.set_ylim(*ylim)
    ax_scene.set_aspect("equal")
    ax_scene.set_xlabel("x [m]")
    ax_scene.set_ylabel("y [m]")
    ax_scene.legend(loc="upper right", fontsize=8)
    ax_scene.set_title(_title(plan), fontsize=10)

    for i, name in enumerate(names):
        colour = plt.get_cmap("tab10")(i % 10)
        ax_force.plot(times, [s["contacts"][name]["lambda_n"] for s in steps], "-", color=colour, label=f"{name} λn")
        ax_force.plot(times, [s["contacts"][name]["lambda_t"] for s in steps], "--", color=colour, label=f"{name} λt")
    ax_force.axhline(0.0, color="0.5", lw=0.5)
    ax_force.set_xlabel("t [s]")
    ax_force.set_ylabel("force [N]")
    ax_force.legend(fontsize=7, ncol=2, loc="upper left", bbox_to_anchor=(1.0, 1.0))

    dt = times[1] - times[0] if len(times) > 1 else 1.0
    for row, name in enumerate(names):
        for step in steps:
            mode = step["contacts"][name]["mode"]
            ax_modes.add_patch(plt.Rectangle((step["t"] - 0.5 * dt, row - 0.4), dt, 0.8, color=MODE_COLOURS[mode]))
    ax_modes.set_xlim(times[0] - 0.5 * dt, times[-1] + 0.5 * dt)
    ax_modes.set_ylim(-0.6, len(names) - 0.4)
    ax_modes.set_yticks(range(len(names)), names, fontsize=8)
    ax_modes.invert_yaxis()
    ax_modes.set_xlabel("t [s]")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in MODE_COLOURS.values()]
    ax_modes.legend(handles, list(MODE_COLOURS), fontsize=7, ncol=4, loc="upper left", bbox_to_anchor=(0.0, -0.35))
    ax_modes.set_title("contact modes", fontsize=9)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _interpolate(a: Mapping[str, Any], b: Mapping[str, Any], alpha: float) -> dict[str, Any]:
    bodies = {}
    for name, pa in a["bodies"].items():
        pb = b["bodies"][name]
        turn = math.remainder(pb["theta"] - pa["theta"], 2 * math.pi)
        bodies[name] = {"x": pa["x"] + alpha * (pb["x"] - pa["x"]), "y": pa["y"] + alpha * (pb["y"] - pa["y"]),
                        "theta": pa["theta"] + alpha * turn}
    fingers = {name: list((1 - alpha) * np.array(p) + alpha * np.array(b["fingers"][name]))
               for name, p in a["fingers"].items()}
    return {"bodies": bodies, "fingers": fingers}


def plan_frames(plan: Mapping[str, Any], fps: int = 12) -> Frames:
    """The animation of a plan: boxes, fingers and, at the knots, the contact forces.

    ``_FRAMES_PER_KNOT`` frames per step, poses interpolated linearly. The table is drawn
    once; each frame restores it and draws only the moving artists (matplotlib blitting).
    """
    plt = _pyplot()
    from matplotlib.patches import Polygon

    steps = plan["steps"]
    bodies = {b["name"]: b for b in plan["task"]["bodies"]}
    weight = max(b["mass"] for b in bodies.values()) * plan["task"]["gravity"]
    xlim, ylim = _limits(plan)
    arrow_scale = 0.25 * max(b["height"] for b in bodies.values()) / weight
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=80)
    _draw_table(ax, xlim)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    boxes = {name: ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, fc="#9ecae1", ec="#08519c", lw=1.5, animated=True))
             for name in steps[0]["bodies"]}
    bases = {name: base for name in steps[0]["fingers"] if (base := _link_base(plan, name)) is not None}
    for base in bases.values():
        ax.plot(base[0], base[1], "s", color="#006d2c", ms=6)
    links = {name: ax.plot([], [], "-", color="#31a354", lw=3, solid_capstyle="round", animated=True)[0] for name in bases}
    fingers = {name: ax.plot([], [], "o", color="#31a354", ms=7, animated=True)[0] for name in steps[0]["fingers"]}
    count = len(_force_vectors(plan, steps[0]))
    arrows = ax.quiver(np.zeros(count), np.zeros(count), np.zeros(count), np.zeros(count), color=_FORCE_COLOUR,
                       angles="xy", scale_units="xy", scale=1.0, units="xy", width=0.003, minlength=0, animated=True)
    title = ax.set_title(" ", fontsize=10, animated=True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    order = [(k, f) for k in range(len(steps)) for f in range(1 if k == len(steps) - 1 else _FRAMES_PER_KNOT)]

    def render(i: int) -> np.ndarray:
        k, frame = order[i]
        alpha = frame / _FRAMES_PER_KNOT
        state = steps[k] if k == len(steps) - 1 else _interpolate(steps[k], steps[k + 1], alpha)
        for name, pose in state["bodies"].items():
            boxes[name].set_xy(_box_outline(bodies[name], pose)[:-1])
        for name, p in state["fingers"].items():
            fingers[name].set_data([p[0]], [p[1]])
            if name in links:
                links[name].set_data([bases[name][0], p[0]], [bases[name][1], p[1]])
        vectors = [(point, force) if frame == 0 and np.linalg.norm(force) > 1e-6 * weight else (point, 0 * force)
                   for point, force in _force_vectors(plan, steps[k])]
        arrows.set_offsets([point for point, _ in vectors])
        arrows.set_UVC(*np.array([force * arrow_scale for _, force in vectors]).T)
        title.set_text(f"{plan['task']['name']}   t = {steps[k]['t'] + alpha * plan['task']['time_step']:.2f} s")
        fig.canvas.restore_region(background)
        for artist in (*boxes.values(), *links.values(), *fingers.values(), arrows, title):
            ax.draw_artist(artist)
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()

    return Frames(len(order), fps, render, lambda: plt.close(fig))


def animate_plan(plan: Mapping[str, Any], path: str | Path, fps: int = 12, progress: bool = False) -> Path:
    """Animate a plan (:func:`plan_frames`) to ``path`` (``.gif`` or ``.mp4``).

    Raises:
        InputError: another suffix.
        RuntimeError: an ``.mp4`` was asked for but no ffmpeg exists.
    """
    check_suffix(Path(path))
    return encode(plan_frames(plan, fps), [path], progress)[0]


def write_media(plan: Mapping[str, Any], out_dir: str | Path, stem: str = "plan", progress: bool = False) -> dict[str, Path]:
    """Write ``<stem>.png``, ``<stem>.gif`` and ``<stem>.mp4`` (see :func:`contactplan.viz.media.write_media`)."""
    return media.write_media(plot_forces_and_modes, plan_frames, plan, out_dir, stem, progress)
