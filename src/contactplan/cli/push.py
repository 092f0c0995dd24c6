"""``contactplan push``: plan a planar push, or a batch of them."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from contactplan import logs, outputs
from contactplan.cli.args import numbers
from contactplan.cli.output import media_written, open_output, percent
from contactplan.errors import InputError

log = logging.getLogger("contactplan.cli")


def add_parser(sub) -> None:
    p = sub.add_parser("push", help="plan a planar push (GCS over contact modes)")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--slider", help="shipped slider: box, sugar_box, triangle, convex_4, convex_5, tee")
    what.add_argument("--vertices", type=Path, help='slider file {"vertices": [...]} or {"parts": [...]}')
    what.add_argument("--instances", type=Path, help="batch: an instance file (e.g. benchmarks/instances/pushing_public.json)")
    p.add_argument("--start", help="slider start pose X,Y,THETA (m, m, rad)")
    p.add_argument("--goal", default="0,0,0", help="slider goal pose X,Y,THETA (default 0,0,0)")
    p.add_argument("--pusher-start", default="-0.3,0", help="pusher start X,Y (default -0.3,0)")
    p.add_argument("--pusher-goal", default=None, help="pusher goal X,Y (default: the pusher start)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--solver", default="clarabel", choices=["clarabel", "scs", "csdp", "mosek"])
    p.add_argument("--paths", type=int, default=None, help="candidate paths to round (default 5)")
    p.add_argument(
        "--max-contacts", type=int, default=None, help="face contacts a plan may make (default: 3, or 2 for sliders with many faces)"
    )
    p.add_argument(
        "--route-slack", type=int, default=None, metavar="N",
        help="pusher routes at most N regions longer than the shortest (default 1; 0: far fewer region vertices on sliders with many faces)",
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
        "--localize", choices=("lazily", "all", "none"), default=None,
        help="tighten the face modes' SDP with the localizing matrices of the contact point: 'lazily' (default) "
        "in the branches holding the least bound, 'all' in every branch up front (the same bound, slower), 'none'",
    )
    p.add_argument(
        "--branch-depth", type=int, default=None, metavar="N",
        help="relax the tree as one graph per sequence of its first N contacts (default 2; 0: the whole tree at once, slower and looser)",
    )
    limits = p.add_argument_group("size limits", "the graph is counted before it is built; above a limit the problem is refused (exit 2)")
    limits.add_argument("--max-psd-blocks", type=int, default=None, metavar="N", help="PSD blocks the relaxation solves (default 10000)")
    limits.add_argument("--max-memory-gb", type=float, default=None, metavar="G", help="predicted peak memory (default 4)")
    limits.add_argument("--max-time-s", type=float, default=None, metavar="S", help="predicted build + relax time (default: none)")
    limits.add_argument("--no-size-limits", action="store_true", help="build whatever the options ask for")
    p.add_argument("--no-media", action="store_true", help="skip the PNG figure and the animation")
    p.add_argument("--workers", type=int, default=1, help="batch: instances planned at the same time")
    p.add_argument("--sliders", default=None, metavar="NAMES", help="batch: only the instances of these sliders (comma-separated)")
    p.add_argument("--limit", type=int, default=None, metavar="N", help="batch: at most N instances per slider")


def _given(**values) -> dict:
    return {name: value for name, value in values.items() if value is not None}


def push_config(args):
    from dataclasses import replace

    from contactplan.pushing.config import PushingConfig
    from contactplan.relax.relaxation import RelaxationOptions
    from contactplan.relax.solvers import SolverChoice

    config = PushingConfig(solver=SolverChoice(args.solver))
    limits = _given(max_psd_blocks=args.max_psd_blocks, max_memory_gb=args.max_memory_gb, max_time_s=args.max_time_s)
    if args.no_size_limits:
        limits = dict.fromkeys(("max_psd_blocks", "max_edges", "max_memory_gb", "max_time_s"))
    stages = {
        "model": _given(max_contacts=args.max_contacts, route_slack=args.route_slack),
        "build": _given(
            branch_depth=args.branch_depth,
            localize=args.localize,
            relaxation=RelaxationOptions(sparsity="dense") if args.dense else None,
            pose_moments=False if args.no_pose_moments else None,
            limits=replace(config.build.limits, **limits) if limits else None,
        ),
        "round": _given(num_paths=args.paths, improvement_rounds=args.improve),
        "refine": {} if args.refine_gap is None else {"gap": None if args.refine_gap < 0 else args.refine_gap},
        "certify": _given(path_bound_max_paths=args.path_bound),
    }
    for stage, values in stages.items():
        if values:
            config = replace(config, **{stage: replace(getattr(config, stage), **values)})
    return config


PLAN_FILES = ("plan.json", "plan.png", "plan.gif", "plan.mp4")


def _run_batch(args, config) -> int:
    from contactplan.batch import run_batch

    if args.workers < 1 or (args.limit is not None and args.limit < 1):
        raise InputError(f"--workers and --limit must be integers ≥ 1; got {args.workers} and {args.limit}.")
    out = open_output(args.out, args, ("summary.json",))
    sliders = [name for name in args.sliders.split(",") if name] if args.sliders else None
    logs.stage(log, "planning the instances of %s with %d worker(s); log: %s", args.instances, args.workers, logs.current_log_file())
    entries = run_batch(args.instances, out, config, args.workers, not args.no_media, sliders, args.limit, logs.show_progress())
    solved = sum(e["success"] for e in entries)
    logs.stage(log, "%d of %d instances planned; summary in %s", solved, len(entries), out / "summary.json")
    return 0 if solved == len(entries) else 1


def _problem(args, config):
    from contactplan.pushing.geometry import load_slider_file, standard_slider
    from contactplan.pushing.problem import PushingProblem

    if args.start is None:
        raise InputError("--start X,Y,THETA is required unless --instances is given.")
    slider = standard_slider(args.slider) if args.slider else load_slider_file(args.vertices)
    pusher_start = numbers(args.pusher_start, 2, "--pusher-start")
    return PushingProblem(
        slider,
        numbers(args.start, 3, "--start"),
        numbers(args.goal, 3, "--goal"),
        pusher_start,
        numbers(args.pusher_goal, 2, "--pusher-goal") if args.pusher_goal else pusher_start,
        config,
    )


def run(args) -> int:
    config = push_config(args)
    if args.instances is not None:
        return _run_batch(args, config)
    from contactplan.isolation import plan_in_child

    from contactplan.pushing.size import check_size

    problem = _problem(args, config)
    check_size(problem)  # refused here, before a planner process starts
    out = open_output(args.out, args, PLAN_FILES[:1] if args.no_media else PLAN_FILES)
    logs.stage(log, "planning a push of %r; log: %s", problem.slider.name, logs.current_log_file())
    plan = plan_in_child(problem)
    path = outputs.write_json(out / "plan.json", plan.document)
    logs.stage(log, "plan: cost %.4g, lower bound %.4g, gap %s, %d contact(s) -> %s", plan.cost, plan.lower_bound,
               percent(plan.gap), sum(m.startswith("face") for m in plan.modes), path)
    if not args.no_media:
        from contactplan.viz.pushing import write_media

        media_written(log, lambda: write_media(plan.document, out, progress=logs.show_progress()))
    print(
        json.dumps(
            {"plan": str(path), "lower_bound": plan.lower_bound, "cost": plan.cost, "gap": plan.gap,
             "modes": plan.modes, "times": plan.stats["times"]}
        )
    )
    return 0
