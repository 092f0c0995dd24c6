"""Drake replay of pushing plans: the simulated slider against the quasi-static model.

Hand-built plans follow the plan format's model exactly (sticking contact, ellipsoidal
limit surface with τ_max of a uniform pressure), so a dynamic simulation of the same
push is an independent check of that model, and of the scene's friction and support.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from contactplan.cli import main
from contactplan.errors import InputError
from contactplan.pushing.geometry import standard_slider
from contactplan.pushing.planner import PushingPlanner
from contactplan.pushing.problem import PushingProblem
from contactplan.sim import SimConfig, simulate_plan
from contactplan.sim.scene import geometry_friction, planar_second_moments, rectangle, support_points

from handmade_plans import plan_document, push_knots


def _final_error(document: dict, simulation) -> tuple[float, float]:
    goal = np.asarray(document["goal"])
    end = simulation.slider[-1]
    return float(np.linalg.norm(end[:2] - goal[:2])), float(end[2] - goal[2])


def test_geometry_friction_gives_the_plan_coefficients_under_drakes_rule():
    from pydrake.multibody.plant import CalcContactFrictionFromSurfaceProperties, CoulombFriction

    mu = geometry_friction(0.5, 0.1)
    surface = {name: CoulombFriction(value, value) for name, value in mu.items()}
    table = CalcContactFrictionFromSurfaceProperties(surface["slider"], surface["table"])
    pusher = CalcContactFrictionFromSurfaceProperties(surface["slider"], surface["pusher"])
    assert table.dynamic_friction() == pytest.approx(0.5)
    assert pusher.dynamic_friction() == pytest.approx(0.1)
    with pytest.raises(InputError, match="friction coefficient table"):
        geometry_friction(0.0, 0.1)


def test_second_moments_and_rectangles():
    w, h = 0.2, 0.1
    area, i_x, i_y = planar_second_moments(np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]]))
    assert area == pytest.approx(w * h)
    assert i_x == pytest.approx(w * h**3 / 12) and i_y == pytest.approx(h * w**3 / 12)
    centre, size, angle = rectangle(np.array([[0.0, 0.0], [0.1, 0.1], [0.0, 0.2], [-0.1, 0.1]]))
    assert centre == pytest.approx([0.0, 0.1]) and size == pytest.approx((math.sqrt(0.02),) * 2)
    assert angle == pytest.approx(math.pi / 4)
    assert rectangle(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.2, 1.0]])) is None
    triangle = np.array([[-0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    points = support_points([triangle], 0.02)
    assert len(points) > 10 and np.all(points[:, 1] >= points[:, 0] - 1e-12)


def test_centred_push_translates_the_box_straight():
    document = plan_document(push_knots(contact_y=0.0, force_angle=0.0, kappa=0.3, steps=10))
    simulation = simulate_plan(document)
    distance, angle = _final_error(document, simulation)
    assert document["goal"][0] > 0.2  # the plan pushes the box 0.23 m along +x
    assert distance < 2e-3 and abs(angle) < math.radians(0.5)
    assert simulation.metrics["max_pusher_tracking_error_m"] < 2e-3
    assert simulation.metrics["max_tilt_rad"] < 0.01


@pytest.mark.parametrize("contact_y, force_angle", [(0.05, 0.0), (-0.07, 0.08)])
def test_off_centre_push_turns_the_box_as_the_limit_surface_predicts(contact_y, force_angle):
    document = plan_document(push_knots(contact_y=contact_y, force_angle=force_angle, kappa=0.3, steps=10))
    turn = document["goal"][2]
    assert abs(turn) > math.radians(90)
    simulation = simulate_plan(document)
    distance, angle = _final_error(document, simulation)
    assert np.sign(simulation.slider[-1, 2]) == np.sign(turn)
    assert abs(angle) < 0.08 * abs(turn)
    assert distance < 0.02


def test_planned_push_ends_near_the_goal_open_loop(tmp_path, capsys):
    problem = PushingProblem(standard_slider("box"), [-0.12, 0.04, 0.4], [0.0, 0.0, 0.0])
    plan = PushingPlanner().plan(problem)
    path = plan.save(tmp_path / "plan.json")
    assert main(["-q", "simulate", str(path), "--out", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    sim = json.loads((tmp_path / "sim.json").read_text())
    assert (tmp_path / "sim.png").stat().st_size > 10_000
    assert sim["format"] == "contactplan.pushing.sim/1" and len(sim["t"]) == len(sim["slider"])
    assert summary["final_position_error_m"] < 0.03
    assert summary["final_angle_error_rad"] < math.radians(8)
    assert summary["max_tilt_rad"] < 0.01


def test_bad_simulation_input_is_rejected(tmp_path, capsys):
    with pytest.raises(InputError, match="time_step_s must be positive"):
        SimConfig(time_step_s=0.0)
    with pytest.raises(InputError, match="sample_period_s"):
        SimConfig(time_step_s=0.01, sample_period_s=0.001)
    document = plan_document(push_knots(contact_y=0.0, force_angle=0.0, kappa=0.1, steps=2))
    document["knots"][1]["slider"][0] = math.nan
    with pytest.raises(InputError, match="slider poses"):
        simulate_plan(document)
    del document["knots"]
    with pytest.raises(InputError, match="malformed pushing plan"):
        simulate_plan(document)
    missing = tmp_path / "missing.json"
    assert main(["simulate", str(missing)]) == 2
    assert "cannot read plan file" in capsys.readouterr().err
