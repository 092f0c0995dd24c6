"""Planner vs contact-implicit trajectory optimization baseline on the same instances.

For every instance of the instance file (default: the 120 public instances) runs

* the GCS planner (``PushingPlanner().plan``), and
* the baseline (``contactplan.baselines.contact_implicit.solve_baseline``: N knots, complementarity
  contact, SNOPT with IPOPT fallback from a straight-line guess),

each in its own worker process, re-checks both plans with the independent checker and
evaluates both with the same *fair cost* computed from the knots alone (the two
programs' own objectives are defined differently and cannot be compared):

    J_sq  = Σ_k [ mean_j ‖V_j(k+1) − V_j(k)‖² + ‖P(k+1) − P(k)‖² ]      (m²)
    J_len = Σ_k [ mean_j ‖V_j(k+1) − V_j(k)‖  + ‖P(k+1) − P(k)‖  ]      (m)

V_j the slider outline vertices and P the pusher centre in the world frame. J_sq is the
squared-displacement form of the planners' costs, but it shrinks like 1/(number of
knots) when a motion is split into more knots, so it favours the plan with more knots;
J_len (mean vertex path length + pusher path length) does not depend on how a motion is
split, and is the headline comparison. A success is solver success AND a plan that
passes the checker (the planner only returns checked plans; it is re-checked here).

Writes ``benchmarks/results/baseline_study.{json,csv,md,png}`` (override with --out-dir
and --tag) and the plans to ``benchmarks/out/baseline_study/``.

Usage::

    python benchmarks/baseline_study.py [--sliders box tee] [--limit N] [--workers 2]
        [--knots 25] [--instances FILE]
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

from contactplan.baselines.metrics import fair_cost

HERE = Path(__file__).resolve().parent
METHODS = ("planner", "baseline")

log = logging.getLogger("baseline_study")


# ---------------------------------------------------------------------- workers


def run_one(method: str, instance, description, knots: int, plan_dir: str | None, overrides: dict | None = None) -> dict:
    """Plan one instance with ``method``; never raises (failures are reported)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import pydrake.common  # noqa: F401  (configures the "drake" logger; quiet it after)

    logging.getLogger("drake").setLevel(logging.WARNING)
    from contactplan.pushing.instances import resolve_slider
    from contactplan.pushing.checker import check_plan
    from contactplan.pushing.problem import PushingProblem

    entry = {
        "index": instance.index,
        "slider": instance.slider_name,
        "method": method,
        "start": instance.start,
        "success": False,
        "solver_success": False,
        "status": None,
        "solver": None,
        "own_cost": None,
        "checker_violations": None,
        "fair": None,
        "times": None,
        "error": None,
        "source_sha1": source_fingerprint(),
    }
    started = time.perf_counter()
    try:
        slider = resolve_slider(instance.slider_name, description)
        problem = PushingProblem(
            slider, instance.start, instance.goal, instance.pusher_start, instance.pusher_goal, planner_config(overrides)
        )
        if method == "planner":
            from contactplan.pushing.planner import PushingPlanner

            plan = PushingPlanner().plan(problem)
            document = plan.document
            entry.update(solver_success=True, status="solved", own_cost=plan.cost, lower_bound=plan.lower_bound,
                         gap=plan.gap, solver=plan.stats.get("nlp_solver"))
            entry["times"] = dict(plan.stats["times"])
        else:
            from contactplan.baselines.contact_implicit import BaselineOptions, solve_baseline

            result = solve_baseline(problem, BaselineOptions(num_knots=knots))
            document = result.document
            entry.update(
                solver_success=result.solver_success,
                status=result.status,
                solver=result.solver,
                own_cost=result.cost if result.solver_success else None,
                attempts=[list(a) for a in result.attempts],
                snopt_success=result.solver == "snopt" and result.success,
            )
            entry["times"] = dict(result.times)
        violations = check_plan(document)
        entry["checker_violations"] = len(violations)
        entry["first_violation"] = violations[0].message if violations else None
        entry["success"] = bool(entry["solver_success"] and not violations)
        entry["fair"] = fair_cost(document) if entry["success"] else None
        entry["modes"] = [m for m in document.get("modes", []) if m.startswith("face")]
        if plan_dir is not None:
            path = Path(plan_dir) / f"{instance.index:03d}_{instance.slider_name}_{method}.json"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(document, indent=1, default=float))
    except Exception as exc:  # reported, never fatal: a failure is a data point
        entry.update(error=f"{type(exc).__name__}: {exc}", status=getattr(exc, "status", None) or "error")
        log.debug("%s", traceback.format_exc())
    if entry["times"] is None:
        entry["times"] = {"total": time.perf_counter() - started}
    return entry


# ---------------------------------------------------------------------- summary


def _median(values):
    values = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(values) if values else float("nan")


def summarize(entries: list[dict]) -> list[dict]:
    """One row per slider and one for all instances."""
    by = {(e["index"], e["method"]): e for e in entries}
    sliders = list(dict.fromkeys(e["slider"] for e in entries))
    rows = []
    for group in sliders + ["all"]:
        idx = sorted({e["index"] for e in entries if group == "all" or e["slider"] == group})
        pl = [by[(i, "planner")] for i in idx if (i, "planner") in by]
        bl = [by[(i, "baseline")] for i in idx if (i, "baseline") in by]
        both = [i for i in idx if by.get((i, "planner"), {}).get("success") and by.get((i, "baseline"), {}).get("success")]
        ratio_len = [by[(i, "baseline")]["fair"]["length"] / by[(i, "planner")]["fair"]["length"] for i in both]
        ratio_sq = [by[(i, "baseline")]["fair"]["squared"] / by[(i, "planner")]["fair"]["squared"] for i in both]
        rows.append(
            {
                "slider": group,
                "instances": len(idx),
                "planner_success": sum(e["success"] for e in pl),
                "baseline_success": sum(e["success"] for e in bl),
                "baseline_snopt_success": sum(bool(e.get("snopt_success")) for e in bl),
                "baseline_solver_success": sum(e["solver_success"] for e in bl),
                "both": len(both),
                "ratio_length_median": _median(ratio_len),
                "ratio_length_min": min(ratio_len, default=float("nan")),
                "ratio_length_max": max(ratio_len, default=float("nan")),
                "ratio_squared_median": _median(ratio_sq),
                "baseline_better_length": sum(r < 1 for r in ratio_len),
                "planner_time_median_s": _median([e["times"].get("total") for e in pl if e["success"]]),
                "baseline_time_median_s": _median([e["times"].get("total") for e in bl if e["success"]]),
                "baseline_time_median_all_s": _median([e["times"].get("total") for e in bl]),
            }
        )
    return rows


def _pct(k: int, n: int) -> str:
    return f"{k}/{n} ({100 * k / n:.0f} %)" if n else "0/0"


def markdown_table(rows: list[dict]) -> str:
    head = (
        "| slider | planner ok | baseline ok | baseline ok, SNOPT alone | both | "
        "J_len ratio baseline/planner: median [min, max] | J_sq ratio median | baseline cheaper (J_len) | "
        "planner time median (s) | baseline time median ok / all (s) |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        n = r["instances"]
        lines.append(
            f"| {r['slider']} | {_pct(r['planner_success'], n)} | {_pct(r['baseline_success'], n)} "
            f"| {_pct(r['baseline_snopt_success'], n)} | {r['both']} "
            f"| {r['ratio_length_median']:.3f} [{r['ratio_length_min']:.3f}, {r['ratio_length_max']:.3f}] "
            f"| {r['ratio_squared_median']:.3f} | {r['baseline_better_length']}/{r['both']} "
            f"| {r['planner_time_median_s']:.1f} | {r['baseline_time_median_s']:.1f} / {r['baseline_time_median_all_s']:.1f} |"
        )
    return head + "\n".join(lines) + "\n"


def plot(entries: list[dict], rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = {(e["index"], e["method"]): e for e in entries}
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    sliders = [r for r in rows if r["slider"] != "all"]
    x = np.arange(len(sliders))
    for off, key, label in ((-0.2, "planner_success", "planner (GCS)"), (0.2, "baseline_success", "baseline (SNOPT/IPOPT)")):
        axes[0].bar(x + off, [100 * r[key] / max(r["instances"], 1) for r in sliders], 0.4, label=label)
    axes[0].set_xticks(x, [r["slider"] for r in sliders], rotation=30)
    axes[0].set_ylabel("success rate (%)")
    axes[0].set_title("solver success and checker-valid plan")
    axes[0].set_ylim(0, 125)
    axes[0].legend(loc="upper center", ncol=2, fontsize=8)
    for slider in dict.fromkeys(e["slider"] for e in entries):
        pts = [
            (by[(i, "planner")]["fair"]["length"], by[(i, "baseline")]["fair"]["length"])
            for (i, m), e in by.items()
            if m == "planner" and e["slider"] == slider and e["success"] and by.get((i, "baseline"), {}).get("success")
        ]
        if pts:
            axes[1].scatter(*zip(*pts), label=slider, s=18)
    lim = axes[1].get_xlim()
    axes[1].plot(lim, lim, "k--", lw=0.8)
    axes[1].set_xlabel("planner J_len (m)")
    axes[1].set_ylabel("baseline J_len (m)")
    axes[1].set_title("fair cost on instances both solve")
    axes[1].legend(fontsize=7)
    for method in METHODS:
        times = [e["times"]["total"] for e in entries if e["method"] == method]
        if times:
            axes[2].hist(times, bins=20, alpha=0.6, label=method)
    axes[2].set_xlabel("wall-clock time per instance (s)")
    axes[2].set_title("time (all runs)")
    axes[2].legend()
    for ax in axes:
        ax.grid(alpha=0.3)
    save_figure(fig, path)


def write_csv(path: Path, entries: list[dict]) -> None:
    cols = ["index", "slider", "method", "success", "solver_success", "solver", "status", "checker_violations",
            "own_cost", "fair_length_m", "fair_squared_m2", "build_s", "relax_s", "round_s", "solve_s", "total_s", "error"]
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(cols)
        for e in entries:
            t, f = e.get("times") or {}, e.get("fair") or {}
            writer.writerow([e["index"], e["slider"], e["method"], e["success"], e["solver_success"], e.get("solver"),
                             e.get("status"), e.get("checker_violations"), e.get("own_cost"), f.get("length"),
                             f.get("squared"), t.get("build"), t.get("relax"), t.get("round"), t.get("solve"),
                             t.get("total"), (e.get("error") or "").splitlines()[0] if e.get("error") else None])


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_instance_arguments(parser)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--knots", type=int, default=25, help="knot points N of the baseline")
    parser.add_argument("--methods", nargs="*", default=list(METHODS), choices=METHODS)
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--tag", default="baseline_study", help="file stem of the results")
    parser.add_argument("--no-plans", action="store_true", help="do not write the plan files")
    parser.add_argument("--config-json", default="{}", help='PushingConfig overrides as JSON, e.g. \'{"build": {"localize": "none"}}\'')
    args = parser.parse_args(argv)
    setup_run()
    logging.getLogger("drake").setLevel(logging.ERROR)
    started = time.time()
    overrides = json.loads(args.config_json)
    config = config_record(overrides)
    descriptions, instances = selected_instances(args)
    plan_dir = None if args.no_plans else str(HERE / "out" / args.tag)
    tasks = [(m, inst) for inst in instances for m in args.methods]
    log.info("%d instances × %s = %d runs on %d worker(s)", len(instances), args.methods, len(tasks), args.workers)

    def crashed(task, exc):
        m, inst = task
        return {"index": inst.index, "slider": inst.slider_name, "method": m, "success": False,
                "solver_success": False, "status": "crashed", "error": repr(exc), "times": {}, "fair": None}

    def report(task, entry):
        m, inst = task
        fair = entry.get("fair") or {}
        log.info("instance %3d %-9s %-8s %s (%s) J_len %s in %.1f s", inst.index, inst.slider_name, m,
                 "ok" if entry["success"] else "FAILED", entry.get("status"),
                 f"{fair['length']:.3f} m" if fair else "-", (entry.get("times") or {}).get("total", float("nan")))

    partial = Checkpoint(args.out_dir / f"{args.tag}.partial.jsonl")
    jobs = [((m, inst), (m, inst, descriptions.get(inst.slider_name), args.knots, plan_dir, overrides)) for m, inst in tasks]
    entries = run_in_workers(run_one, jobs, args.workers, partial, "baseline study", crashed, report)
    entries.sort(key=lambda e: (e["index"], e["method"]))
    rows = summarize(entries)
    meta = run_meta(argv, args.workers, started)
    drift = source_drift(meta, entries)
    meta.update(instances=str(args.instances), baseline_knots=args.knots, limit=args.limit, sliders=args.sliders,
                config_overrides=overrides, config=config)
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    stem = out / args.tag
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "summary": rows, "entries": entries}, indent=1, default=float))
    write_csv(stem.with_suffix(".csv"), entries)
    table = markdown_table(rows)
    notes = (
        "\n**Definitions.** Success = solver success AND the plan passes `check_plan`. Fair costs from the knots "
        "(world frame, metres): J_len = Σ_k mean_j ‖ΔV_j‖ + ‖ΔP‖ (mean slider-vertex path length + pusher path "
        "length), J_sq = Σ_k mean_j ‖ΔV_j‖² + ‖ΔP‖². J_sq decreases like 1/K when a motion is split into K knots, "
        f"so it favours the plan with more knots (baseline: {args.knots} knots; planner: 3 knots per contact, "
        "free-motion steps per region); J_len is independent of the knot count and is the headline. Ratios are "
        "over instances both methods solve. Baseline = contact-implicit trajectory optimization "
        "(`contactplan.baselines.contact_implicit`), SNOPT from a straight-line guess, IPOPT as fallback ('SNOPT alone' "
        "counts the successes without the fallback).\n"
    )
    stem.with_suffix(".md").write_text(
        f"# Baseline study\n\nRun {meta['date']} on {meta['machine']}, drake {meta['drake']}, "
        f"{args.workers} worker(s), wall time {meta['wall_time_s']:.0f} s; planner "
        f"overrides {overrides}.\n\nCommand: `{meta['command']}`\n\n" + drift
        + table + notes
    )
    plot(entries, rows, stem.with_suffix(".png"))
    return finish(partial, stem, table)


if __name__ == "__main__":
    raise SystemExit(main())
