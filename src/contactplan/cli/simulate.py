"""``contactplan simulate``: execute a pushing plan in a Drake simulation."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from contactplan.errors import InputError

log = logging.getLogger("contactplan")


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


def run(args) -> int:
    from contactplan.pushing.plan import Plan
    from contactplan.sim import SimConfig, simulate_closed_loop, simulate_plan

    plan = Plan.load(args.plan)
    config = SimConfig() if args.time_step is None else SimConfig(time_step_s=args.time_step)
    if args.replan < 0 or (args.replan and not args.closed_loop):
        raise InputError(f"--replan N needs --closed-loop and N ≥ 0; got {args.replan}.")
    if args.closed_loop:
        from contactplan.sim import MPCConfig
        from contactplan.sim.replan import replanner

        replan = replanner(plan.document) if args.replan else None
        simulation = simulate_closed_loop(plan.document, config, MPCConfig(max_replans=args.replan), replan)
    else:
        simulation = simulate_plan(plan.document, config)
    out = args.out if args.out is not None else args.plan.parent
    out.mkdir(parents=True, exist_ok=True)
    stem = "sim_closed_loop" if args.closed_loop else "sim"
    document = simulation.to_json()
    (out / f"{stem}.json").write_text(json.dumps(document))
    log.info("wrote %s", out / f"{stem}.json")
    if not args.no_media:
        from contactplan.viz.simulation import plot_simulation

        plot_simulation(plan.document, document, out / f"{stem}.png")
    print(json.dumps({"simulation": str(out / f"{stem}.json"), **simulation.metrics}))
    return 0
