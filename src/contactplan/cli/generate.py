"""``contactplan generate``: demonstration datasets for imitation learning (Diffusion Policy, LeRobot)."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

from contactplan.errors import InputError

log = logging.getLogger("contactplan")

SPEC_OPTIONS = {
    "format": "format", "seed": "seed", "sliders": "sliders", "robot": "robot", "image_size": "image_size",
    "fps": "fps", "keep_failures": "keep_failures", "replan": "replans", "planner": "planner",
    "sim_step_ms": "sim_time_step_s",
}
"""CLI option → DatasetSpec field."""


def add_parser(sub) -> None:
    p = sub.add_parser(
        "generate", help="make a dataset of planned, executed pushes (Diffusion Policy zarr or LeRobot v3.0)",
        description="Plan pushes with the GCS planner, execute them in closed loop in Drake and record them "
        "(10 Hz, top-down images) as a Diffusion Policy zarr or a LeRobotDataset v3.0. Re-running the same "
        "command (or --resume) continues an interrupted run.",
    )
    p.add_argument("--episodes", type=int, required=True, help="episodes the dataset should hold")
    p.add_argument("--out", type=Path, required=True, help="dataset directory (new, empty, or this dataset's)")
    p.add_argument("--format", choices=["zarr", "lerobot"], default=None, help="zarr (Diffusion Policy, default) or lerobot")
    p.add_argument("--engine", choices=["local", "ray"], default="local", help="local process pool (default) or Ray tasks")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray for the run)")
    p.add_argument("--workers", type=int, default=None, help="episodes at a time (default: the number of CPUs)")
    p.add_argument("--seed", type=int, default=None, help="run seed (default 0): episode k is drawn from (seed, k)")
    p.add_argument("--sliders", default=None, help="comma-separated shipped sliders, one drawn per episode (default tee)")
    p.add_argument("--robot", choices=["finger", "iiwa"], default=None, help="simulated robot (default finger)")
    p.add_argument("--image-size", type=int, default=None, help="side of the square top-down image in pixels (default 96)")
    p.add_argument("--fps", type=int, default=None, help="recording rate in Hz (default 10, at most 40)")
    p.add_argument("--randomize", type=Path, default=None, metavar="SPEC.json", help="start ranges and physics randomization")
    p.add_argument("--keep-failures", action="store_true", default=None, help="keep executions that end off the goal, flagged")
    p.add_argument("--replan", type=int, default=None, metavar="N", help="plan again from the measured pose up to N times when a plan ends off the goal (default 2)")
    p.add_argument(
        "--planner", choices=["default", "fast"], default=None,
        help="planner preset: fast (default: no localizing, refinement or improvement rounds; about half the "
        "planning time, plans a few %% dearer, looser bounds) or default (the planner's own defaults)",
    )
    p.add_argument(
        "--sim-step-ms", type=float, default=None, metavar="MS",
        help="period of the simulation's plant and of the arm's IK in ms (default 4; contactplan simulate: 1)",
    )
    p.add_argument("--max-attempts", type=int, default=None, metavar="M", help="draws tried at most (default 5 x episodes + 10)")
    p.add_argument("--resume", action="store_true", help="continue the dataset in --out with the settings it was made with")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _given(args) -> dict:
    """The spec fields set on the command line."""
    given = {field: getattr(args, option) for option, field in SPEC_OPTIONS.items() if getattr(args, option) is not None}
    if "sim_time_step_s" in given:
        given["sim_time_step_s"] = given["sim_time_step_s"] / 1000.0
    if "sliders" in given:
        given["sliders"] = tuple(s.strip() for s in given["sliders"].split(",") if s.strip())
    if args.randomize is not None:
        from contactplan.datagen.spec import Randomization

        given["randomization"] = Randomization.load(args.randomize)
    return given


def _spec(args):
    from contactplan.datagen.manifest import read_manifest
    from contactplan.datagen.spec import DatasetSpec

    given = _given(args)
    if not args.resume:
        return DatasetSpec(**given)
    manifest = read_manifest(args.out) if args.out.is_dir() else None
    if manifest is None or manifest.spec is None:
        raise InputError(f"--resume: {args.out} holds no dataset made by contactplan generate.")
    stored = manifest.spec
    conflicts = sorted(name for name, value in given.items() if getattr(stored, name) != value)
    if conflicts:
        raise InputError(f"--resume: {', '.join(conflicts)} differ from the settings {args.out} was made with; drop them.")
    return stored


def run(args) -> int:
    from tqdm.contrib.logging import logging_redirect_tqdm

    from contactplan.datagen.generate import generate
    from contactplan.datagen.spec import RunOptions

    spec = _spec(args)
    workers = args.workers if args.workers is not None else max(1, os.cpu_count() or 1)
    options = RunOptions(
        episodes=args.episodes, workers=workers, engine=args.engine, address=args.address,
        max_attempts=args.max_attempts, progress=not args.no_progress,
    )
    child_level = logging.INFO if args.verbose else logging.WARNING
    with logging_redirect_tqdm():
        report = generate(spec, options, args.out, child_level)
    print(json.dumps(report.to_json()))
    return 0 if report.complete else 1
