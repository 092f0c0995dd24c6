"""Tightness of the planner vs the rotation the push has to achieve.

Box slider (0.2 m), goal at the origin with θ = 0, pusher starting and ending at
(−0.3, 0). Start orientations |Δθ| = θ_start − 0 on ``--steps`` equally spaced values in
[0, π]; for each, start positions from ``TRANSLATIONS`` (the first is the origin: a pure
in-place rotation, where the start position equals the goal position); the sign of
θ_start alternates with the translation (+, −, +, −) so both directions are covered.

Per run it records the lower bound of the GCS relaxation L, the cost of the convex
restriction on the chosen path R (``Plan.stats["restriction_cost"]``), the rounded cost C
and the tightness stats (worst quadratic-equality violation per family at the
restriction's read-back point and the largest eigenvalue ratio λ₂/λ₁ of the moment
blocks), and separates the two losses of the optimality gap:

* GCS loss = (R − L)/L: lost by relaxing the path choice (flows instead of one path);
* SDP loss = (C − R)/R: lost by relaxing the non-convex dynamics of the path's modes
  (the spectrahedra); C ≥ R because the restriction is a relaxation of the NLP on that path.

(1 + gap) = (1 + GCS loss)(1 + SDP loss). With ``--config-json '{"path_bound_max_paths": N}'``
the planner also solves the restriction of every path (the path bound P, L ≤ P ≤ R), and the
GCS loss splits further into (P − L)/L, what the relaxed path choice itself loses, and
(R − P)/P, the price of rounding a path other than the cheapest restriction. A loss is NaN when its denominator is ~0 (the
trivial in-place case Δθ = 0 at the origin, which has nothing to push). Writes
``benchmarks/results/rotation_study.{json,csv,md,png}``.

Usage::

    python benchmarks/rotation_study.py [--steps 8] [--limit 4] [--workers 2]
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

import numpy as np

from runinfo import Checkpoint, config_record, finish, percent, planner_config, run_in_workers, run_meta, save_figure, setup_run, source_drift, source_fingerprint

HERE = Path(__file__).resolve().parent
TRANSLATIONS = ((0.0, 0.0), (-0.1, 0.05), (0.1, -0.1), (0.05, 0.12))
"""Start positions (m); the first is the goal position (pure rotation in place)."""
PUSHER = (-0.3, 0.0)
_TINY = 1e-9

log = logging.getLogger("rotation_study")


def instances(steps: int, limit: int | None) -> list[dict]:
    """(Δθ, translation) grid of the module docstring."""
    kept = TRANSLATIONS[: limit or len(TRANSLATIONS)]
    out = []
    for step, dtheta in enumerate(np.linspace(0.0, math.pi, steps)):
        for t, (x, y) in enumerate(kept):
            sign = 1.0 if t % 2 == 0 else -1.0
            out.append({"step": step, "dtheta": float(dtheta), "translation_index": t, "start": [x, y, sign * float(dtheta)]})
    return out


def loss(numerator: float, denominator: float) -> float:
    """(numerator − denominator)/denominator; NaN if the denominator is ~0 or NaN."""
    if not (math.isfinite(denominator) and abs(denominator) > _TINY):
        return float("nan")
    return (numerator - denominator) / denominator


def run_one(spec: dict, slider_name: str, overrides: dict | None = None) -> dict:
    """Plan one instance; never raises (failures are reported)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import pydrake.common  # noqa: F401  (configures the "drake" logger; quiet it after)

    logging.getLogger("drake").setLevel(logging.WARNING)
    from contactplan.pushing.checker import check_plan
    from contactplan.pushing.geometry import standard_slider
    from contactplan.pushing.planner import PushingPlanner
    from contactplan.pushing.problem import PushingProblem

    entry = dict(spec, slider=slider_name, success=False, error=None, source_sha1=source_fingerprint())
    try:
        problem = PushingProblem(standard_slider(slider_name), spec["start"], [0.0, 0.0, 0.0], PUSHER, None, planner_config(overrides))
        plan = PushingPlanner().plan(problem)
        stats = plan.stats
        bounds = stats["bounds"]
        lb, restriction, cost = float(bounds["relaxation"]), float(stats["restriction_cost"]), plan.cost
        path_bound = bounds.get("paths")
        path_bound = float(path_bound) if path_bound is not None and math.isfinite(path_bound) else float("nan")
        violations = stats["tightness"]["equality_violation"]
        entry.update(
            success=not check_plan(plan.document),
            lower_bound=lb,
            path_bound=path_bound,
            restriction_cost=restriction,
            cost=cost,
            gap=loss(cost, lb),
            gap_path_bound=loss(cost, path_bound),
            gcs_loss=loss(restriction, lb),
            gcs_loss_exact=loss(path_bound, lb),
            path_choice=loss(restriction, path_bound),
            sdp_loss=loss(cost, restriction),
            max_eigenvalue_ratio=float(stats["tightness"]["max_eigenvalue_ratio"]),
            equality_violation=dict(violations),
            max_equality_violation=max(violations.values(), default=0.0),
            times=dict(stats["times"]),
            modes=[m for m in plan.modes if m.startswith("face")],
        )
    except Exception as exc:  # reported, never fatal
        entry.update(error=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc())
    return entry


def _median(values) -> float:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(values) if values else float("nan")


def is_trivial(entry: dict) -> bool:
    """Start pose = goal pose (Δθ = 0 in place): nothing to push, left out of the statistics."""
    return entry["dtheta"] == 0.0 and entry["translation_index"] == 0


def trends(entries: list[dict]) -> dict:
    """Spearman rank correlation of each loss with |Δθ| (non-trivial successful runs)."""
    from scipy.stats import spearmanr

    out = {}
    for key in ("gcs_loss", "gcs_loss_exact", "path_choice", "sdp_loss", "gap", "max_equality_violation"):
        pts = [(e["dtheta"], e[key]) for e in entries if e["success"] and not is_trivial(e) and math.isfinite(e.get(key, math.nan))]
        if len(pts) >= 3:
            rho, p_value = spearmanr(*zip(*pts))
            out[key] = {"spearman_rho": float(rho), "p_value": float(p_value), "points": len(pts)}
    return out


def summarize(entries: list[dict]) -> list[dict]:
    rows = []
    for step in sorted({e["step"] for e in entries}):
        group = [e for e in entries if e["step"] == step]
        in_place = next((e for e in group if e["success"] and e["translation_index"] == 0 and not is_trivial(e)), None)
        ok = [e for e in group if e["success"] and not is_trivial(e)]
        rows.append(
            {
                "dtheta": group[0]["dtheta"],
                "runs": sum(not is_trivial(e) for e in group),
                "success": len(ok),
                "lower_bound_median": _median([e["lower_bound"] for e in ok]),
                "restriction_median": _median([e["restriction_cost"] for e in ok]),
                "cost_median": _median([e["cost"] for e in ok]),
                "gap_median": _median([e["gap"] for e in ok]),
                "gcs_loss_median": _median([e["gcs_loss"] for e in ok]),
                "sdp_loss_median": _median([e["sdp_loss"] for e in ok]),
                "path_bound_median": _median([e["path_bound"] for e in ok]),
                "gap_path_bound_median": _median([e["gap_path_bound"] for e in ok]),
                "gcs_loss_exact_median": _median([e["gcs_loss_exact"] for e in ok]),
                "path_choice_median": _median([e["path_choice"] for e in ok]),
                "gcs_loss_max": max((e["gcs_loss"] for e in ok if math.isfinite(e["gcs_loss"])), default=float("nan")),
                "sdp_loss_max": max((e["sdp_loss"] for e in ok if math.isfinite(e["sdp_loss"])), default=float("nan")),
                "in_place_gcs_loss": in_place["gcs_loss"] if in_place else float("nan"),
                "in_place_sdp_loss": in_place["sdp_loss"] if in_place else float("nan"),
                "max_equality_violation": max((e["max_equality_violation"] for e in ok), default=float("nan")),
                "max_eigenvalue_ratio": max((e["max_eigenvalue_ratio"] for e in ok), default=float("nan")),
                "total_median_s": _median([e["times"]["total"] for e in ok]),
            }
        )
    return rows


def markdown(rows: list[dict]) -> str:
    head = (
        "| Δθ (rad) | ok / runs | lower bound | restriction | cost | gap | GCS loss median (max) "
        "| SDP loss median (max) | in place: GCS / SDP loss | path bound P | gap vs P | (P − L)/L | (R − P)/P "
        "| worst eq. violation | max λ₂/λ₁ | time median (s) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['dtheta']:.3f} | {r['success']}/{r['runs']} | {r['lower_bound_median']:.3f} | {r['restriction_median']:.3f} "
        f"| {r['cost_median']:.3f} | {percent(r['gap_median'])} | {percent(r['gcs_loss_median'])} ({percent(r['gcs_loss_max'])}) "
        f"| {percent(r['sdp_loss_median'])} ({percent(r['sdp_loss_max'])}) "
        f"| {percent(r['in_place_gcs_loss'])} / {percent(r['in_place_sdp_loss'])} "
        f"| {r['path_bound_median']:.3f} | {percent(r['gap_path_bound_median'])} | {percent(r['gcs_loss_exact_median'])} "
        f"| {percent(r['path_choice_median'])} "
        f"| {r['max_equality_violation']:.2e} | {r['max_eigenvalue_ratio']:.2e} | {r['total_median_s']:.1f} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def plot(entries: list[dict], rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [e for e in entries if e["success"] and not is_trivial(e)]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    series = (
        ("gcs_loss", "GCS loss on the chosen path (R − L)/L", "o"),
        ("gcs_loss_exact", "GCS loss against all paths (P − L)/L", "^"),
        ("sdp_loss", "SDP loss (C − R)/R", "s"),
    )
    for key, label, marker in series:
        pts = [(e["dtheta"], 100 * e[key]) for e in ok if math.isfinite(e.get(key, math.nan))]
        line = axes[0].scatter(*zip(*pts), marker=marker, s=20, alpha=0.6, label=label) if pts else None
        med = [(r["dtheta"], 100 * r[f"{key}_median"]) for r in rows if math.isfinite(r[f"{key}_median"])]
        if med and line is not None:
            axes[0].plot(*zip(*med), color=line.get_facecolor()[0], lw=1.2)
    in_place = [(e["dtheta"], 100 * e["gcs_loss"], 100 * e["sdp_loss"]) for e in ok if e["translation_index"] == 0]
    if in_place:
        x, g, s = zip(*in_place)
        axes[0].scatter(x, g, marker="x", color="k", s=30, label="in place (GCS)")
        axes[0].scatter(x, s, marker="+", color="k", s=40, label="in place (SDP)")
    axes[0].set_xlabel("|Δθ| between start and goal (rad)")
    axes[0].set_ylabel("loss (%)")
    axes[0].set_title("where the optimality gap comes from (lines: medians)")
    axes[0].legend(fontsize=8)
    pts = [(e["dtheta"], max(e["max_equality_violation"], 1e-12)) for e in ok]
    if pts:
        axes[1].scatter(*zip(*pts), s=20, label="worst quadratic-equality violation")
    pts = [(e["dtheta"], max(e["max_eigenvalue_ratio"], 1e-12)) for e in ok]
    if pts:
        axes[1].scatter(*zip(*pts), s=20, marker="s", label="max λ₂/λ₁ of the moment blocks")
    axes[1].set_yscale("log")
    axes[1].set_xlabel("|Δθ| (rad)")
    axes[1].set_title("tightness of the restriction on the chosen path")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=8, help="values of |Δθ| in [0, π]")
    parser.add_argument("--limit", type=int, default=None, help=f"translations per Δθ (default all {len(TRANSLATIONS)})")
    parser.add_argument("--slider", default="box")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--tag", default="rotation_study")
    parser.add_argument("--config-json", default="{}", help='PushingConfig overrides as JSON, e.g. \'{"build": {"localize": "none"}}\'')
    args = parser.parse_args(argv)
    setup_run()
    started = time.time()
    overrides = json.loads(args.config_json)
    config = config_record(overrides)
    specs = instances(args.steps, args.limit)
    log.info("%d runs on %d worker(s)", len(specs), args.workers)

    def crashed(spec, exc):
        return dict(spec, slider=args.slider, success=False, error=f"worker crashed: {exc!r}")

    def report(spec, entry):
        if entry["success"]:
            log.info("Δθ %.3f start %s: L %.3f R %.3f C %.3f, GCS loss %s, SDP loss %s", entry["dtheta"], entry["start"],
                     entry["lower_bound"], entry["restriction_cost"], entry["cost"], percent(entry["gcs_loss"]), percent(entry["sdp_loss"]))
        else:
            log.warning("Δθ %.3f start %s FAILED: %s", entry["dtheta"], entry["start"], entry["error"])

    partial = Checkpoint(args.out_dir / f"{args.tag}.partial.jsonl")
    jobs = [(spec, (spec, args.slider, overrides)) for spec in specs]
    entries = run_in_workers(run_one, jobs, args.workers, partial, "rotation study", crashed, report)
    entries.sort(key=lambda e: (e["step"], e["translation_index"]))
    rows, trend = summarize(entries), trends(entries)
    meta = run_meta(argv, args.workers, started)
    drift = source_drift(meta, entries)
    meta.update(config_overrides=overrides, config=config, slider=args.slider, steps=args.steps, translations=list(TRANSLATIONS[: args.limit or len(TRANSLATIONS)]))
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    stem = out / args.tag
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "summary": rows, "trends": trend, "entries": entries}, indent=1, default=float))
    cols = ["step", "dtheta", "translation_index", "start", "success", "lower_bound", "path_bound", "restriction_cost", "cost",
            "gap", "gap_path_bound", "gcs_loss", "gcs_loss_exact", "path_choice", "sdp_loss", "max_equality_violation", "max_eigenvalue_ratio", "modes", "error"]
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(cols + ["total_s"])
        for e in entries:
            writer.writerow([e.get(c) for c in cols] + [(e.get("times") or {}).get("total")])
    table = markdown(rows)
    stem.with_suffix(".md").write_text(
        f"# Tightness vs rotation ({args.slider})\n\nRun {meta['date']} on {meta['machine']}, drake {meta['drake']}, "
        f"{args.workers} worker(s), wall time {meta['wall_time_s']:.0f} s; "
        f"overrides {overrides}.\n\nCommand: `{meta['command']}`\n\n" + drift
        + f"Start positions {meta['translations']} (the first = the goal position: rotation in place), θ_start = ±|Δθ|, "
        "goal (0, 0, 0). L = GCS relaxation (lower bound), R = convex restriction on the chosen path, C = rounded "
        "(NLP-polished) cost, P = least restriction cost over every source–target path (the path bound, when "
        "`path_bound_max_paths` is set; L ≤ P ≤ R ≤ C). GCS loss = (R − L)/L, SDP loss = (C − R)/R; (P − L)/L is the "
        "exact loss of the relaxed path choice and (R − P)/P that of choosing a path that rounds well; medians and maxima over the "
        "translations; the trivial case Δθ = 0 in place (start = goal, nothing to push) is left out of them.\n\n"
        + table
        + "\nSpearman rank correlation with |Δθ| (non-trivial runs): "
        + "; ".join(f"{k}: ρ = {v['spearman_rho']:.2f} (p = {v['p_value']:.2g}, n = {v['points']})" for k, v in trend.items())
        + "\n"
    )
    plot(entries, rows, stem.with_suffix(".png"))
    return finish(partial, stem, table)


if __name__ == "__main__":
    raise SystemExit(main())
