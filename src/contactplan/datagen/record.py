"""An executed episode as fixed-rate training arrays.

The simulation records its state every 25 ms (the closed loop's control period split in
two); frame k of the episode is the recorded sample nearest to t_k = k / fps after the
simulation's start, for every t_k up to its end (at 10 Hz every fourth sample exactly).
Per frame:

* ``state`` (5,): [pusher x, pusher y, slider x, slider y, slider θ] measured (m, m, m,
  m, rad; θ unwrapped along the episode), as Diffusion Policy's Push-T state;
* ``pusher_command`` (2,): the pusher centre commanded to the robot at t_k;
* ``action`` (2,): the next commanded pusher centre, the command at t_{k+1} (for the
  last frame its own command): where the robot is told to be one frame later;
* ``keypoint`` (K, 2): K points evenly spaced by arc length along the slider's outline,
  from its first vertex, in W (m);
* ``goal`` (3,): the slider's goal pose;
* ``contact`` (1,): 1.0 where the pusher's surface is within ``CONTACT_GAP_M`` of the
  slider's outline (or inside it), else 0.0;
* ``img`` (H, W, 3) uint8: the top-down view (:mod:`contactplan.datagen.render`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contactplan.datagen.render import TopDownView

CONTACT_GAP_M = 0.002
"""Largest gap between the pusher's surface and the slider counted as contact (m)."""


@dataclass(frozen=True)
class EpisodeData:
    """An episode's per-frame arrays (T frames; see module docstring)."""

    timestamp: np.ndarray  # (T,) float32, s
    state: np.ndarray  # (T, 5) float32
    pusher_command: np.ndarray  # (T, 2) float32
    action: np.ndarray  # (T, 2) float32
    keypoint: np.ndarray  # (T, K, 2) float32
    goal: np.ndarray  # (T, 3) float32
    contact: np.ndarray  # (T, 1) float32
    img: np.ndarray  # (T, H, W, 3) uint8

    @property
    def length(self) -> int:
        return int(len(self.timestamp))

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


def outline_keypoints(outline_S: np.ndarray, count: int) -> np.ndarray:
    """``count`` points evenly spaced by arc length along the closed polygon ``outline_S``,
    the first at its first vertex (slider frame, m)."""
    v = np.asarray(outline_S, dtype=float)
    edges = np.roll(v, -1, axis=0) - v
    lengths = np.linalg.norm(edges, axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.arange(count) * cumulative[-1] / count
    index = np.clip(np.searchsorted(cumulative, s, side="right") - 1, 0, len(v) - 1)
    fraction = (s - cumulative[index]) / lengths[index]
    return v[index] + fraction[:, None] * edges[index]


def _to_world(points_S: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(T, K, 2) positions in W of slider-frame points for each of T poses."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x = c[:, None] * points_S[None, :, 0] - s[:, None] * points_S[None, :, 1]
    y = s[:, None] * points_S[None, :, 0] + c[:, None] * points_S[None, :, 1]
    return np.stack([x, y], axis=-1) + poses[:, None, :2]


def frame_indices(t: np.ndarray, fps: int) -> np.ndarray:
    """Indices of the samples nearest to k / fps, k = 0 … ⌊t_end · fps⌋."""
    times = np.arange(int(np.floor(t[-1] * fps + 1e-9)) + 1) / fps
    right = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    left = right - 1
    return np.where(np.abs(t[left] - times) <= np.abs(t[right] - times), left, right)


def contact_flags(slider, poses: np.ndarray, pushers: np.ndarray, radius_m: float) -> np.ndarray:
    """(T, 1) 1.0 where the pusher disc touches the slider (gap ≤ ``CONTACT_GAP_M``)."""
    flags = np.zeros((len(poses), 1), dtype=np.float32)
    for k, (pose, p_WP) in enumerate(zip(poses, pushers)):
        c, s = np.cos(pose[2]), np.sin(pose[2])
        p_SP = np.array([[c, s], [-s, c]]) @ (p_WP - pose[:2])
        flags[k, 0] = float(slider.distance(p_SP) - radius_m <= CONTACT_GAP_M)
    return flags


def record_episode(simulation, slider, goal, pusher_radius_m: float, fps: int, keypoints: int, view: TopDownView) -> EpisodeData:
    """The episode's frames at ``fps`` from a :class:`~contactplan.sim.Simulation` of
    ``slider`` pushed towards ``goal`` (see module docstring)."""
    t = np.asarray(simulation.t, dtype=float)
    index = frame_indices(t, fps)
    poses = np.asarray(simulation.slider, dtype=float)[index]
    pushers = np.asarray(simulation.pusher, dtype=float)[index]
    commands = np.asarray(simulation.pusher_command, dtype=float)[index]
    actions = np.vstack([commands[1:], commands[-1:]])
    goal = np.asarray(goal, dtype=float)
    images = np.stack([view.render(slider, pose, goal, p, pusher_radius_m) for pose, p in zip(poses, pushers)])
    count = len(index)
    return EpisodeData(
        timestamp=(np.arange(count) / fps).astype(np.float32),
        state=np.hstack([pushers, poses]).astype(np.float32),
        pusher_command=commands.astype(np.float32),
        action=actions.astype(np.float32),
        keypoint=_to_world(outline_keypoints(slider.outline, keypoints), poses).astype(np.float32),
        goal=np.repeat(goal[None, :], count, axis=0).astype(np.float32),
        contact=contact_flags(slider, poses, pushers, pusher_radius_m),
        img=images,
    )
