"""The ``contactplan`` command line: ``push``, ``implicit``, ``check`` and ``simulate``.

Exit codes: 0 success, 1 planning failed (solver failure, infeasible problem, a plan
that fails the checker), 2 bad input (a one-line message naming the problem).
"""

from __future__ import annotations

import argparse
import json
import logging
import re
import sys
from pathlib import Path

from contactplan.errors import ContactPlanError, InputError

log = logging.getLogger("contactplan")

_VALUE_OPTIONS = ("--start", "--goal", "--pusher-start", "--pusher-goal")


def _numbers(text: str, size: int, name: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{name} must be {size} comma-separated numbers; got {text!r}.") from None
    if len(values) != size:
        raise InputError(f"{name} must be {size} comma-separated numbers; got {text!r}.")
    return values


def _join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--start -0.1,0,1`` work: argparse would read the value as an option."""
    out, k = [], 0
    while k < len(argv):
        if argv[k] in _VALUE_OPTIONS and k + 1 < len(argv) and re.match(r"^-[\d.]", argv[k + 1]):
            out.append(f"{argv[k]}={argv[k + 1]}")
            k += 2
        else:
            out.append(argv[k])
            k += 1
    return out


def _add_push(sub) -> None:
    from contactplan.pushing.config import LOCALIZABLE

    p = sub.add_parser("push", help="plan a planar push (GCS over contact modes)")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--slider", help="shipped slider: box, sugar_box, triangle, convex_4, convex_5, tee")
    what.add_argument("--vertices", type=Path, help='slider file {"vertices": [...]} or {"parts": [...]}')
    what.add_argument("--instances", type=Path, help="batch: an instance file (see shared/instances)")
    p.add_argument("--start", help="slider start pose X,Y,THETA (m, m, rad)")
    p.add_argument("--goal", default="0,0,0", help="slider goal pose X,Y,THETA (default 0,0,0)")
    p.add_argument("--pusher-start", default="-0.3,0", help="pusher start X,Y (default -0.3,0)")
    p.add_argument("--pusher-goal", default=None, help="pusher goal X,Y (default: the pusher start)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--solver", default="clarabel", choices=["clarabel", "scs", "csdp", "mosek"])
    p.add_argument("--paths", type=int, default=None, help="candidate paths to round (default 5)")
    p.add_argument("--layout", choices=["tree", "layered", "exits", "regions"], default=None, help="graph layout (default tree)")
    p.add_argument(
        "--max-contacts", type=int, default=None, help="face contacts a plan may make (default: 3, or 2 for sliders with many faces)"
    )
    p.add_argument(
        "--improve", type=int, default=None, metavar="N",
        help="rounds of looking for a cheaper plan while its gap exceeds 35 %% (default 1; 0: keep the first plan)",
    )
    p.add_argument(
        "--path-bound", type=int, default=None, metavar="N",
        help="certify with the restriction of every path when the graph has at most N paths (tighter; box trees: 130–270 paths, 9–15 s; default off)",
    )
    p.add_argument(
        "--refine-gap", type=float, default=None, metavar="G",
        help="above this gap after rounding (default 0.1), tighten the bound where it is least "
        "(per contact sequence, heading sectors) and round one path of every part below the plan's cost; "
        "a negative G: never",
    )
    p.add_argument("--dense", action="store_true", help="dense (one block per mode) instead of band-sparse SDP")
    p.add_argument(
        "--no-pose-moments", action="store_true",
        help="link consecutive modes by the mean slider pose only, not its second moments (looser, faster)",
    )
    p.add_argument(
        "--localize", nargs="+", choices=LOCALIZABLE + ("none",), default=None, metavar="VARIABLE",
        help="tighten the face modes' SDP with the localizing matrices of these bounded variables "
        "(contact_point, normal_force; tighter bounds, 3-7x the solve time of a localized graph; 'none': never; "
        "default: the contact point where the tree is relaxed in branches)",
    )
    p.add_argument(
        "--localize-all", action="store_true",
        help="localize every branch up front instead of only those holding the least bound (the same bound, slower)",
    )
    p.add_argument(
        "--branch-depth", type=int, default=None, metavar="N",
        help="relax the tree as one graph per sequence of its first N contacts (default 2; 0: the whole tree at once, slower and looser)",
    )
    p.add_argument("--no-media", action="store_true", help="skip the PNG figure and the animation")
    p.add_argument("--workers", type=int, default=1, help="batch: parallel worker processes")


def _push_config(args):
    from contactplan.pushing.config import PushingConfig
    from contactplan.relax.relaxation import RelaxationOptions
    from contactplan.relax.solvers import SolverChoice

    kwargs = {"solver": SolverChoice(args.solver)}
    if args.paths is not None:
        kwargs["num_paths"] = args.paths
    if args.layout is not None:
        kwargs["graph_layout"] = args.layout
    if args.max_contacts is not None:
        kwargs["max_contacts"] = args.max_contacts
    if args.improve is not None:
        kwargs["improvement_rounds"] = args.improve
    if args.refine_gap is not None:
        kwargs["refine_gap"] = None if args.refine_gap < 0 else args.refine_gap
    if args.path_bound is not None:
        kwargs["path_bound_max_paths"] = args.path_bound
    if args.dense:
        kwargs["relaxation"] = RelaxationOptions(sparsity="dense")
    if args.no_pose_moments:
        kwargs["pose_moments"] = False
    if args.localize:
        kwargs["localize"] = () if args.localize == ["none"] else tuple(args.localize)
    if args.branch_depth is not None:
        kwargs["branch_depth"] = args.branch_depth
    if args.localize_all:
        kwargs["localize_lazily"] = False
    return PushingConfig(**kwargs)


def _run_push(args) -> int:
    config = _push_config(args)
    if args.instances is not None:
        from contactplan.pushing.batch import run_batch

        entries = run_batch(args.instances, args.out, config, args.workers, not args.no_media)
        solved = sum(e["success"] for e in entries)
        log.info("%d of %d instances planned; summary in %s", solved, len(entries), args.out / "summary.json")
        return 0 if solved == len(entries) else 1

    from contactplan.pushing.geometry import load_slider_file, standard_slider
    from contactplan.pushing.isolation import plan_in_child
    from contactplan.pushing.problem import PushingProblem

    if args.start is None:
        raise InputError("--start X,Y,THETA is required unless --instances is given.")
    slider = standard_slider(args.slider) if args.slider else load_slider_file(args.vertices)
    pusher_start = _numbers(args.pusher_start, 2, "--pusher-start")
    problem = PushingProblem(
        slider,
        _numbers(args.start, 3, "--start"),
        _numbers(args.goal, 3, "--goal"),
        pusher_start,
        _numbers(args.pusher_goal, 2, "--pusher-goal") if args.pusher_goal else pusher_start,
        config,
    )
    plan = plan_in_child(problem)
    path = plan.save(args.out / "plan.json")
    log.info("wrote %s", path)
    if not args.no_media:
        from contactplan.viz.pushing import write_media

        for kind, media in write_media(plan.document, args.out).items():
            log.info("wrote %s (%s)", media, kind)
    print(
        json.dumps(
            {"plan": str(path), "lower_bound": plan.lower_bound, "cost": plan.cost, "gap": plan.gap,
             "modes": [m for m in plan.modes if m.startswith("face")], "times": plan.stats["times"]}
        )
    )
    return 0


def _add_check(sub) -> None:
    p = sub.add_parser("check", help="independently check a plan file; non-zero exit on a violation")
    p.add_argument("plan", type=Path)


def _run_check(args) -> int:
    try:
        fmt = json.loads(args.plan.read_text()).get("format", "")
    except (OSError, json.JSONDecodeError, AttributeError) as exc:
        raise InputError(f"cannot read plan file {str(args.plan)!r}: {exc}") from None
    if fmt == "contactplan.implicit.plan/1":
        from contactplan.implicit.checker import check_plan_file
    else:
        from contactplan.pushing.checker import check_plan_file
    violations = check_plan_file(args.plan)
    for v in violations:
        where = getattr(v, "knot", getattr(v, "step", None))
        print(f"VIOLATION [{v.check}] at {where}: {v.message}")
    print(f"{args.plan}: {'OK' if not violations else f'{len(violations)} violation(s)'}")
    return 0 if not violations else 1


def _add_simulate(sub) -> None:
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


def _run_simulate(args) -> int:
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="contactplan", description="Global planning through contact with convex optimization."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument("-q", "--quiet", action="store_true", help="warnings only")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_push(sub)
    _add_check(sub)
    _add_simulate(sub)
    try:
        from contactplan.implicit.cli import add_parser as add_implicit
    except ImportError:
        add_implicit = None
    if add_implicit is not None:
        add_implicit(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("drake").setLevel(logging.WARNING)
    try:
        if args.command == "push":
            return _run_push(args)
        if args.command == "check":
            return _run_check(args)
        if args.command == "simulate":
            return _run_simulate(args)
        from contactplan.implicit.cli import run as run_implicit

        return run_implicit(args)
    except InputError as exc:
        print(f"contactplan: error: {exc}", file=sys.stderr)
        return 2
    except ContactPlanError as exc:
        print(f"contactplan: planning failed: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
