"""Benchmark the pushing planner on an instance file (default: the 120 public instances).

Runs every instance in its own process, re-checks every written plan with the
independent checker, and writes

* ``benchmarks/results/pushing_<tag>.json`` -- one entry per instance (machine-readable),
* ``benchmarks/results/pushing_<tag>.csv``  -- the same, flat,
* ``benchmarks/results/pushing_<tag>.md``   -- the per-slider table,
* ``benchmarks/results/pushing_<tag>.png``  -- time and gap per slider.

Usage::

    python benchmarks/pushing_benchmark.py [--instances FILE] [--sliders box tee]
        [--limit N] [--workers 2] [--tag default] [--config-json '{"round": {"num_paths": 5}}']
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import platform
import statistics
import time
from pathlib import Path

from runinfo import add_instance_arguments, gap_variable, planner_config, save_figure

HERE = Path(__file__).resolve().parent


def _median(values):
    return statistics.median(values) if values else float("nan")


def summarize(entries: list[dict]) -> list[dict]:
    """Per-slider statistics (success, time and gap medians/max, checker result)."""
    rows = []
    for slider in dict.fromkeys(e["slider"] for e in entries):
        group = [e for e in entries if e["slider"] == slider]
        ok = [e for e in group if e["success"]]
        stage = {s: [e["times"].get(s, 0.0) for e in ok] for s in ("build", "relax", "round", "refine", "total")}
        gaps = [e["gap"] for e in ok]
        variable = [g for g in (gap_variable(e) for e in ok) if g is not None]
        rows.append(
            {
                "slider": slider,
                "instances": len(group),
                "success": len(ok),
                "checker_ok": sum(e.get("checker_violations") == 0 for e in ok),
                **{f"{s}_median_s": _median(v) for s, v in stage.items()},
                **{f"{s}_max_s": max(v, default=float("nan")) for s, v in stage.items()},
                "gap_median": _median(gaps),
                "gap_mean": statistics.fmean(gaps) if gaps else float("nan"),
                "gap_max": max(gaps, default=float("nan")),
                "gap_variable_median": _median(variable),
                "gap_variable_mean": statistics.fmean(variable) if variable else float("nan"),
                "gap_variable_max": max(variable, default=float("nan")),
                "peak_memory_max_mb": max((e.get("peak_memory_mb", 0) for e in group), default=0.0),
            }
        )
    return rows


def markdown_table(rows: list[dict]) -> str:
    head = (
        "| slider | ok / n | checker ok | relax median / max (s) | round median / max (s) "
        "| total median / max (s) | gap median / mean / max | gap without C·n: median / mean / max | peak RSS max (MB) |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['slider']} | {r['success']} / {r['instances']} | {r['checker_ok']} "
        f"| {r['relax_median_s']:.2f} / {r['relax_max_s']:.2f} | {r['round_median_s']:.2f} / {r['round_max_s']:.2f} "
        f"| {r['total_median_s']:.2f} / {r['total_max_s']:.2f} "
        f"| {100 * r['gap_median']:.1f} % / {100 * r['gap_mean']:.1f} % / {100 * r['gap_max']:.1f} % "
        f"| {100 * r['gap_variable_median']:.1f} % / {100 * r['gap_variable_mean']:.1f} % / {100 * r['gap_variable_max']:.1f} % "
        f"| {r['peak_memory_max_mb']:.0f} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def plot(entries: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sliders = list(dict.fromkeys(e["slider"] for e in entries))
    ok = {s: [e for e in entries if e["slider"] == s and e["success"]] for s in sliders}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].boxplot([[e["times"]["total"] for e in ok[s]] or [float("nan")] for s in sliders], tick_labels=sliders)
    axes[0].set_ylabel("end-to-end time (s)")
    axes[0].set_yscale("log")
    axes[0].set_title("planning time per instance")
    axes[1].boxplot([[100 * e["gap"] for e in ok[s]] or [float("nan")] for s in sliders], tick_labels=sliders)
    axes[1].set_ylabel("optimality gap bound (%)")
    axes[1].set_title("(cost − lower bound) / lower bound")
    for ax in axes:
        ax.grid(alpha=0.3)
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_instance_arguments(parser)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--tag", default="default")
    parser.add_argument("--config-json", default="{}", help='PushingConfig overrides as JSON, e.g. \'{"round": {"num_paths": 15}}\'')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")

    import importlib.metadata

    from contactplan.batch import run_batch
    from contactplan.pushing.checker import check_plan_file

    overrides = json.loads(args.config_json)
    out = HERE / "out" / args.tag
    started = time.time()
    entries = run_batch(args.instances, out, planner_config(overrides), args.workers, False, args.sliders, args.limit)
    for e in entries:
        if e["success"]:
            e["checker_violations"] = len(check_plan_file(out / e["plan"]))
        e["gap_variable"] = gap_variable(e)
    rows = summarize(entries)
    results = HERE / "results"
    results.mkdir(exist_ok=True)
    meta = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "wall_time_s": time.time() - started,
        "machine": f"{platform.machine()}, {__import__('os').cpu_count()} cores, Python {platform.python_version()}",
        "drake": importlib.metadata.version("drake"),
        "workers": args.workers,
        "config_overrides": overrides,
        "command": "python benchmarks/pushing_benchmark.py " + " ".join(argv or __import__("sys").argv[1:]),
    }
    (results / f"pushing_{args.tag}.json").write_text(json.dumps({"meta": meta, "summary": rows, "entries": entries}, indent=1))
    flat = ["index", "slider", "success", "lower_bound", "restriction_cost", "cost", "gap", "gap_variable", "status", "checker_violations"]
    with open(results / f"pushing_{args.tag}.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(flat + ["build_s", "relax_s", "round_s", "total_s", "peak_memory_mb"])
        for e in entries:
            t = e.get("times") or {}
            writer.writerow([e.get(k) for k in flat] + [t.get(s) for s in ("build", "relax", "round", "total")] + [e.get("peak_memory_mb")])
    table = markdown_table(rows)
    (results / f"pushing_{args.tag}.md").write_text(
        f"Run {meta['date']}, {meta['machine']}, drake {meta['drake']}, {args.workers} worker(s), "
        f"overrides {overrides}, wall time {meta['wall_time_s']:.0f} s\n\n" + table
    )
    plot(entries, results / f"pushing_{args.tag}.png")
    logging.getLogger(__name__).warning("results in %s", results)
    print(table)
    return 0 if all(e["success"] and e.get("checker_violations") == 0 for e in entries) else 1


if __name__ == "__main__":
    raise SystemExit(main())
