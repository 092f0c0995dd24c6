"""Can the arm's finger follow a pusher path? Inverse kinematics before execution, and the reach map.

:func:`path_reach` solves the finger IK (:func:`contactplan.sim.iiwa.finger_ik`) along the
path from each of a few starting postures: the nominal one turned about the first joint to
face the path's first point, and the same reached over the base (joints 2, 4, 6 negated,
joint 1 turned by π), with the first joint's ±2π alternatives inside its limits. The first
posture from which the whole path is solved continuously is the arm's start; if none is,
the path is out of reach and the first point no posture got past is reported.
:func:`reach_map` solves single points over a grid of the workspace.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from contactplan.sim.iiwa import IiwaConfig, IkPath, control_plant, finger_ik


@lru_cache(maxsize=8)
def _model(config: IiwaConfig, radius_m: float):
    return control_plant(config, radius_m)


def _seeds(plant, arm, config: IiwaConfig, point: np.ndarray) -> list[np.ndarray]:
    nominal = np.asarray(config.nominal_q_rad, dtype=float)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, nominal)
    tip = plant.CalcPointsPositions(context, arm.tip, np.zeros(3), plant.world_frame()).ravel()
    base = np.asarray(config.base_xyz_m, dtype=float)
    # The first joint's axis is vertical; turning it turns the tip's bearing about the base.
    sign = -1.0 if config.base_inverted else 1.0
    turn = sign * (math.atan2(point[1] - base[1], point[0] - base[0]) - math.atan2(tip[1] - base[1], tip[0] - base[0]))
    limit = float(plant.GetPositionUpperLimits()[0]) - config.joint_margin_rad
    seeds = []
    for flip, extra in ((1.0, 0.0), (-1.0, math.pi)):
        for wrap in (0.0, -2 * math.pi, 2 * math.pi):
            q1 = math.remainder(turn + extra, 2 * math.pi) + wrap
            if abs(q1) <= limit:
                seed = nominal.copy()
                seed[1:] *= flip
                seed[0] = q1
                seeds.append(seed)
    return seeds


def path_reach(points_xy: np.ndarray, config: IiwaConfig, radius_m: float, height_m: float) -> IkPath:
    """IK along ``points_xy`` (N × 2, W) at tip height ``height_m`` (see module docstring)."""
    plant, arm = _model(config, float(radius_m))
    points = np.atleast_2d(np.asarray(points_xy, dtype=float))
    best = None
    for seed in _seeds(plant, arm, config, points[0]):
        path = finger_ik(plant, arm, config, points, height_m, seed=seed)
        if path.reachable:
            return path
        if best is None or path.first_failure > best.first_failure:
            best = path
    return best


def reach_map(config: IiwaConfig, radius_m: float, height_m: float, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """(len(ys), len(xs)) bool: the finger tip can be put at (x, y) pointing down."""
    reachable = np.zeros((len(ys), len(xs)), dtype=bool)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            reachable[i, j] = path_reach(np.array([[x, y]]), config, radius_m, height_m).reachable
    return reachable
