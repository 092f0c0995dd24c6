"""Drake simulation of pushing plans.

:func:`simulate_plan` replays a plan open loop in a MultibodyPlant (compliant
hydroelastic slider on a rigid table, PD-driven pusher) and reports how far the
slider ends from the goal and from the plan along the way.
"""

from contactplan.sim.open_loop import Simulation, simulate_plan
from contactplan.sim.scene import SimConfig

__all__ = ["SimConfig", "Simulation", "simulate_plan"]
