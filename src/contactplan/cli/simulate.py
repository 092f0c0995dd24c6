"""``contactplan simulate``: execute a pushing plan in a Drake simulation.

The plan must pass the independent checker first (a plan that does not is bad input,
exit 2, naming its first violation); the output folder is checked before simulating.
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
    p = sub.add_parser("simulate", help="execute a pushing plan in a Drake simulation (open loop or hybrid MPC)")
    p.add_argument("plan", type=Path)
    p.add_argument("--closed-loop", action="store_true", help="track the plan with the hybrid MPC instead of replaying it")
    p.add_argument("--out", type=Path, default=None, help="output directory (default: the plan's folder)")
    p.add_argument("--time-step", type=float, default=None, help="plant time step in s (default 1e-3)")
    p.add_argument("--no-media", action="store_true", help="skip the PNG figure")
    p.add_argument(
        "--replan",
        type=int,
        default=0,
        metavar="N",
        help="closed loop: if the slider ends more than 1 cm or 5 deg from the goal, plan again from the "
        "measured pose and execute that plan, up to N times (default 0)",
    )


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
    document = checked_pushing_plan(args.plan)
    from contactplan.sim import SimConfig, simulate_closed_loop, simulate_plan

    config = SimConfig() if args.time_step is None else SimConfig(time_step_s=args.time_step)
    stem = "sim_closed_loop" if args.closed_loop else "sim"
    out = open_output(args.out if args.out is not None else args.plan.parent, args, (f"{stem}.json", f"{stem}.png"),
                      option="--out" if args.out is not None else "the plan's folder")
    how = f"closed loop (hybrid MPC{f', up to {args.replan} new plan(s)' if args.replan else ''})" if args.closed_loop else "open loop"
    logs.stage(log, "simulating %s in Drake, %s", args.plan, how)
    if args.closed_loop:
        from contactplan.sim import MPCConfig
        from contactplan.sim.replan import replanner

        replan = replanner(document) if args.replan else None
        simulation = simulate_closed_loop(document, config, MPCConfig(max_replans=args.replan), replan)
    else:
        simulation = simulate_plan(document, config)
    result = simulation.to_json()
    path = outputs.write_json(out / f"{stem}.json", result, indent=None)
    metrics = simulation.metrics
    logs.stage(log, "final error %.1f mm, %.2f deg from the goal -> %s", 1e3 * metrics["final_position_error_m"],
               math.degrees(metrics["final_angle_error_rad"]), path)
    if not args.no_media:
        from contactplan.viz.simulation import plot_simulation

        with outputs.atomic_path(out / f"{stem}.png") as temporary:
            plot_simulation(document, result, temporary)
        logs.stage(log, "wrote %s", out / f"{stem}.png")
    print(json.dumps({"simulation": str(path), **metrics}))
    return 0
