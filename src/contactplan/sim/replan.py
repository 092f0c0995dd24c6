"""Planning again from the measured state: the closed loop's second try at the goal.

The hybrid MPC tracks one contact at a time about the plan; errors it cannot absorb
(a slider turned too far on one face leaves the next contact out of reach) remain when the
plan ends. :func:`replanner` turns a plan document back into a planning problem, so that
the closed loop can ask the GCS planner for a new plan from where the slider and the
pusher actually are, to the same goal (``simulate_closed_loop(..., replan=...)``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from contactplan.errors import InputError
from contactplan.pushing.config import PhysicsConfig, PushingConfig
from contactplan.pushing.geometry import Slider
from contactplan.isolation import plan_in_child
from contactplan.pushing.problem import PushingProblem


def replanner(document: dict, config: PushingConfig | None = None) -> Callable[[np.ndarray, np.ndarray], dict]:
    """``plan(pose, pusher)``: the plan document of a push from slider pose ``pose`` (x, y, θ)
    and pusher centre ``pusher`` to the goal of ``document``, with its slider, physics and
    integration rule and the planner settings ``config`` (default :class:`PushingConfig`).

    The pusher start is clipped into the workspace (a pusher parked on its edge can sit a
    few millimetres outside). ``plan`` raises :class:`contactplan.errors.ContactPlanError`
    when no plan is found (or the measured state is not a valid start, e.g. the pusher
    overlaps the slider or the slider left the workspace). The planner runs in a child
    process (:func:`contactplan.isolation.plan_in_child`): a crashing conic solver
    ends the replan, not the simulation.

    Raises:
        InputError: ``document`` is not a pushing plan.
    """
    try:
        geometry = document["slider"]
        slider = Slider.union(str(geometry.get("name", "slider")), geometry["parts"], recenter=False)
        physics = PhysicsConfig(
            mass_kg=float(document["mass"]),
            friction_table=float(document["friction"]["table"]),
            friction_pusher=float(document["friction"]["pusher"]),
            pusher_radius_m=float(document["pusher_radius"]),
        )
        goal = np.asarray(document["goal"], dtype=float)
        pusher_goal = np.asarray(document["pusher_goal"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"malformed pushing plan: {exc!r}") from None
    settings = config or PushingConfig()
    settings = replace(settings, physics=physics, model=replace(settings.model, integration=document.get("integration", "euler")))

    half = 0.5 * settings.model.workspace_m

    def plan(pose: np.ndarray, pusher: np.ndarray) -> dict:
        # A pusher parked at the workspace's edge overshoots it by the PD controller's error.
        start = np.clip(np.asarray(pusher, dtype=float), -half, half)
        problem = PushingProblem(slider, np.asarray(pose, dtype=float), goal, start, pusher_goal, settings)
        return plan_in_child(problem).document

    return plan
