"""Planned pushes executed in Drake on the iiwa or the finger: how often does the slider reach the goal?

For every selected instance (default: the 120 public instances) a worker process takes the
default planner's plan (from ``--plans DIR``, a folder written by ``contactplan push
--instances ... --out DIR``, or plans it) and executes it in Drake (:mod:`contactplan.sim`)
up to three times:

* ``closed_loop``: the hybrid MPC with the fixed-sequence re-solves (the default feedback);
* ``open_loop``: the pusher replays the (densely re-solved) plan;
* ``offset``: closed loop with the slider misplaced at the start by ``--offset`` (default
  1 cm, −1 cm, 0.05 rad).

Success: the slider ends within 1 cm and 5° of the goal at the end of the run, i.e. after the
plan's end, the controller's contact extensions (≤ 2 s per contact) and ``settle_s`` = 0.5 s.
Plans the arm cannot reach are not executed and count as failures (``reachable`` False).
Per run and slider: successes (also among the reachable instances), final errors, the
finger's tracking error (RMS of ‖p_WP − command‖), unintended contacts during free motion,
IK/joint-limit saturations, simulation wall time.

Results go to ``benchmarks/results/<tag>.{json,csv,md,png}`` (default tag ``sim_<robot>``);
each finished instance is also appended to ``<tag>.jsonl``, and a rerun skips the instances
found there, so a long study runs in chunks (``--sliders``, ``--limit``, ``--first``, ``--count``)
under the heavy lock and the summary always covers every instance run so far.

Usage::

    python benchmarks/sim_study.py --robot iiwa --plans DIR --workers 2 [--sliders box] [--runs closed_loop open_loop offset]
        [--mpc-json '{"resolve_in_contact": false}'] [--sim-json '{"reference": null}'] [--replan N] [--tag NAME]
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

from runinfo import add_instance_arguments, planner_config, run_meta, save_figure, selected_instances, setup_run, source_fingerprint

HERE = Path(__file__).resolve().parent
RUNS = ("closed_loop", "open_loop", "offset")
OFFSET = (0.01, -0.01, 0.05)

log = logging.getLogger("sim_study")


def _configs(robot: str, sim_json: dict, mpc_json: dict, sequence_json: dict):
    from contactplan.pushing.sequence import SequenceConfig
    from contactplan.sim import MPCConfig, SimConfig

    sim = dict(sim_json)
    if "reference" in sim and sim["reference"] is None:
        reference = None
    else:
        reference = SequenceConfig(**{**sim.pop("reference", {}), **sequence_json})
    sim.pop("reference", None)
    return SimConfig(robot=robot, reference=reference, **sim), MPCConfig(**mpc_json)


def _plan(instance, description, plans: Path | None) -> tuple[dict, float | None]:
    if plans is not None:
        path = plans / f"{instance.index:03d}_{instance.slider_name}" / "plan.json"
        if path.exists():
            return json.loads(path.read_text()), None
    from contactplan.isolation import plan_in_child
    from contactplan.pushing.instances import resolve_slider
    from contactplan.pushing.problem import PushingProblem

    slider = resolve_slider(instance.slider_name, description)
    problem = PushingProblem(slider, instance.start, instance.goal, instance.pusher_start, instance.pusher_goal, planner_config({}))
    plan = plan_in_child(problem)
    return plan.document, plan.stats["times"]["total"]


def run_one(instance, description, options: dict) -> dict:
    """Plan (or load) and execute one instance; never raises (failures are reported)."""
    from dataclasses import replace

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import pydrake.common  # noqa: F401  (configures the "drake" logger; quiet it after)

    logging.getLogger("drake").setLevel(logging.ERROR)
    from contactplan.sim import simulate_closed_loop, simulate_plan

    entry = {"index": instance.index, "slider": instance.slider_name, "error": None, "source_sha1": source_fingerprint()}
    try:
        document, plan_time = _plan(instance, description, options["plans"])
        entry.update(plan_time_s=plan_time, gap=document.get("gap"))
        sim, mpc = _configs(options["robot"], options["sim_json"], options["mpc_json"], options["sequence_json"])
        replan = None
        if options["replan"]:
            from contactplan.sim.replan import replanner

            replan, mpc = replanner(document), replace(mpc, max_replans=options["replan"])
        for run in options["runs"]:
            if run == "open_loop":
                result = simulate_plan(document, sim)
            else:
                config = replace(sim, start_offset=tuple(options["offset"])) if run == "offset" else sim
                result = simulate_closed_loop(document, config, mpc, replan)
            metrics = dict(result.metrics)
            metrics.pop("mpc_families", None)
            entry[run] = metrics
    except Exception as exc:  # reported, never fatal: a failure is a data point
        entry["error"] = f"{type(exc).__name__}: {exc}"
        log.debug("%s", traceback.format_exc())
    return entry


def _median(values) -> float:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(values) if values else float("nan")


def summarize(entries: list[dict], runs) -> list[dict]:
    rows = []
    for run in runs:
        for group in list(dict.fromkeys(e["slider"] for e in entries)) + ["all"]:
            selected = [e for e in entries if group == "all" or e["slider"] == group]
            done = [e[run] for e in selected if run in e]
            executed = [m for m in done if m.get("reachable", True)]
            rows.append(
                {
                    "run": run,
                    "slider": group,
                    "instances": len(selected),
                    "reachable": len(executed),
                    "success": sum(bool(m["success"]) for m in done),
                    "position_median_mm": _median([1e3 * m["final_position_error_m"] for m in executed]),
                    "position_max_mm": max([1e3 * m["final_position_error_m"] for m in executed], default=float("nan")),
                    "angle_median_deg": _median([math.degrees(m["final_angle_error_rad"]) for m in executed]),
                    "angle_max_deg": max([math.degrees(m["final_angle_error_rad"]) for m in executed], default=float("nan")),
                    "tracking_rms_median_mm": _median([1e3 * m["tracking_rms_m"] for m in executed]),
                    "unintended_contacts": sum(m["unintended_contacts"] for m in executed),
                    "saturations": sum(m["saturations"] for m in executed),
                    "sim_wall_median_s": _median([m["wall_time_s"] for m in executed]),
                    "resolves": sum(m.get("resolves", 0) for m in executed),
                    "corrections": sum(m.get("corrections", 0) for m in executed),
                    "corrected": sum(m.get("corrections", 0) > 0 for m in executed),
                    "replans": sum(m.get("replans", 0) for m in executed),
                    "errors": sum(e["error"] is not None for e in selected),
                }
            )
    return rows


def markdown_table(rows: list[dict]) -> str:
    head = (
        "| run | slider | success / n | reachable | success / reachable | final position error median / max (mm) | "
        "final angle error median / max (°) | tracking RMS median (mm) | unintended contacts | saturations | "
        "sim wall time median (s) | runs corrected (contacts added) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['run'].replace('_', ' ')} | {r['slider']} | **{r['success']} / {r['instances']}** | {r['reachable']} "
        f"| {r['success']} / {r['reachable']} | {r['position_median_mm']:.1f} / {r['position_max_mm']:.1f} "
        f"| {r['angle_median_deg']:.1f} / {r['angle_max_deg']:.1f} | {r['tracking_rms_median_mm']:.2f} "
        f"| {r['unintended_contacts']} | {r['saturations']} | {r['sim_wall_median_s']:.1f} | {r['corrected']} ({r['corrections']}) |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def plot(entries: list[dict], runs, path: Path, robot: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 4.6), sharex=True, sharey=True, squeeze=False)
    for ax, run in zip(axes[0], runs):
        for slider in dict.fromkeys(e["slider"] for e in entries):
            ok = [e[run] for e in entries if e["slider"] == slider and run in e and e[run].get("reachable", True)]
            ax.scatter([max(1e-1, 1e3 * m["final_position_error_m"]) for m in ok],
                       [max(1e-2, math.degrees(m["final_angle_error_rad"])) for m in ok], s=16, label=slider)
        ax.axvline(10.0, color="k", lw=0.8, ls="--")
        ax.axhline(5.0, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("final position error (mm)")
        ax.set_title(f"{robot}, {run.replace('_', ' ')}")
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_ylabel("final angle error (°)")
    axes[0][0].legend(fontsize=7)
    save_figure(fig, path)


def write_csv(path: Path, entries: list[dict], runs) -> None:
    keys = ["success", "reachable", "final_position_error_m", "final_angle_error_rad", "max_position_deviation_m",
            "tracking_rms_m", "unintended_contacts", "saturations", "wall_time_s", "simulated_time_s", "resolves"]
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["index", "slider"] + [f"{run}_{k}" for run in runs for k in keys] + ["error"])
        for e in entries:
            writer.writerow([e["index"], e["slider"]] + [(e.get(run) or {}).get(k) for run in runs for k in keys] + [e.get("error")])


def _offset(text: str) -> tuple[float, float, float]:
    values = tuple(float(v) for v in text.split(","))
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected DX,DY,DTHETA, got {text!r}")
    return values


def _report(stem: Path, entries: list[dict], runs, meta: dict, robot: str) -> str:
    entries = sorted(entries, key=lambda e: e["index"])
    rows = summarize(entries, runs)
    table = markdown_table(rows)
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "summary": rows, "entries": entries}, indent=1, default=float))
    write_csv(stem.with_suffix(".csv"), entries, runs)
    stem.with_suffix(".md").write_text(
        f"# Simulation study: {robot}\n\nLast chunk {meta['date']} on {meta['machine']}, drake {meta['drake']}, "
        f"{meta['workers']} worker(s); options {json.dumps(meta['options'])}.\n\nCommand of the last chunk: "
        f"`{meta['command']}`\n\n{len(entries)} instances.\n\n" + table
    )
    plot(entries, runs, stem.with_suffix(".png"), robot)
    return table


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_instance_arguments(parser)
    parser.add_argument("--robot", choices=("iiwa", "finger"), default="iiwa")
    parser.add_argument("--plans", type=Path, default=None, help="folder of plans from `contactplan push --instances` (default: plan)")
    parser.add_argument("--runs", nargs="+", choices=RUNS, default=list(RUNS))
    parser.add_argument("--offset", type=_offset, default=OFFSET, metavar="DX,DY,DTHETA", help="start misplacement of the offset run")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--first", type=int, default=0, help="skip this many selected instances")
    parser.add_argument("--count", type=int, default=None, help="run at most this many of them")
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--tag", default=None, help="file stem of the results (default sim_<robot>)")
    parser.add_argument("--sim-json", default="{}", help="SimConfig overrides, e.g. '{\"reference\": null}'")
    parser.add_argument("--mpc-json", default="{}", help="MPCConfig overrides, e.g. '{\"resolve_in_contact\": false}'")
    parser.add_argument("--sequence-json", default="{}", help="SequenceConfig overrides, e.g. '{\"friction_margin\": 1.0}'")
    parser.add_argument("--replan", type=int, default=0, metavar="N", help="closed loop: plan again up to N times (reported separately)")
    parser.add_argument("--report", action="store_true", help="only rewrite the summary from the entries so far")
    args = parser.parse_args(argv)
    setup_run()
    from runinfo import run_in_workers, Checkpoint

    started = time.time()
    tag = args.tag or f"sim_{args.robot}"
    stem = args.out_dir / tag
    stem.parent.mkdir(parents=True, exist_ok=True)
    store = stem.with_suffix(".jsonl")
    entries = [json.loads(line) for line in store.read_text().splitlines() if line.strip()] if store.exists() else []
    options = {"robot": args.robot, "plans": args.plans, "runs": args.runs, "offset": list(args.offset), "replan": args.replan,
               "sim_json": json.loads(args.sim_json), "mpc_json": json.loads(args.mpc_json), "sequence_json": json.loads(args.sequence_json)}
    descriptions, instances = selected_instances(args)
    done = {e["index"] for e in entries if e["error"] is None}
    todo = [inst for inst in instances if inst.index not in done][args.first:]
    todo = todo[: args.count] if args.count is not None else todo
    if not args.report:
        log.info("%d instances to run on the %s (%d already in %s), %d worker(s)", len(todo), args.robot, len(done), store.name, args.workers)

        def crashed(inst, exc):
            return {"index": inst.index, "slider": inst.slider_name, "error": repr(exc)}

        def report(inst, entry):
            parts = [f"{run} {1e3 * entry[run]['final_position_error_m']:.1f} mm {math.degrees(entry[run]['final_angle_error_rad']):.1f}°"
                     + ("" if entry[run]["success"] else " MISS") for run in args.runs if run in entry]
            log.info("instance %3d %-9s %s", inst.index, inst.slider_name, "; ".join(parts) or entry["error"])
            with open(store, "a") as fh:
                fh.write(json.dumps(entry, default=float) + "\n")

        jobs = [(inst, (inst, descriptions.get(inst.slider_name), options)) for inst in todo]
        partial = Checkpoint(stem.with_suffix(".partial.jsonl"))
        new = run_in_workers(run_one, jobs, args.workers, partial, f"sim study ({args.robot})", crashed, report)
        partial.close()
        entries = [e for e in entries if e["index"] not in {n["index"] for n in new}] + new
    latest = {}
    for e in entries:
        latest[e["index"]] = e
    meta = run_meta(argv, args.workers, started)
    meta.update(options={k: (str(v) if isinstance(v, Path) else v) for k, v in options.items()})
    table = _report(stem, list(latest.values()), args.runs, meta, args.robot)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
