"""Planned pushes executed in Drake, open loop and closed loop: how close to the goal?

For every selected instance (default: the 120 public instances) a worker process plans
with the default settings and executes the plan in Drake twice: replayed open loop
(:func:`contactplan.sim.simulate_plan`: compliant slider on a rigid table, PD-driven
pusher following the plan's motion) and tracked by the hybrid MPC
(:func:`contactplan.sim.simulate_closed_loop`). Per slider and mode: final position /
angle error against the goal, the largest deviation from the planned slider pose, and
how many executions end within 1 cm and 5° of the goal.

Writes ``benchmarks/results/sim_study.{json,csv,md,png}`` (override with --out-dir and --tag).

Usage::

    python benchmarks/sim_study.py [--sliders box tee] [--limit N] [--workers 2] [--instances FILE]
        [--tag sim_study] [--config-json '{"integration": "trapezoidal"}'] [--start-offset 0.01,-0.01,0.05]

``--start-offset DX,DY,DTHETA`` (m, m, rad) places the simulated slider that far from the plan's
start pose in both executions (``SimConfig.start_offset``): how much of a misplacement
feedback absorbs. ``--replan N`` lets the closed loop plan again from the measured pose
when a plan ends more than 1 cm or 5° off the goal, up to N times
(:mod:`contactplan.sim.replan`).
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import os
import statistics
import sys
import time
import traceback
from pathlib import Path

from runinfo import (
    Checkpoint,
    add_instance_arguments,
    config_record,
    finish,
    planner_config,
    run_in_workers,
    run_meta,
    save_figure,
    selected_instances,
    setup_run,
    source_drift,
    source_fingerprint,
)

HERE = Path(__file__).resolve().parent
WITHIN_M, WITHIN_RAD = 0.01, math.radians(5.0)
MODES = ("open_loop", "closed_loop")

log = logging.getLogger("sim_study")


def run_one(
    instance, description, overrides: dict, start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0), replans: int = 0
) -> dict:
    """Plan and replay one instance; never raises (failures are reported)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import pydrake.common  # noqa: F401  (configures the "drake" logger; quiet it after)

    logging.getLogger("drake").setLevel(logging.ERROR)
    from contactplan.pushing.instances import resolve_slider
    from contactplan.pushing.planner import PushingPlanner
    from contactplan.pushing.problem import PushingProblem
    from contactplan.sim import MPCConfig, SimConfig, simulate_closed_loop, simulate_plan
    from contactplan.sim.replan import replanner

    entry = {"index": instance.index, "slider": instance.slider_name, "success": False, "error": None,
             "source_sha1": source_fingerprint()}
    try:
        slider = resolve_slider(instance.slider_name, description)
        problem = PushingProblem(
            slider, instance.start, instance.goal, instance.pusher_start, instance.pusher_goal, planner_config(overrides)
        )
        plan = PushingPlanner().plan(problem)
        entry.update(plan_time_s=plan.stats["times"]["total"], gap=plan.gap)
        sim_config = SimConfig(start_offset=start_offset)
        replan = replanner(plan.document, planner_config(overrides)) if replans else None
        entry["open_loop"] = dict(simulate_plan(plan.document, sim_config).metrics)
        entry["closed_loop"] = dict(simulate_closed_loop(plan.document, sim_config, MPCConfig(max_replans=replans), replan).metrics)
        for metrics in (entry["open_loop"], entry["closed_loop"]):
            metrics.pop("mpc_families", None)
        entry["success"] = True
    except Exception as exc:  # reported, never fatal: a failure is a data point
        entry["error"] = f"{type(exc).__name__}: {exc}"
        log.debug("%s", traceback.format_exc())
    return entry


def _median(values) -> float:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(values) if values else float("nan")


def summarize(entries: list[dict]) -> list[dict]:
    rows = []
    for mode in MODES:
        for group in list(dict.fromkeys(e["slider"] for e in entries)) + ["all"]:
            runs = [e for e in entries if group == "all" or e["slider"] == group]
            ok = [e[mode] for e in runs if e["success"]]
            pos = [1e3 * m["final_position_error_m"] for m in ok]
            ang = [math.degrees(m["final_angle_error_rad"]) for m in ok]
            rows.append(
                {
                    "mode": mode,
                    "slider": group,
                    "instances": len(runs),
                    "simulated": len(ok),
                    "within": sum(m["final_position_error_m"] <= WITHIN_M and m["final_angle_error_rad"] <= WITHIN_RAD for m in ok),
                    "position_median_mm": _median(pos),
                    "position_max_mm": max(pos, default=float("nan")),
                    "angle_median_deg": _median(ang),
                    "angle_max_deg": max(ang, default=float("nan")),
                    "deviation_median_mm": _median([1e3 * m["max_position_deviation_m"] for m in ok]),
                    "sim_wall_median_s": _median([m["wall_time_s"] for m in ok]),
                    "replans": sum(m.get("replans", 0) for m in ok),
                }
            )
    return rows


def markdown_table(rows: list[dict]) -> str:
    head = (
        "| mode | slider | simulated / n | within 1 cm and 5° | final position error median / max (mm) | "
        "final angle error median / max (°) | largest deviation from plan, median (mm) | sim wall time median (s) | new plans |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['mode'].replace('_', ' ')} | {r['slider']} | {r['simulated']} / {r['instances']} | {r['within']} / {r['simulated']} "
        f"| {r['position_median_mm']:.1f} / {r['position_max_mm']:.1f} | {r['angle_median_deg']:.1f} / {r['angle_max_deg']:.1f} "
        f"| {r['deviation_median_mm']:.1f} | {r['sim_wall_median_s']:.1f} | {r['replans']} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def plot(entries: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), sharex=True, sharey=True)
    for ax, mode in zip(axes, MODES):
        for slider in dict.fromkeys(e["slider"] for e in entries):
            ok = [e[mode] for e in entries if e["slider"] == slider and e["success"]]
            ax.scatter([max(1e-2, 1e3 * m["final_position_error_m"]) for m in ok],
                       [max(1e-2, math.degrees(m["final_angle_error_rad"])) for m in ok], s=18, label=slider)
        ax.axvline(1e3 * WITHIN_M, color="k", lw=0.8, ls="--")
        ax.axhline(math.degrees(WITHIN_RAD), color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("final position error (mm)")
        ax.set_title(f"{mode.replace('_', ' ')}: slider at the end vs goal")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("final angle error (°)")
    axes[0].legend(fontsize=7)
    save_figure(fig, path)


def write_csv(path: Path, entries: list[dict]) -> None:
    metrics = ["final_position_error_m", "final_angle_error_rad", "max_position_deviation_m", "max_angle_deviation_rad",
               "max_tilt_rad", "wall_time_s", "replans"]
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["index", "slider", "success", "gap", "plan_time_s"] + [f"{m}_{k}" for m in MODES for k in metrics] + ["error"])
        for e in entries:
            values = [(e.get(m) or {}).get(k) for m in MODES for k in metrics]
            writer.writerow([e["index"], e["slider"], e["success"], e.get("gap"), e.get("plan_time_s")] + values + [e.get("error")])


def _offset(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected DX,DY,DTHETA (three finite numbers), got {text!r}")
    return values


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_instance_arguments(parser)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--tag", default="sim_study", help="file stem of the results")
    parser.add_argument("--config-json", default="{}", help='PushingConfig overrides as JSON, e.g. \'{"integration": "trapezoidal"}\'')
    parser.add_argument("--start-offset", type=_offset, default=(0.0, 0.0, 0.0), metavar="DX,DY,DTHETA",
                        help="misplace the simulated slider by this much (m, m, rad)")
    parser.add_argument("--replan", type=int, default=0, metavar="N",
                        help="closed loop: plan again from the measured pose up to N times when a plan ends off the goal")
    args = parser.parse_args(argv)
    if args.replan < 0:
        parser.error("--replan must be ≥ 0")
    setup_run()
    started = time.time()
    descriptions, instances = selected_instances(args)
    overrides = json.loads(args.config_json)
    log.info("%d instances on %d worker(s), planner overrides %s, start offset %s, up to %d replans", len(instances), args.workers,
             overrides, args.start_offset, args.replan)

    def crashed(inst, exc):
        return {"index": inst.index, "slider": inst.slider_name, "success": False, "error": repr(exc)}

    def report(inst, entry):
        if entry["success"]:
            o, c = entry["open_loop"], entry["closed_loop"]
            log.info("instance %3d %-9s final error open loop %.1f mm, %.1f deg; closed loop %.1f mm, %.1f deg",
                     inst.index, inst.slider_name, 1e3 * o["final_position_error_m"], math.degrees(o["final_angle_error_rad"]),
                     1e3 * c["final_position_error_m"], math.degrees(c["final_angle_error_rad"]))
        else:
            log.info("instance %3d %-9s FAILED: %s", inst.index, inst.slider_name, entry["error"])

    partial = Checkpoint(args.out_dir / f"{args.tag}.partial.jsonl")
    jobs = [(inst, (inst, descriptions.get(inst.slider_name), overrides, args.start_offset, args.replan)) for inst in instances]
    entries = run_in_workers(run_one, jobs, args.workers, partial, "sim study", crashed, report)
    entries.sort(key=lambda e: e["index"])
    rows = summarize(entries)
    meta = run_meta(argv, args.workers, started)
    drift = source_drift(meta, entries)
    meta.update(instances=str(args.instances), limit=args.limit, sliders=args.sliders, config_overrides=overrides,
                config=config_record(overrides), start_offset=list(args.start_offset), replans=args.replan)
    stem = args.out_dir / args.tag
    stem.parent.mkdir(parents=True, exist_ok=True)
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "summary": rows, "entries": entries}, indent=1, default=float))
    write_csv(stem.with_suffix(".csv"), entries)
    table = markdown_table(rows)
    stem.with_suffix(".md").write_text(
        f"# Simulation study: open and closed loop\n\nRun {meta['date']} on {meta['machine']}, drake {meta['drake']}, "
        f"{args.workers} worker(s), wall time {meta['wall_time_s']:.0f} s, planner overrides {overrides}, "
        f"slider start offset {list(args.start_offset)} (m, m, rad), closed loop replans up to {args.replan}.\n\n"
        f"Command: `{meta['command']}`\n\n" + drift + table
    )
    plot(entries, stem.with_suffix(".png"))
    return finish(partial, stem, table)


if __name__ == "__main__":
    raise SystemExit(main())
