"""The iiwa 7 with a finger: shipped models, reachability by IK, and executions that reach the goal."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from contactplan.cli import main
from contactplan.models import IIWA7_SDF_URL, drake_models_path, use_shipped_models
from contactplan.sim import SimConfig, simulate_closed_loop, simulate_plan
from contactplan.sim.iiwa import IiwaConfig, control_plant
from contactplan.sim.reach import path_reach, reach_map

from handmade_plans import knot, plan_document, push_knots

CLEARANCE = SimConfig().pusher_clearance_m


def test_the_iiwa_model_is_shipped_with_its_licences_and_loads_from_the_package():
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    import contactplan

    root = drake_models_path()
    assert Path(contactplan.__file__).parent in root.parents
    for name in ("iiwa_description/LICENSE.TXT", "iiwa_description/iiwa_stack.LICENSE.txt", "DRAKE_LICENSE.TXT"):
        assert (root / name).stat().st_size > 500
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    use_shipped_models(parser)
    assert Path(parser.package_map().GetPath("drake_models")) == root
    (model,) = parser.AddModels(url=IIWA7_SDF_URL)
    plant.Finalize()
    assert plant.num_actuated_dofs(model) == 7


def test_finger_ik_reaches_the_workspace_and_reports_where_a_path_leaves_it():
    config = IiwaConfig()
    inside = np.array([[x, y] for x in (-0.3, 0.0, 0.3) for y in (-0.3, 0.0, 0.3)])
    assert reach_map(config, 0.015, CLEARANCE, inside[:, 0][::3], inside[:, 1][:3]).all()
    path = np.column_stack([np.linspace(0.0, 1.2, 49), np.zeros(49)])
    ik = path_reach(path, config, 0.015, CLEARANCE)
    assert not ik.reachable and 0.45 < path[ik.first_failure, 0] < 0.9  # the arm reaches about 0.65 m from its axis
    plant, arm = control_plant(config, 0.015)
    context = plant.CreateDefaultContext()
    for target in inside:
        good = path_reach(target[None, :], config, 0.015, CLEARANCE)
        assert good.reachable
        plant.SetPositions(context, good.q[0])
        tip = plant.CalcPointsPositions(context, arm.tip, np.zeros(3), plant.world_frame()).ravel()
        assert tip == pytest.approx([*target, CLEARANCE], abs=1e-3)
        axis = plant.CalcRelativeTransform(context, plant.world_frame(), arm.link7.body_frame()).rotation().matrix()[:, 2]
        assert axis @ [0.0, 0.0, -1.0] > math.cos(2e-3)  # the finger points down


def test_a_feasible_posture_counts_as_reached_where_snopt_stops_at_its_iteration_limit():
    # On this path (a public instance's dense reference) SNOPT stops at point 90 at its
    # iteration limit on a posture that satisfies every IK constraint; the path is reachable.
    data = json.loads((Path(__file__).parent / "data" / "iiwa_path_tee113.json").read_text())
    ik = path_reach(np.asarray(data["points_xy"]), IiwaConfig(), data["radius_m"], CLEARANCE)
    assert ik.reachable and ik.first_failure is None
    assert np.all(ik.position_error_m < 1e-3) and np.all(np.isfinite(ik.q))
    assert np.max(np.abs(np.diff(ik.q, axis=0))) <= IiwaConfig().max_joint_step_rad + 1e-9


def _short_push() -> dict:
    pushing = push_knots(contact_y=0.02, force_angle=0.0, kappa=0.3, steps=4, t0=1.0)
    return plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.22, 0.02)), *pushing])


def test_a_plan_out_of_the_arms_reach_is_reported_and_not_executed(tmp_path, capsys):
    document = copy.deepcopy(_short_push())
    for k in document["knots"]:
        k["slider"][0] += 1.3
        k["pusher"][0] += 1.3
    for key in ("start", "goal"):
        document[key][0] += 1.3
    for key in ("pusher_start", "pusher_goal"):
        document[key][0] += 1.3
    run = simulate_plan(document, SimConfig(robot="iiwa", reference=None))
    assert run.metrics["reachable"] is False and run.metrics["success"] is False
    assert run.metrics["unreachable_point"][0] > 1.0
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(document))
    assert main(["-q", "simulate", str(path), "--out", str(tmp_path), "--no-media"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["reachable"] is False and json.loads((tmp_path / "sim.json").read_text())["metrics"]["reachable"] is False


def test_the_iiwa_closed_loop_pushes_a_short_plan_to_its_goal():
    document = _short_push()
    run = simulate_closed_loop(document, SimConfig(robot="iiwa"))
    m = run.metrics
    assert m["reachable"] and m["success"], m
    assert m["final_position_error_m"] < 0.01 and m["final_angle_error_rad"] < math.radians(5)
    assert m["unintended_contacts"] == 0
    assert m["tracking_rms_m"] < 0.005
    assert run.robot == "iiwa" and len(run.t) == len(run.pusher_command)


def test_the_iiwa_replays_a_straight_push_open_loop():
    document = plan_document(push_knots(contact_y=0.0, force_angle=0.0, kappa=0.3, steps=4))
    run = simulate_plan(document, SimConfig(robot="iiwa", reference=None))
    goal = np.asarray(document["goal"])
    assert run.metrics["reachable"]
    assert np.linalg.norm(run.slider[-1, :2] - goal[:2]) < 0.005
    assert abs(run.slider[-1, 2] - goal[2]) < math.radians(1.0)
    assert run.metrics["tracking_rms_m"] < 0.005
