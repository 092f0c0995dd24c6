"""Figure and recording of an executed plan (``contactplan.sim/1``).

:func:`plot_simulation`: left, the workspace with the executed plan's slider outlines
(dashed) and the simulated ones (filled) at the same times, both slider-centre paths, the
simulated pusher path, the goal and the simulated final pose; right, distance and angle
between the simulated and the planned slider pose against time. :func:`write_recording`:
the Meshcat recording of the run as one self-contained HTML file.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from contactplan.errors import InputError
from contactplan.pushing.problem import rotation
from contactplan.pushing.reference import wrap_angle

log = logging.getLogger(__name__)

_SNAPSHOTS = 6


def _outline(plan: dict) -> np.ndarray:
    return np.asarray(plan["slider"]["vertices"], dtype=float)


def _world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    return points @ rotation(pose[2]).T + pose[:2]


def plot_simulation(plan: dict, sim: dict, path: str | Path) -> Path:
    """Draw the simulated replay ``sim`` of ``plan`` as one PNG and return its path.

    Raises:
        InputError: if either document is malformed.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as PolygonPatch

    try:
        corners = _outline(plan)
        goal = np.asarray(plan["goal"], dtype=float)
        t = np.asarray(sim["t"], dtype=float)
        q_sim = np.asarray(sim["slider"], dtype=float).reshape(-1, 3)
        q_plan = np.asarray(sim["slider_plan"], dtype=float).reshape(-1, 3)
        p_sim = np.asarray(sim["pusher"], dtype=float).reshape(-1, 2)
        metrics = sim["metrics"]
        label = str(sim.get("mode", "open_loop")).replace("_", " ")
        robot = str(sim.get("robot", "finger"))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"malformed simulation or plan: {exc!r}") from None
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    fig = plt.figure(figsize=(11.5, 5.6), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.25, 1.0])
    ax = fig.add_subplot(grid[:, 0])
    ax_d = fig.add_subplot(grid[0, 1])
    ax_a = fig.add_subplot(grid[1, 1], sharex=ax_d)
    cmap = matplotlib.colormaps["viridis"]
    for i, k in enumerate(np.linspace(0, len(t) - 1, _SNAPSHOTS).round().astype(int)):
        colour = cmap(0.88 * i / max(1, _SNAPSHOTS - 1))
        ax.add_patch(PolygonPatch(_world(corners, q_plan[k]), closed=True, fill=False, ec=colour, ls="--", lw=1.0))
        ax.add_patch(PolygonPatch(_world(corners, q_sim[k]), closed=True, fc=(*colour[:3], 0.25), ec=colour, lw=1.0))
    ax.add_patch(PolygonPatch(_world(corners, goal), closed=True, fill=False, ec="k", ls="--", lw=1.8))
    ax.add_patch(PolygonPatch(_world(corners, q_sim[-1]), closed=True, fill=False, ec="#c0392b", lw=1.6))
    ax.plot(q_plan[:, 0], q_plan[:, 1], "--", color="0.3", lw=1.0, label="slider centre, plan")
    ax.plot(q_sim[:, 0], q_sim[:, 1], "-", color="#2c3e50", lw=1.2, label="slider centre, simulated")
    ax.plot(p_sim[:, 0], p_sim[:, 1], "-", color="#e67e22", lw=1.0, alpha=0.8, label="pusher, simulated")
    ax.plot([], [], color="k", ls="--", lw=1.8, label="goal")
    ax.plot([], [], color="#c0392b", lw=1.6, label="simulated final pose")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.08)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.4, alpha=0.4)
    ax.legend(loc="best", fontsize=7)

    deviation = 1e3 * np.linalg.norm(q_sim[:, :2] - q_plan[:, :2], axis=1)
    angle = np.degrees(np.abs(wrap_angle(q_sim[:, 2] - q_plan[:, 2])))
    ax_d.plot(t, deviation, color="#2c3e50")
    ax_d.set_ylabel("‖p_sim − p_plan‖ (mm)")
    ax_a.plot(t, angle, color="#8e44ad")
    ax_a.set_ylabel("|θ_sim − θ_plan| (deg)")
    ax_a.set_xlabel("t (s)")
    for a in (ax_d, ax_a):
        a.grid(True, lw=0.4, alpha=0.4)
        for k, when in enumerate(metrics.get("replan_times_s", [])):
            a.axvline(when, color="0.4", ls=":", lw=1.0, label="new plan from the measured pose" if k == 0 else None)
    if metrics.get("replan_times_s"):
        ax_d.legend(loc="best", fontsize=7)
    replans = metrics.get("replans", 0)
    outcome = (
        f"final error {1e3 * metrics['final_position_error_m']:.1f} mm, {math.degrees(metrics['final_angle_error_rad']):.2f}°"
        if metrics.get("reachable", True)
        else "not executed: the pusher path leaves the arm's reach"
    )
    fig.suptitle(
        f"{plan['slider'].get('name', 'slider')}, {label} on the {robot} in Drake: {outcome}"
        + (f" ({replans} new plan{'s' if replans > 1 else ''} on the way)" if replans else ""),
        fontsize=12,
    )
    fig.savefig(path, dpi=130)
    plt.close(fig)
    log.info("wrote simulation figure %s", path)
    return path


def write_recording(meshcat, path: str | Path) -> Path:
    """Write the Meshcat scene and its published recording as one self-contained HTML file."""
    from contactplan import outputs

    path = outputs.write_text(path, meshcat.StaticHtml())
    log.info("wrote simulation recording %s", path)
    return path
