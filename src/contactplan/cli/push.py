"""``contactplan push``: plan a planar push, or a batch of them."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from contactplan.cli.args import numbers
from contactplan.errors import InputError

log = logging.getLogger("contactplan")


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
    p.add_argument("--no-media", action="store_true", help="skip the PNG figure and the animation")
    p.add_argument("--workers", type=int, default=1, help="batch: parallel worker processes")


def _given(**values) -> dict:
    return {name: value for name, value in values.items() if value is not None}


def push_config(args):
    from dataclasses import replace

    from contactplan.pushing.config import PushingConfig
    from contactplan.relax.relaxation import RelaxationOptions
    from contactplan.relax.solvers import SolverChoice

    config = PushingConfig(solver=SolverChoice(args.solver))
    stages = {
        "model": _given(max_contacts=args.max_contacts),
        "build": _given(
            branch_depth=args.branch_depth,
            localize=args.localize,
            relaxation=RelaxationOptions(sparsity="dense") if args.dense else None,
            pose_moments=False if args.no_pose_moments else None,
        ),
        "round": _given(num_paths=args.paths, improvement_rounds=args.improve),
        "refine": {} if args.refine_gap is None else {"gap": None if args.refine_gap < 0 else args.refine_gap},
        "certify": _given(path_bound_max_paths=args.path_bound),
    }
    for stage, values in stages.items():
        if values:
            config = replace(config, **{stage: replace(getattr(config, stage), **values)})
    return config


def run(args) -> int:
    config = push_config(args)
    if args.instances is not None:
        from contactplan.batch import run_batch

        entries = run_batch(args.instances, args.out, config, args.workers, not args.no_media)
        solved = sum(e["success"] for e in entries)
        log.info("%d of %d instances planned; summary in %s", solved, len(entries), args.out / "summary.json")
        return 0 if solved == len(entries) else 1

    from contactplan.pushing.geometry import load_slider_file, standard_slider
    from contactplan.isolation import plan_in_child
    from contactplan.pushing.problem import PushingProblem

    if args.start is None:
        raise InputError("--start X,Y,THETA is required unless --instances is given.")
    slider = standard_slider(args.slider) if args.slider else load_slider_file(args.vertices)
    pusher_start = numbers(args.pusher_start, 2, "--pusher-start")
    problem = PushingProblem(
        slider,
        numbers(args.start, 3, "--start"),
        numbers(args.goal, 3, "--goal"),
        pusher_start,
        numbers(args.pusher_goal, 2, "--pusher-goal") if args.pusher_goal else pusher_start,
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
