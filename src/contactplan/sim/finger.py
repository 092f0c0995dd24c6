"""The fast robot: a vertical cylinder of the plan's pusher radius on two prismatic joints.

The joints (x, then y, both in W) are driven by Drake's implicit PD actuators towards the
desired pusher state [x, y, ẋ, ẏ] (gains ``SimConfig.pusher_stiffness_n_per_m`` and
``pusher_damping_ns_per_m``), so the pusher follows its command within a millimetre and
nothing stands between the plan and the slider but the contact.
"""

from __future__ import annotations

import numpy as np


class FingerRobot:
    """See module docstring; the interface every robot of :func:`~contactplan.sim.scene.build_scene` has."""

    name = "finger"

    def __init__(self, config) -> None:
        self.config = config
        self.joints = None
        self.bodies: tuple = ()
        self.finger_body = None
        self.start_q = None

    def add(self, plant, document: dict, finger_properties) -> None:
        """Register the carriage, the pusher and its joints and actuators in ``plant``."""
        from pydrake.geometry import Cylinder
        from pydrake.math import RigidTransform
        from pydrake.multibody.tree import PdControllerGains, PrismaticJoint, SpatialInertia

        c = self.config
        radius, height = float(document["pusher_radius"]), c.slider_height_m
        carriage = plant.AddRigidBody("pusher_carriage", SpatialInertia.SolidSphereWithMass(c.pusher_mass_kg, 0.01))
        pusher = plant.AddRigidBody("pusher", SpatialInertia.SolidCylinderWithMass(c.pusher_mass_kg, radius, height, [0.0, 0.0, 1.0]))
        joint_x = plant.AddJoint(PrismaticJoint("pusher_x", plant.world_frame(), carriage.body_frame(), [1.0, 0.0, 0.0]))
        joint_y = plant.AddJoint(PrismaticJoint("pusher_y", carriage.body_frame(), pusher.body_frame(), [0.0, 1.0, 0.0]))
        pose = RigidTransform([0.0, 0.0, 0.5 * height + c.pusher_clearance_m])
        plant.RegisterCollisionGeometry(pusher, pose, Cylinder(radius, height), "pusher", finger_properties)
        plant.RegisterVisualGeometry(pusher, pose, Cylinder(radius, height), "pusher_visual", np.array([0.85, 0.45, 0.1, 1.0]))
        gains = PdControllerGains(p=c.pusher_stiffness_n_per_m, d=c.pusher_damping_ns_per_m)
        for joint in (joint_x, joint_y):
            plant.AddJointActuator(joint.name(), joint).set_controller_gains(gains)
        self.joints, self.bodies, self.finger_body = (joint_x, joint_y), (carriage, pusher), pusher

    def connect(self, builder, plant, desired_state_port) -> None:
        builder.Connect(desired_state_port, plant.get_desired_state_input_port(self.finger_body.model_instance()))

    def place(self, diagram, root_context, plant, p_WP: np.ndarray) -> None:
        """Put the pusher at ``p_WP``."""
        plant_context = plant.GetMyMutableContextFromRoot(root_context)
        for joint, value in zip(self.joints, p_WP):
            joint.set_translation(plant_context, float(value))

    def pusher_position(self, plant, plant_context) -> np.ndarray:
        return np.array([joint.get_translation(plant_context) for joint in self.joints])

    def finger_bodies(self) -> set:
        """Indices of the bodies that may push the slider."""
        return {self.finger_body.index()}

    def arm_bodies(self) -> set:
        """Indices of the robot's other bodies (which should never touch anything)."""
        return set()

    def saturated(self, diagram, root_context, plant) -> bool:
        """Whether the command is beyond what the robot can do now (never, for this robot)."""
        return False
