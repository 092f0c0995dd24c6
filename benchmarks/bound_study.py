"""How much of the optimality gap is the GCS relaxation's, exactly: the path bound.

For sliders whose mode graph has few source–target paths (the 3- and 4-face sliders:
130–270 paths on the default tree), the planner runs with ``path_bound_max_paths``: after
rounding it solves the convex restriction of *every* path, and the least restriction
cost P is the tightest lower bound the per-mode SDPs certify. With the relaxation's bound
L, the restriction R on the chosen path and the rounded cost C,

    L ≤ P ≤ R ≤ C,   1 + gap_L = (1 + GCS loss)(1 + path choice)(1 + SDP loss)

with GCS loss = (P − L)/L (what relaxing the path choice loses: exact, not measured on
the chosen path as in the rotation study), path choice = (R − P)/P (the cheapest
restriction is not the one that rounds best) and SDP loss = (C − R)/R. The gap against
P, (C − P)/P, is the plan's certified gap with the option on.

Writes ``benchmarks/results/bound_study.{json,csv,md,png}``.

Usage::

    python benchmarks/bound_study.py [--sliders box sugar_box triangle convex_4] [--limit 10] [--workers 2]
        [--config-json '{"build": {"localize": "all"}}']
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import statistics
import sys
import time
from pathlib import Path

from runinfo import add_instance_arguments, config_record, percent, planner_config, run_meta, save_figure, setup_run

HERE = Path(__file__).resolve().parent
SLIDERS = ["box", "sugar_box", "triangle", "convex_4"]
MAX_PATHS = 2000

log = logging.getLogger("bound_study")


def losses(entry: dict) -> dict:
    """The factors of the gap of one solved entry (see the module docstring)."""
    b = entry["bounds"]
    L, P, R, C = b["relaxation"], b["paths"], entry["restriction_cost"], entry["cost"]
    return {
        "relaxation_bound": L,
        "path_bound": P,
        "gap_relaxation": (C - L) / L,
        "gap_paths": (C - P) / P,
        "gcs_loss": (P - L) / L,
        "path_choice": (R - P) / P,
        "sdp_loss": (C - R) / R,
        "bound_time_s": entry["times"].get("certify", entry["times"].get("bound", float("nan"))),
        "total_s": entry["times"]["total"],
        "path_count": b.get("path_count"),
    }


def _mean(rows: list[dict], key: str) -> float:
    return statistics.fmean(r[key] for r in rows) if rows else float("nan")


def _median(rows: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in rows) if rows else float("nan")


def summarize(entries: list[dict]) -> list[dict]:
    rows = []
    for slider in dict.fromkeys(e["slider"] for e in entries):
        group = [e for e in entries if e["slider"] == slider]
        ok = [losses(e) for e in group if e["success"] and e.get("bounds", {}).get("paths") is not None]
        rows.append(
            {
                "slider": slider,
                "runs": len(group),
                "bounded": len(ok),
                "paths_median": _median(ok, "path_count"),
                "gap_relaxation_mean": _mean(ok, "gap_relaxation"),
                "gap_relaxation_max": max((r["gap_relaxation"] for r in ok), default=float("nan")),
                "gap_paths_mean": _mean(ok, "gap_paths"),
                "gap_paths_max": max((r["gap_paths"] for r in ok), default=float("nan")),
                "gcs_loss_mean": _mean(ok, "gcs_loss"),
                "gcs_loss_max": max((r["gcs_loss"] for r in ok), default=float("nan")),
                "path_choice_mean": _mean(ok, "path_choice"),
                "sdp_loss_mean": _mean(ok, "sdp_loss"),
                "bound_time_median_s": _median(ok, "bound_time_s"),
                "total_median_s": _median(ok, "total_s"),
            }
        )
    return rows


def markdown(rows: list[dict]) -> str:
    head = (
        "| slider | bounded / runs | paths (median) | gap vs relaxation: mean / max | gap vs path bound: mean / max "
        "| GCS loss (P − L)/L: mean / max | path choice (R − P)/P | SDP loss (C − R)/R | bound time median (s) | total median (s) |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['slider']} | {r['bounded']} / {r['runs']} | {r['paths_median']:.0f} "
        f"| {percent(r['gap_relaxation_mean'])} / {percent(r['gap_relaxation_max'])} | {percent(r['gap_paths_mean'])} / {percent(r['gap_paths_max'])} "
        f"| {percent(r['gcs_loss_mean'])} / {percent(r['gcs_loss_max'])} | {percent(r['path_choice_mean'])} | {percent(r['sdp_loss_mean'])} "
        f"| {r['bound_time_median_s']:.1f} | {r['total_median_s']:.1f} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def plot(entries: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [(e["slider"], losses(e)) for e in entries if e["success"] and e.get("bounds", {}).get("paths") is not None]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for slider in dict.fromkeys(s for s, _ in ok):
        pts = [r for s, r in ok if s == slider]
        axes[0].scatter([100 * r["gap_relaxation"] for r in pts], [100 * r["gap_paths"] for r in pts], s=22, alpha=0.7, label=slider)
    top = max([100 * r["gap_relaxation"] for _, r in ok] + [1.0])
    axes[0].plot([0, top], [0, top], color="0.6", lw=1)
    axes[0].set_xlabel("gap against the GCS relaxation's bound (%)")
    axes[0].set_ylabel("gap against the path bound (%)")
    axes[0].legend()
    sliders = list(dict.fromkeys(s for s, _ in ok))
    width = 0.25
    for k, (key, label) in enumerate((("gcs_loss", "GCS loss (P − L)/L"), ("path_choice", "path choice (R − P)/P"), ("sdp_loss", "SDP loss (C − R)/R"))):
        means = [100 * statistics.fmean(r[key] for s, r in ok if s == slider) for slider in sliders]
        axes[1].bar([i + (k - 1) * width for i in range(len(sliders))], means, width, label=label)
    axes[1].set_xticks(range(len(sliders)), sliders)
    axes[1].set_ylabel("mean loss (%)")
    axes[1].legend()
    for ax in axes:
        ax.grid(alpha=0.3)
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_instance_arguments(parser)
    parser.set_defaults(sliders=SLIDERS, limit=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tag", default="bound_study")
    parser.add_argument("--max-paths", type=int, default=MAX_PATHS, help="path_bound_max_paths of the planner")
    parser.add_argument("--config-json", default="{}", help="further PushingConfig overrides as JSON")
    args = parser.parse_args(argv if argv is not None else sys.argv[1:])
    setup_run()
    from contactplan.batch import run_batch

    overrides = {**json.loads(args.config_json), "path_bound_max_paths": args.max_paths}
    started = time.time()
    entries = run_batch(args.instances, None, planner_config(overrides), args.workers, False, args.sliders, args.limit)
    rows = summarize(entries)
    meta = run_meta(list(argv if argv is not None else sys.argv[1:]), args.workers, started)
    meta["config"] = config_record(overrides)
    results = HERE / "results"
    results.mkdir(exist_ok=True)
    stem = results / args.tag
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "summary": rows, "entries": entries}, indent=1, default=float))
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        writer = csv.writer(fh)
        keys = ["relaxation_bound", "path_bound", "gap_relaxation", "gap_paths", "gcs_loss", "path_choice", "sdp_loss", "bound_time_s", "total_s", "path_count"]
        writer.writerow(["index", "slider", "success", "restriction_cost", "cost"] + keys)
        for e in entries:
            extra = losses(e) if e["success"] and e.get("bounds", {}).get("paths") is not None else {}
            writer.writerow([e["index"], e["slider"], e["success"], e.get("restriction_cost"), e.get("cost")] + [extra.get(k) for k in keys])
    table = markdown(rows)
    stem.with_suffix(".md").write_text(
        f"Run {meta['date']}, {meta['machine']}, Python {meta['python']}, drake {meta['drake']}, "
        f"{args.workers} worker(s), overrides {overrides}, wall time {meta['wall_time_s']:.0f} s\n\n" + table
    )
    plot(entries, stem.with_suffix(".png"))
    log.info("results in %s.{json,csv,md,png}", stem)
    sys.stdout.write(table)
    return 0 if all(e["success"] for e in entries) else 1


if __name__ == "__main__":
    raise SystemExit(main())
