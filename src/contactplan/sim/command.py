"""The pusher command: where the controller wants the pusher centre, as a Drake system.

:class:`PusherCommand` outputs the desired pusher state [x, y, ẋ, ẏ] (m, m/s, in W) at every
plant step. Open loop it samples a trajectory of the plan's pusher motion; closed loop its
input holds a ramp (x₀, y₀, ẋ, ẏ, t₀) set by the controller every control period, and the
output moves from (x₀, y₀) at that velocity from time t₀ on (a first-order hold of the
controller's commands, as a robot's interpolator would make it).
:class:`FingerPose` turns it into the finger tip's desired pose X_WF: at the commanded
point, at the fixed height, pointing down.
"""

from __future__ import annotations

import numpy as np

RAMP_SIZE = 5


def _leaf():
    from pydrake.systems.framework import LeafSystem

    return LeafSystem


class PusherCommand(_leaf()):
    """Desired pusher state [x, y, ẋ, ẏ] from a trajectory (open loop) or a ramp input."""

    def __init__(self, trajectory=None) -> None:
        super().__init__()
        self.trajectory = trajectory
        self.velocity = None if trajectory is None else trajectory.derivative(1)
        self.ramp = None if trajectory is not None else self.DeclareVectorInputPort("ramp", RAMP_SIZE)
        self.DeclareVectorOutputPort("desired_state", 4, self._calc)

    def _calc(self, context, output) -> None:
        t = context.get_time()
        if self.trajectory is not None:
            output.SetFromVector(np.concatenate([self.trajectory.value(t).ravel(), self.velocity.value(t).ravel()]))
            return
        x0, y0, vx, vy, t0 = self.ramp.Eval(context)
        dt = max(0.0, t - t0)
        output.SetFromVector(np.array([x0 + vx * dt, y0 + vy * dt, vx, vy]))


class FingerPose(_leaf()):
    """X_WF desired: the tip at (x, y, ``height_m``) of the pusher command, finger pointing down
    (z_F = −z_W). Its rotation about its own axis is the one the finger has (from the joint
    positions ``q`` of the differential IK, through ``plant``), so that the pose error holds no
    spin about the axis, which the differential IK does not track: an error there would also
    turn, through the logarithm of the rotation error, into tilt requests that slow the tip."""

    def __init__(self, height_m: float, plant=None, tip_frame=None) -> None:
        from pydrake.common.value import AbstractValue
        from pydrake.math import RigidTransform

        super().__init__()
        self.height_m = height_m
        self.plant, self.tip = plant, tip_frame
        self.context = None if plant is None else plant.CreateDefaultContext()
        self.state = self.DeclareVectorInputPort("desired_state", 4)
        self.q = None if plant is None else self.DeclareVectorInputPort("q", plant.num_positions())
        self.DeclareAbstractOutputPort("X_WF", lambda: AbstractValue.Make(RigidTransform()), self._calc)

    def _rotation(self, context):
        from pydrake.math import RotationMatrix

        yaw = 0.0
        if self.q is not None:
            self.plant.SetPositions(self.context, self.q.Eval(context))
            x_axis = self.plant.CalcRelativeTransform(self.context, self.plant.world_frame(), self.tip).rotation().matrix()[:, 0]
            yaw = float(np.arctan2(x_axis[1], x_axis[0]))
        return RotationMatrix.MakeZRotation(yaw).multiply(RotationMatrix.MakeXRotation(np.pi))

    def _calc(self, context, output) -> None:
        from pydrake.math import RigidTransform

        x, y = self.state.Eval(context)[:2]
        output.set_value(RigidTransform(self._rotation(context), [x, y, self.height_m]))
