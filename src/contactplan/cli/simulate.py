"""``contactplan simulate``: execute a pushing plan in Drake, on the iiwa or the finger robot.

The plan must pass the independent checker first (a plan that does not is bad input, exit 2,
naming its first violation); the output folder is checked before simulating. Writes
``DIR/sim.json`` (format ``contactplan.sim/1``), ``DIR/sim.png`` (planned and simulated
slider, deviation against time) and ``DIR/sim.html`` (a self-contained Meshcat recording of
the run). Exit code 0 when the simulation ran, whatever its outcome (an unreachable plan
included: ``reachable`` is false in the summary).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

from contactplan import logs, outputs
from contactplan.cli.output import open_output
from contactplan.errors import InputError

log = logging.getLogger("contactplan.cli")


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
        "--corrections",
        type=int,
        default=2,
        metavar="N",
        help="closed loop: if the slider ends more than 5 mm or 2.5 deg from the goal, add one or two corrective "
        "contacts (solved from the measured pose on the plan's slider; the planner is not run), up to N times "
        "(default 2; 0: none)",
    )
    p.add_argument(
        "--replan",
        type=int,
        default=0,
        metavar="N",
        help="closed loop: if the slider still ends more than 5 mm or 2.5 deg from the goal after the corrections, "
        "plan again from the measured pose and execute that plan, up to N times (default 0)",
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


def checked_pushing_plan(path: Path) -> dict:
    """The pushing plan in ``path``, which passes the checker.

    Raises:
        InputError: not a pushing plan file, or a plan with violations (the first is named).
    """
    from contactplan.cli.check import PUSHING_FORMAT, describe, load_plan, violations_of

    document = load_plan(path)
    if document["format"] != PUSHING_FORMAT:
        raise InputError(f"{str(path)!r} is a {document['format']} file; simulate executes {PUSHING_FORMAT} plans.")
    violations = violations_of(document)
    if violations:
        raise InputError(
            f"{str(path)!r} fails the checker ({len(violations)} violation(s), the first {describe(violations[0])}); "
            f"not simulating it (contactplan check lists them all)."
        )
    return document


def run(args) -> int:
    import json

    if args.replan < 0 or (args.replan and not args.closed_loop):
        raise InputError(f"--replan N needs --closed-loop and N ≥ 0; got {args.replan}.")
    if args.corrections < 0:
        raise InputError(f"--corrections N needs N ≥ 0; got {args.corrections}.")
    document = checked_pushing_plan(args.plan)
    config = _config(args)
    files = ("sim.json",) if args.no_media else ("sim.json", "sim.png", "sim.html")
    out = open_output(args.out if args.out is not None else args.plan.parent, args, files,
                      option="--out" if args.out is not None else "the plan's folder")
    from contactplan.sim import MPCConfig, simulate_closed_loop, simulate_plan

    meshcat = None
    if args.meshcat or not args.no_media:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
        if args.meshcat:
            logs.stage(log, "meshcat: %s", meshcat.web_url())
    extras = f", up to {args.corrections} corrective contact(s)" + (f", up to {args.replan} new plan(s)" if args.replan else "")
    how = f"closed loop (hybrid MPC{extras})" if args.closed_loop else "open loop"
    logs.stage(log, "simulating %s on the %s in Drake, %s", args.plan, args.robot, how)
    if args.closed_loop:
        from contactplan.sim.replan import replanner

        replan = replanner(document) if args.replan else None
        simulation = simulate_closed_loop(document, config, MPCConfig(max_corrections=args.corrections, max_replans=args.replan), replan, meshcat=meshcat)
    else:
        simulation = simulate_plan(document, config, meshcat=meshcat)
    result = simulation.to_json()
    path = outputs.write_json(out / "sim.json", result, indent=None)
    metrics = simulation.metrics
    if metrics.get("reachable", True):
        logs.stage(log, "final error %.1f mm, %.2f deg from the goal -> %s", 1e3 * metrics["final_position_error_m"],
                   math.degrees(metrics["final_angle_error_rad"]), path)
    else:
        logs.stage(log, "the plan leaves the arm's reach (nothing executed) -> %s", path)
    if not args.no_media:
        from contactplan.viz.simulation import plot_simulation, write_recording

        with outputs.atomic_path(out / "sim.png") as temporary:
            plot_simulation(simulation.reference or document, result, temporary)
        write_recording(meshcat, out / "sim.html")
        logs.stage(log, "wrote %s and %s", out / "sim.png", out / "sim.html")
    print(json.dumps({"simulation": str(path), **metrics}))
    return 0
