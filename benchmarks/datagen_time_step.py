"""How much the simulated push depends on the plant's time step: the same plans replayed open loop.

For draws k of a dataset spec, the episode's plan (its planner preset and drawn physics) is
replayed open loop (``simulate_plan``: no feedback to hide a change of the physics) on the
spec's robot with ``SimConfig.time_step_s`` = each of ``--steps``; per step: the slider's
largest distance along the run from the run at the first (finest) step, at equal times (m),
the final pose's difference (m, rad), and the simulation's CPU time.

    python benchmarks/datagen_time_step.py --draws 4 --robot finger --steps 0.001 0.002 0.004

Rows in ``benchmarks/results/datagen_time_step.json`` (and ``.md``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

from runinfo import HERE, run_meta, setup_run

RESULTS = HERE / "results" / "datagen_time_step"


def _plan(spec, k: int) -> dict:
    from contactplan.datagen.spec import PLANNERS
    from contactplan.datagen.tasks import draw_task
    from contactplan.pushing.config import PushingConfig
    from contactplan.pushing.planner import PushingPlanner
    from contactplan.pushing.problem import PushingProblem

    task = draw_task(spec, k)
    config = PushingConfig(physics=task.physics(), threads=spec.planner_threads, **PLANNERS[spec.planner])
    problem = PushingProblem(task.slider(), task.start, task.goal, task.pusher_start, None, config)
    return PushingPlanner().plan(problem).document


def main(argv: list[str] | None = None) -> None:
    from contactplan.datagen.spec import DatasetSpec
    from contactplan.pushing.reference import wrap_angle
    from contactplan.sim import SimConfig, simulate_plan

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--draws", type=int, default=4)
    parser.add_argument("--robot", default="finger")
    parser.add_argument("--sliders", default="box")
    parser.add_argument("--steps", type=float, nargs="+", default=[0.001, 0.002, 0.004])
    parser.add_argument("--tag", default="run")
    args = parser.parse_args(argv)
    setup_run()
    started = time.time()
    spec = DatasetSpec(sliders=tuple(args.sliders.split(",")), robot=args.robot)
    per_step: dict[float, list[dict]] = {step: [] for step in args.steps}
    for k in range(args.draws):
        document = _plan(spec, k)
        runs = {}
        for step in args.steps:
            clock = time.process_time()
            runs[step] = simulate_plan(document, SimConfig(robot=args.robot, time_step_s=step))
            runs[step].cpu_s = time.process_time() - clock
        finest = runs[args.steps[0]]
        for step, run in runs.items():
            n = min(len(run.t), len(finest.t))
            distance = np.linalg.norm(run.slider[:n, :2] - finest.slider[:n, :2], axis=1)
            per_step[step].append({
                "draw": k, "cpu_s": run.cpu_s, "max_distance_m": float(distance.max()),
                "final_distance_m": float(distance[-1]),
                "final_angle_rad": abs(float(wrap_angle(run.slider[n - 1, 2] - finest.slider[n - 1, 2]))),
                "final_position_error_m": float(run.metrics["final_position_error_m"]),
            })
    rows = [
        {"tag": args.tag, "robot": args.robot, "sliders": args.sliders, "time_step_s": step, "draws": entries,
         "cpu_s_median": statistics.median(e["cpu_s"] for e in entries),
         "max_distance_mm_median": 1e3 * statistics.median(e["max_distance_m"] for e in entries),
         "final_distance_mm_max": 1e3 * max(e["final_distance_m"] for e in entries),
         "final_angle_deg_max": float(np.degrees(max(e["final_angle_rad"] for e in entries))),
         "meta": run_meta(sys.argv[1:], 1, started)}
        for step, entries in per_step.items()
    ]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    path = RESULTS.with_suffix(".json")
    previous = json.loads(path.read_text()) if path.exists() else []
    path.write_text(json.dumps(previous + rows, indent=1))
    lines = ["| run | robot | time step (ms) | draws | simulation CPU s (median) | slider's largest distance from the finest run, mm (median) "
             "| final distance, mm (max) | final angle, deg (max) |", "|" + "---|" * 8]
    for r in previous + rows:
        lines.append(f"| {r['tag']} | {r['robot']} | {1e3 * r['time_step_s']:g} | {len(r['draws'])} | {r['cpu_s_median']:.1f} "
                     f"| {r['max_distance_mm_median']:.1f} | {r['final_distance_mm_max']:.1f} | {r['final_angle_deg_max']:.2f} |")
    RESULTS.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:2] + lines[-len(rows):]))


if __name__ == "__main__":
    main()
