"""Throughput of ``contactplan generate``: successful image episodes per hour, per engine.

One invocation makes one dataset (a fresh directory) with the given settings and records
a row in ``benchmarks/results/datagen_throughput.json`` (the Markdown and CSV tables are
rebuilt from every row):

    python benchmarks/datagen_throughput.py --episodes 12 --engine local --tag main
    python benchmarks/datagen_throughput.py --episodes 12 --engine ray --tag main

Per run: successful episodes per hour of wall time (the target: ≥ 400 on 2 cores with the
finger robot), draws and success rate, failures by cause, the CPU time of a draw (its
process from start to end, planner and replanner processes included), the CPU time per
successful episode, peak memory of a draw, the dataset's content hash (runs of the same
settings on different engines must agree), and the single writer's time per episode
(re-appending the run's episodes to a scratch dataset).

The scale-out estimate for C cores is C × 3600 / (CPU s per successful episode) episodes
per hour, times this run's parallel efficiency (measured rate / the rate its CPU time
allows on ``workers`` cores); it stops where the one writer saturates (3600 / its time
per episode) or where C draws' peak memory fills the machine.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from runinfo import HERE, run_meta, setup_run

RESULTS = HERE / "results" / "datagen_throughput"


def _writer_seconds(root: Path) -> float:
    """Median time (s) the writer takes to append and commit one of ``root``'s episodes."""
    from contactplan.datagen.formats import create_store, open_store
    from contactplan.datagen.manifest import read_manifest, write_manifest

    manifest = read_manifest(root)
    source = open_store(root, manifest, "r")
    times = []
    with tempfile.TemporaryDirectory() as scratch:
        write_manifest(Path(scratch), manifest)
        target = create_store(Path(scratch), manifest)
        for k, meta in enumerate(source.metadata()):
            data = source.episode(k)
            started = time.perf_counter()
            target.append(meta, data)
            times.append(time.perf_counter() - started)
    return statistics.median(times) if times else float("nan")


def run(args) -> dict:
    import os

    from contactplan.datagen.generate import generate
    from contactplan.datagen.hashing import content_hash
    from contactplan.datagen.manifest import Journal
    from contactplan.datagen.spec import DatasetSpec, Randomization, RunOptions

    randomization = Randomization.load(args.randomize) if args.randomize else Randomization()
    spec = DatasetSpec(
        seed=args.seed, sliders=tuple(args.sliders.split(",")), robot=args.robot, format=args.format,
        replans=args.replan, planner=args.planner, randomization=randomization, sim_time_step_s=args.sim_step,
    )
    out = Path(args.out_root) / f"{args.tag}_{args.engine}_{spec.digest[:10]}"
    shutil.rmtree(out, ignore_errors=True)
    started = time.time()
    report = generate(spec, RunOptions(episodes=args.episodes, workers=args.workers, engine=args.engine, progress=False), out)
    entries = list(Journal(out).entries().values())
    cpu = [e["times"]["cpu"] for e in entries if e.get("times", {}).get("cpu") is not None]
    memory = [e["times"]["peak_rss_mb"] for e in entries if e.get("times", {}).get("peak_rss_mb") is not None]
    successes = sum(e["status"] == "success" for e in entries)
    cpu_per_success = sum(cpu) / successes if successes else float("nan")
    efficiency = report.episodes_per_hour / (args.workers * 3600.0 / cpu_per_success) if successes else float("nan")
    writer_s = _writer_seconds(out)
    split = {
        part: sum(e["times"].get(f"cpu_{part}", 0.0) for e in entries if e.get("times")) / len(entries) if entries else None
        for part in ("start", "plan", "simulate", "record")
    }
    row = {
        "tag": args.tag, "engine": args.engine, "workers": args.workers, "spec": spec.to_json(), "spec_digest": spec.digest,
        "episodes": report.episodes, "steps": report.steps, "draws": report.draws, "success_rate": report.success_rate,
        "failures": report.failures, "wall_time_s": report.wall_time_s, "episodes_per_hour": report.episodes_per_hour,
        "cpu_s_per_draw_median": statistics.median(cpu) if cpu else None, "cpu_s_per_draw_mean": statistics.mean(cpu) if cpu else None,
        "cpu_s_per_success": cpu_per_success, "parallel_efficiency": efficiency,
        "cpu_s_per_draw_split": split,
        "peak_rss_mb_median": statistics.median(memory) if memory else None, "peak_rss_mb_max": max(memory) if memory else None,
        "writer_s_per_episode": writer_s, "writer_limit_episodes_per_hour": 3600.0 / writer_s,
        "estimate_64_cores_episodes_per_hour": 64 * 3600.0 / cpu_per_success * efficiency if successes else None,
        "content_hash": content_hash(out), "meta": run_meta(sys.argv[1:], args.workers, started),
        "load_average_1min": os.getloadavg()[0],
    }
    if not args.keep:
        shutil.rmtree(out, ignore_errors=True)
    return row


def _table(rows: list[dict]) -> str:
    lines = [
        "| tag | engine | robot | sliders | planner | replan | episodes | draws | success | wall s | ep/h | CPU s/draw (median) "
        "| sim step ms | CPU s/draw start/plan/sim/record (mean) | CPU s/success | efficiency | peak MB | writer s/ep | 64-core ep/h | hash | load |",
        "|" + "---|" * 21,
    ]
    for r in rows:
        s = r["spec"]
        split = r.get("cpu_s_per_draw_split") or {}
        parts = "/".join(f"{split[k]:.1f}" if split.get(k) is not None else "-" for k in ("start", "plan", "simulate", "record"))
        lines.append(
            f"| {r['tag']} | {r['engine']} | {s.get('robot', 'finger')} | {','.join(s['sliders'])} | {s['planner']} | {s['replans']} "
            f"| {r['episodes']} | {r['draws']} | {r['success_rate']:.0%} | {r['wall_time_s']:.0f} | {r['episodes_per_hour']:.0f} "
            f"| {r['cpu_s_per_draw_median']:.1f} | {1e3 * s.get('sim_time_step_s', 0.001):g} | {parts} | {r['cpu_s_per_success']:.1f} | {r['parallel_efficiency']:.2f} | {r['peak_rss_mb_max']:.0f} | {r['writer_s_per_episode']:.3f} "
            f"| {r['estimate_64_cores_episodes_per_hour']:.0f} | {r['content_hash'][:8]} | {r['load_average_1min']:.1f} |"
        )
    pairs = {}
    for r in rows:
        pairs.setdefault((r["tag"], r["spec_digest"], r["workers"]), {})[r["engine"]] = r
    ratios = [
        f"* {tag}, {p['local']['workers']} workers: Ray / local = {p['ray']['episodes_per_hour'] / p['local']['episodes_per_hour']:.3f}"
        f" ({p['ray']['episodes_per_hour']:.0f} vs {p['local']['episodes_per_hour']:.0f} ep/h), same dataset: "
        f"{p['ray']['content_hash'] == p['local']['content_hash']}"
        for (tag, _, _), p in pairs.items() if {"local", "ray"} <= set(p)
    ]
    return "\n".join(lines) + ("\n\n" + "\n".join(ratios) if ratios else "") + "\n"


def main(argv: list[str] | None = None) -> None:
    from contactplan.datagen.spec import DatasetSpec

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--engine", choices=["local", "ray"], default="local")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sliders", default="tee")
    parser.add_argument("--robot", default="finger")
    parser.add_argument("--format", default="zarr")
    parser.add_argument("--planner", default=DatasetSpec.planner, help="planner preset (default: the dataset default)")
    parser.add_argument("--replan", type=int, default=DatasetSpec.replans, help="replans (default: the dataset default)")
    parser.add_argument("--sim-step", type=float, default=DatasetSpec.sim_time_step_s, help="the plant's time step (s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--randomize", default=None)
    parser.add_argument("--tag", default="run")
    parser.add_argument("--out-root", default="/tmp/contactplan_datagen_bench")
    parser.add_argument("--keep", action="store_true", help="keep the dataset")
    args = parser.parse_args(argv)
    setup_run()
    row = run(args)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    path = RESULTS.with_suffix(".json")
    rows = json.loads(path.read_text()) if path.exists() else []
    rows.append(row)
    path.write_text(json.dumps(rows, indent=1))
    RESULTS.with_suffix(".md").write_text(_table(rows))
    with open(RESULTS.with_suffix(".csv"), "w", newline="") as handle:
        flat = [
            {**{k: v for k, v in r.items() if k not in ("spec", "meta", "failures", "cpu_s_per_draw_split")},
             **{f"cpu_s_per_draw_{k}": v for k, v in (r.get("cpu_s_per_draw_split") or {}).items()}}
            for r in rows
        ]
        names = list(dict.fromkeys(name for r in flat for name in r))
        writer = csv.DictWriter(handle, fieldnames=names)
        writer.writeheader()
        writer.writerows(flat)
    print(_table([row]))


if __name__ == "__main__":
    main()
