"""``contactplan simulate``: execute a pushing plan in Drake, on the iiwa or the finger robot.

Writes ``DIR/sim.json`` (format ``contactplan.sim/1``), ``DIR/sim.png`` (planned and simulated
slider, deviation against time) and ``DIR/sim.html`` (a self-contained Meshcat recording of
the run). Exit codes: 0 when the simulation ran, whatever its outcome (an unreachable plan
included: ``reachable`` is false in the summary); 2 on bad input (a file that is not a plan,
or a plan the checker refuses, named by its first violation); 1 on an internal failure.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

from contactplan.errors import InputError

log = logging.getLogger("contactplan")


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help="execute a pushing plan in Drake on the iiwa or the finger (open loop or hybrid MPC)")
    p.add_argument("plan", type=Path)
    p.add_argument("--robot", choices=("iiwa", "finger"), default="iiwa",
                   help="the KUKA iiwa 7 with a finger (default) or a cylinder on two prismatic joints (faster)")
    p.add_argument("--closed-loop", action="store_true", help="track the plan with the hybrid MPC instead of replaying it")
    p.add_argument("--out", type=Path, default=None, help="output directory (default: the plan's folder)")
    p.add_argument("--start-offset", default=None, metavar="DX,DY,DTHETA",
                   help="misplace the simulated slider at the start by this much (m, m, rad)")
    p.add_argument("--meshcat", action="store_true", help="serve Drake's Meshcat while simulating and print its URL")
    p.add_argument("--time-step", type=float, default=None, help="plant time step in s (default 1e-3)")
    p.add_argument("--no-media", action="store_true", help="skip the PNG figure and the HTML recording")
    p.add_argument(
        "--replan",
        type=int,
        default=0,
        metavar="N",
        help="closed loop: if the slider ends more than 1 cm or 5 deg from the goal, plan again from the "
        "measured pose and execute that plan, up to N times (default 0)",
    )


def _config(args):
    from contactplan.cli.args import numbers
    from contactplan.sim import SimConfig

    options = {"robot": args.robot}
    if args.time_step is not None:
        options["time_step_s"] = args.time_step
    if args.start_offset is not None:
        options["start_offset"] = tuple(numbers(args.start_offset, 3, "--start-offset"))
    return SimConfig(**options)


def _checked_plan(path: Path):
    from contactplan.pushing.checker import check_plan
    from contactplan.pushing.plan import Plan

    plan = Plan.load(path)
    violations = check_plan(plan.document)
    if violations:
        first = violations[0]
        where = "" if first.knot is None else f" at knot {first.knot}"
        raise InputError(f"{str(path)!r} is not a valid plan ({len(violations)} violation(s)); first: {first.check}{where}: {first.message}")
    return plan


def run(args) -> int:
    from contactplan.sim import MPCConfig, simulate_closed_loop, simulate_plan

    if args.replan < 0 or (args.replan and not args.closed_loop):
        raise InputError(f"--replan N needs --closed-loop and N ≥ 0; got {args.replan}.")
    plan = _checked_plan(args.plan)
    config = _config(args)
    meshcat = None
    if args.meshcat or not args.no_media:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
        if args.meshcat:
            print(f"meshcat: {meshcat.web_url()}", file=sys.stderr, flush=True)
    try:
        if args.closed_loop:
            from contactplan.sim.replan import replanner

            replan = replanner(plan.document) if args.replan else None
            simulation = simulate_closed_loop(plan.document, config, MPCConfig(max_replans=args.replan), replan, meshcat=meshcat)
        else:
            simulation = simulate_plan(plan.document, config, meshcat=meshcat)
    except InputError:
        raise
    except Exception as exc:  # an internal failure: one line and exit code 1, not a traceback
        log.debug("simulation failed", exc_info=True)
        print(f"contactplan: simulation failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    out = args.out if args.out is not None else args.plan.parent
    out.mkdir(parents=True, exist_ok=True)
    document = simulation.to_json()
    (out / "sim.json").write_text(json.dumps(document))
    log.info("wrote %s", out / "sim.json")
    if not args.no_media:
        from contactplan.viz.simulation import plot_simulation, write_recording

        plot_simulation(simulation.reference or plan.document, document, out / "sim.png")
        write_recording(meshcat, out / "sim.html")
    print(json.dumps({"simulation": str(out / "sim.json"), **simulation.metrics}))
    return 0
