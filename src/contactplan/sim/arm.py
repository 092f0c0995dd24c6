"""The iiwa under joint-level control, following the pusher command with its finger.

The chain, every ``IiwaConfig.ik_time_step_s`` (1 kHz), from the desired pusher state of
:class:`~contactplan.sim.command.PusherCommand`:

1. :class:`~contactplan.sim.command.FingerPose`: X_WF desired, the finger tip at the
   commanded (x, y), at the height that keeps the finger's lower end ``pusher_clearance_m``
   above the table, pointing down, turned about its axis as the finger is;
2. Drake's ``DifferentialInverseKinematicsIntegrator``: joint velocities whose tip twist best
   matches the pose error (rotation about the finger's own axis left free), within the joint
   position limits (kept ``joint_margin_rad`` inside the model's) and velocity limits
   (``velocity_limit_fraction`` of the iiwa 7's), with a null-space pull towards the
   starting posture, integrated into joint positions q_d;
3. ``StateInterpolatorWithDiscreteDerivative``: the desired joint state (q_d, q̇_d);
4. ``InverseDynamicsController`` on a model of the arm and finger alone: joint torques
   τ = M(q)(k_p (q_d − q) + k_d (q̇_d − q̇) + k_i ∫(q_d − q)) + C(q, q̇)q̇ − τ_g(q), which the
   plant's actuators apply (the real iiwa's joint impedance mode with gravity compensation
   plays the same role).

A sample counts as saturated when the differential IK's joint positions sit at a joint limit
(within 1 mrad) or its tip misses the commanded point by more than ``SATURATION_M``.
"""

from __future__ import annotations

import numpy as np

from contactplan.sim.iiwa import ARM_JOINTS, add_arm, control_plant, finger_ik, joint_limits

SATURATION_M = 0.002
"""A differential-IK tip farther than this from the commanded point counts as saturated (m)."""


class IiwaRobot:
    """The arm (see module docstring); the interface of every robot of :func:`~contactplan.sim.scene.build_scene`."""

    name = "iiwa"

    def __init__(self, config, start_q=None) -> None:
        self.config = config
        self.iiwa = config.iiwa
        self.start_q = None if start_q is None else np.asarray(start_q, dtype=float)
        self.arm = None
        self.radius_m = None

    @property
    def tip_height_m(self) -> float:
        return self.config.pusher_clearance_m

    def add(self, plant, document: dict, finger_properties) -> None:
        from pydrake.geometry import Box
        from pydrake.math import RigidTransform

        self.radius_m = float(document["pusher_radius"])
        self.arm = add_arm(plant, self.iiwa, self.radius_m, finger_properties)
        base = self.iiwa.base_pose()
        mount = base.multiply(RigidTransform([0.0, 0.0, -0.03]))
        plant.RegisterVisualGeometry(plant.world_body(), mount, Box(0.4, 0.4, 0.06), "mount_visual", np.array([0.5, 0.5, 0.55, 1.0]))

    def connect(self, builder, plant, desired_state_port) -> None:
        from pydrake.multibody.inverse_kinematics import (
            DifferentialInverseKinematicsIntegrator,
            DifferentialInverseKinematicsParameters,
        )
        from pydrake.systems.controllers import InverseDynamicsController
        from pydrake.systems.primitives import StateInterpolatorWithDiscreteDerivative

        from contactplan.sim.command import FingerPose

        c = self.iiwa
        self.control_plant, self.control_arm = control_plant(c, self.radius_m)
        params = DifferentialInverseKinematicsParameters(ARM_JOINTS, ARM_JOINTS)
        params.set_time_step(c.ik_time_step_s)
        params.set_joint_position_limits(joint_limits(self.control_plant, c))
        speed = c.velocity_limit_fraction * self.control_plant.GetVelocityUpperLimits()
        params.set_joint_velocity_limits((-speed, speed))
        params.set_end_effector_velocity_flag(np.array([True, True, False, True, True, True]))
        nominal = np.asarray(c.nominal_q_rad if self.start_q is None else self.start_q, dtype=float)
        params.set_nominal_joint_position(nominal)
        params.set_joint_centering_gain(c.joint_centering_gain * np.eye(ARM_JOINTS))
        world = self.control_plant.world_frame()
        self.pose = builder.AddSystem(FingerPose(self.tip_height_m, self.control_plant, self.control_arm.tip))
        self.ik = builder.AddSystem(DifferentialInverseKinematicsIntegrator(self.control_plant, world, self.control_arm.tip, c.ik_time_step_s, params))
        self.interpolator = builder.AddSystem(StateInterpolatorWithDiscreteDerivative(ARM_JOINTS, c.ik_time_step_s, suppress_initial_transient=True))
        gains = [np.full(ARM_JOINTS, g) for g in (c.kp, c.ki, c.kd)]
        self.controller = builder.AddSystem(InverseDynamicsController(self.control_plant, *gains, False))
        builder.Connect(desired_state_port, self.pose.GetInputPort("desired_state"))
        builder.Connect(self.pose.get_output_port(), self.ik.GetInputPort("X_AE_desired"))
        builder.Connect(self.ik.get_output_port(), self.interpolator.get_input_port())
        builder.Connect(self.ik.get_output_port(), self.pose.GetInputPort("q"))
        builder.Connect(self.interpolator.get_output_port(), self.controller.get_input_port_desired_state())
        builder.Connect(plant.get_state_output_port(self.arm.model), self.controller.get_input_port_estimated_state())
        builder.Connect(self.controller.get_output_port_control(), plant.get_actuation_input_port(self.arm.model))
        self._arm_bodies = set(plant.GetBodyIndices(self.arm.model)) - self.finger_bodies()
        self.lower, self.upper = self.control_plant.GetPositionLowerLimits(), self.control_plant.GetPositionUpperLimits()
        self.control_context = self.control_plant.CreateDefaultContext()

    def initial_q(self, p_WP: np.ndarray) -> np.ndarray:
        """The starting posture: ``start_q``, or the IK solution at ``p_WP``."""
        if self.start_q is not None:
            return self.start_q
        path = finger_ik(self.control_plant, self.control_arm, self.iiwa, [p_WP], self.tip_height_m)
        return path.q[0] if path.reachable else np.asarray(self.iiwa.nominal_q_rad, dtype=float)

    def place(self, diagram, root_context, plant, p_WP: np.ndarray) -> None:
        """Put the arm in its starting posture with the finger at ``p_WP``, its controllers at rest there."""
        q0 = self.initial_q(p_WP)
        plant.SetPositions(plant.GetMyMutableContextFromRoot(root_context), self.arm.model, q0)
        self.ik.SetPositions(self.ik.GetMyMutableContextFromRoot(root_context), q0)
        self.interpolator.set_initial_position(self.interpolator.GetMyMutableContextFromRoot(root_context), q0)

    def pusher_position(self, plant, plant_context) -> np.ndarray:
        return plant.CalcPointsPositions(plant_context, self.arm.tip, np.zeros(3), plant.world_frame()).ravel()[:2]

    def finger_bodies(self) -> set:
        return {self.arm.finger.index()}

    def arm_bodies(self) -> set:
        return self._arm_bodies

    def saturated(self, diagram, root_context, plant) -> bool:
        """Whether the differential IK is at a joint limit or its tip misses the command (see module docstring)."""
        q = self.ik.get_output_port().Eval(self.ik.GetMyContextFromRoot(root_context))
        if np.any(q <= self.lower + 1e-3) or np.any(q >= self.upper - 1e-3):
            return True
        target = self.pose.get_output_port().Eval(self.pose.GetMyContextFromRoot(root_context)).translation()
        self.control_plant.SetPositions(self.control_context, q)
        tip = self.control_plant.CalcPointsPositions(self.control_context, self.control_arm.tip, np.zeros(3), self.control_plant.world_frame()).ravel()
        return bool(np.linalg.norm(tip - target) > SATURATION_M)
