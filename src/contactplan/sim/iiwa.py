"""The KUKA LBR iiwa 7 R800 with a finger: model, kinematics and inverse kinematics.

Frames: W, the table frame of the plan (table top z = 0, the plan's workspace centred at
the origin); B, the arm's base (``iiwa_link_0``) at ``IiwaConfig.base_xyz_m`` with yaw
``base_yaw_rad``; L7, the last link; F, the finger tip: a rigid cylinder of the plan's
pusher radius and ``finger_length_m`` welded to L7's flange along its z axis, so that
p_L7F = (0, 0, flange + length). The finger points down when z_L7 = −z_W, and its lower end
is then ``SimConfig.pusher_clearance_m`` above the table when p_WF,z equals that clearance.
The rotation of the finger about its own axis is free (the cylinder is symmetric), which
leaves the 7-joint arm two redundant degrees of freedom.

:func:`finger_ik` solves p_WF = (x, y, z_F), z_L7 ∥ −z_W within joint limits kept
``joint_margin_rad`` inside the model's, near a nominal posture, along a sequence of
points (each solution seeds the next, and consecutive solutions must stay close, so a
path the arm can follow continuously is reachable and a flip to another arm branch is not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contactplan.errors import InputError

FLANGE_M = 0.045
"""Distance from L7's origin to its flange face along z_L7 (the collision box's top)."""
ARM_JOINTS = 7


@dataclass(frozen=True)
class IiwaConfig:
    """Where the arm stands and how it is controlled (SI units).

    Attributes:
        base_xyz_m: p_WB, the base's origin in the table frame (m). Default: 1.1 m above the
            workspace's centre, the arm hanging from an overhead mount (``base_inverted``):
            its finger then reaches the whole 0.6 m workspace, which no place beside the
            table gives the iiwa 7 (reach map in benchmarks/RESULTS.md).
        base_yaw_rad: rotation of B about z_W.
        base_inverted: the base's z axis points down (a ceiling mount).
        finger_length_m: length of the finger cylinder.
        nominal_q_rad: posture that IK prefers and the differential IK's null space pulls to.
        joint_margin_rad: IK keeps the joints this far inside their limits.
        max_joint_step_rad: largest joint change between consecutive IK points of a path.
        velocity_limit_fraction: the differential IK caps joint speeds at this fraction of
            the iiwa 7's limits (the pushing paper's code: 0.3).
        ik_time_step_s: period of the differential IK integration.
        kp, ki, kd: gains of the joint-level inverse-dynamics controller (1/s², 1/s³, 1/s).
        joint_centering_gain: null-space gain towards ``nominal_q_rad``.
    """

    base_xyz_m: tuple[float, float, float] = (0.0, 0.0, 1.1)
    base_yaw_rad: float = math.pi
    base_inverted: bool = True
    finger_length_m: float = 0.15
    nominal_q_rad: tuple[float, ...] = (0.0, -0.5, 0.0, -1.7, 0.0, -1.2, 0.0)
    joint_margin_rad: float = 0.05
    max_joint_step_rad: float = 0.5
    velocity_limit_fraction: float = 0.5
    ik_time_step_s: float = 1e-3
    kp: float = 400.0
    ki: float = 0.0
    kd: float = 40.0
    joint_centering_gain: float = 1.0

    def __post_init__(self) -> None:
        if len(self.base_xyz_m) != 3 or not np.all(np.isfinite(self.base_xyz_m)):
            raise InputError(f"IiwaConfig.base_xyz_m must be three finite numbers; got {self.base_xyz_m!r}.")
        if len(self.nominal_q_rad) != ARM_JOINTS:
            raise InputError(f"IiwaConfig.nominal_q_rad must have {ARM_JOINTS} entries; got {len(self.nominal_q_rad)}.")
        for name in ("finger_length_m", "ik_time_step_s", "kp", "kd", "velocity_limit_fraction", "max_joint_step_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"IiwaConfig.{name} must be positive; got {value!r}.")

    def base_pose(self):
        """X_WB."""
        from pydrake.math import RigidTransform, RotationMatrix

        rotation = RotationMatrix.MakeZRotation(self.base_yaw_rad)
        if self.base_inverted:
            rotation = rotation.multiply(RotationMatrix.MakeXRotation(np.pi))
        return RigidTransform(rotation, list(self.base_xyz_m))

    @property
    def tip_offset_m(self) -> float:
        """p_L7F along z_L7: flange plus finger length."""
        return FLANGE_M + self.finger_length_m


@dataclass
class Arm:
    """Handles of an arm added to a plant."""

    model: object
    link7: object
    tip: object
    finger: object


def add_arm(plant, config: IiwaConfig, radius_m: float, finger_properties=None) -> Arm:
    """Add the iiwa 7 (shipped SDF), welded at X_WB, and its finger to ``plant`` (not finalized).

    ``finger_properties``: ProximityProperties of the finger's collision cylinder (None: no
    collision geometry, e.g. for a controller's model)."""
    from pydrake.geometry import Cylinder
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.tree import SpatialInertia

    from contactplan.models import IIWA7_SDF_URL, use_shipped_models

    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    use_shipped_models(parser)
    (model,) = parser.AddModels(url=IIWA7_SDF_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("iiwa_link_0", model), config.base_pose())
    link7 = plant.GetBodyByName("iiwa_link_7", model)
    finger = plant.AddRigidBody(
        "finger", model, SpatialInertia.SolidCylinderWithMass(0.05, radius_m, config.finger_length_m, [0.0, 0.0, 1.0])
    )
    centre = RigidTransform([0.0, 0.0, FLANGE_M + 0.5 * config.finger_length_m])
    plant.WeldFrames(link7.body_frame(), finger.body_frame(), centre)
    shape = Cylinder(radius_m, config.finger_length_m)
    if plant.geometry_source_is_registered():
        plant.RegisterVisualGeometry(finger, RigidTransform(), shape, "finger_visual", np.array([0.85, 0.45, 0.1, 1.0]))
        if finger_properties is not None:
            plant.RegisterCollisionGeometry(finger, RigidTransform(), shape, "finger", finger_properties)
    from pydrake.multibody.tree import FixedOffsetFrame

    tip = plant.AddFrame(FixedOffsetFrame("finger_tip", finger.body_frame(), RigidTransform([0.0, 0.0, 0.5 * config.finger_length_m])))
    return Arm(model, link7, tip, finger)


def control_plant(config: IiwaConfig, radius_m: float):
    """A continuous MultibodyPlant of the arm and finger alone (the controller's model), finalized, and its Arm."""
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    arm = add_arm(plant, config, radius_m)
    plant.Finalize()
    return plant, arm


def joint_limits(plant, config: IiwaConfig) -> tuple[np.ndarray, np.ndarray]:
    """The model's joint position limits shrunk by ``joint_margin_rad``."""
    return plant.GetPositionLowerLimits() + config.joint_margin_rad, plant.GetPositionUpperLimits() - config.joint_margin_rad


@dataclass(frozen=True)
class IkPath:
    """The result of :func:`finger_ik` along a path.

    Attributes:
        reachable: every point was solved within tolerance and continuity.
        q: (N, 7) joint positions (rows after the first failure are NaN).
        first_failure: index of the first point not reached, or None.
        position_error_m: (N,) distance of the IK tip from its target.
    """

    reachable: bool
    q: np.ndarray
    first_failure: int | None
    position_error_m: np.ndarray


def finger_ik(plant, arm: Arm, config: IiwaConfig, points_xy: np.ndarray, height_m: float, seed=None, tolerance_m: float = 1e-3) -> IkPath:
    """Joint positions that put the finger tip at each of ``points_xy`` (N × 2, W) at height
    ``height_m``, pointing down, in order (see module docstring). ``plant``: a finalized plant
    holding ``arm`` (e.g. :func:`control_plant`)."""
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve

    points = np.atleast_2d(np.asarray(points_xy, dtype=float))
    lower, upper = joint_limits(plant, config)
    nominal = np.asarray(config.nominal_q_rad, dtype=float)
    previous = nominal if seed is None else np.asarray(seed, dtype=float)
    qs = np.full((len(points), ARM_JOINTS), np.nan)
    errors = np.full(len(points), np.inf)
    context = plant.CreateDefaultContext()
    for k, point in enumerate(points):
        ik = InverseKinematics(plant, with_joint_limits=False)
        q = ik.q()
        prog = ik.get_mutable_prog()
        prog.AddBoundingBoxConstraint(lower, upper, q)
        target = np.array([point[0], point[1], height_m])
        ik.AddPositionConstraint(arm.tip, np.zeros(3), plant.world_frame(), target - 1e-4, target + 1e-4)
        ik.AddAngleBetweenVectorsConstraint(arm.link7.body_frame(), [0.0, 0.0, 1.0], plant.world_frame(), [0.0, 0.0, -1.0], 0.0, 1e-3)
        if k > 0:
            prog.AddBoundingBoxConstraint(previous - config.max_joint_step_rad, previous + config.max_joint_step_rad, q)
        prog.AddQuadraticErrorCost(np.eye(ARM_JOINTS), nominal, q)
        prog.AddQuadraticErrorCost(10.0 * np.eye(ARM_JOINTS), previous, q)
        prog.SetInitialGuess(q, previous)
        result = Solve(prog)
        solution = result.GetSolution(q)
        plant.SetPositions(context, arm.model, solution)
        reached = plant.CalcPointsPositions(context, arm.tip, np.zeros(3), plant.world_frame()).ravel()
        errors[k] = float(np.linalg.norm(reached - target))
        # A posture that satisfies every constraint is reached, whether or not SNOPT also
        # proved the cost (closeness to the nominal and previous postures) optimal: near a
        # vertical finger it can stop at its iteration limit on a feasible point.
        feasible = result.is_success() or not result.GetInfeasibleConstraints(prog, 1e-6)
        if not feasible or errors[k] > tolerance_m:
            return IkPath(False, qs, k, errors)
        qs[k] = solution
        previous = solution
    return IkPath(True, qs, None, errors)
