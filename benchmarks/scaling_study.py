"""How the planner scales with the number of slider faces N_F.

Sliders: regular N_F-gons, N_F = 3 … 12, with the area of the 0.2 m box (0.04 m²;
N_F = 4 is that box), vertices at angles π(2i + 1)/N_F. Start poses: drawn from a fixed
seed uniformly in the 0.6 m workspace with θ uniform in (−π, π), rejected if a vertex
leaves the workspace or the pusher start (−0.3, 0) is within R + 2 cm of the slider;
each N_F takes the first ``--limit`` accepted draws of the same random sequence. Goal:
the origin; the pusher starts and ends at (−0.3, 0).

Recorded per run: the graph's size counted before building (:mod:`contactplan.pushing.size`:
vertices, edges, PSD blocks solved, predicted memory and time) and as built (``Plan.stats``),
the stage times, the process's peak resident memory, the plan's bound, cost and gap and what
the certificate states (max contacts, contact margin, knots per contact, constant cost per
contact, bound kind). A run refused by the size limits is recorded with the refusal.

Power laws y ≈ a·N_F^b are fitted by least squares on log y vs log N_F; relax time is
also fitted against the problem size (t ≈ a·size^c). Writes
``benchmarks/results/scaling_study.{json,csv,md,png}``.

Usage::

    python benchmarks/scaling_study.py [--faces 3 4 5 6 7 8 9 10 11 12] [--limit 5] [--workers 1] [--seed 0] [--append]
    python benchmarks/scaling_study.py --faces 10 12 --write-instances FILE   # the same problems for compare_configs.py
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import os
import resource
import statistics
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from runinfo import Checkpoint, config_record, finish, planner_config, run_in_workers, run_meta, save_figure, setup_run, source_drift, source_fingerprint

HERE = Path(__file__).resolve().parent
BOX_AREA_M2 = 0.04
PUSHER_START = (-0.3, 0.0)
CLEARANCE_M = 0.02
STAGES = ("build", "relax", "round", "refine", "total")
SIZES = ("vertices", "edges", "psd_blocks", "relaxed_variables", "psd_block_copies")

log = logging.getLogger("scaling_study")


def regular_polygon(num_faces: int, area: float = BOX_AREA_M2) -> np.ndarray:
    """Vertices (CCW) of the regular polygon of ``area`` with vertices at π(2i+1)/N."""
    radius = math.sqrt(2 * area / (num_faces * math.sin(2 * math.pi / num_faces)))
    angles = math.pi * (2 * np.arange(num_faces) + 1) / num_faces
    return np.column_stack([radius * np.cos(angles), radius * np.sin(angles)])


def ngon_slider(num_faces: int):
    from contactplan.pushing.geometry import Slider

    return Slider.convex(f"ngon_{num_faces}", regular_polygon(num_faces))


def start_poses(num_faces: int, count: int, seed: int, max_draws: int = 100_000) -> list[list[float]]:
    """The first ``count`` accepted draws (module docstring) of the seeded sequence."""
    from contactplan.errors import InputError
    from contactplan.pushing.problem import PushingProblem

    slider = ngon_slider(num_faces)
    rng = np.random.default_rng(seed)
    half = 0.3
    poses = []
    for _ in range(max_draws):
        pose = [float(rng.uniform(-half, half)), float(rng.uniform(-half, half)), float(rng.uniform(-math.pi, math.pi))]
        if len(poses) == count:
            break
        if np.any(np.abs(slider.vertices_world(np.array(pose))) > half):
            continue
        p_SP = PushingProblem.pusher_in_slider_frame(np.array(pose), np.array(PUSHER_START))
        if slider.distance(p_SP) < 0.015 + CLEARANCE_M:
            continue
        try:
            PushingProblem(slider, pose, [0.0, 0.0, 0.0], PUSHER_START)
        except InputError:
            continue
        poses.append(pose)
    return poses


def graph_counts(problem) -> dict:
    """Regions, their adjacency and the size estimate of ``problem``'s graph (nothing built)."""
    from contactplan.pushing.regions import region_adjacency
    from contactplan.pushing.size import estimate_size

    return {
        "num_regions": len(problem.regions),
        "region_adjacent_pairs": len(region_adjacency(list(problem.regions))),
        "estimate": estimate_size(problem).to_json(),
    }


def certificate_class(document: dict) -> dict:
    """What the plan's lower bound covers and its kind (from ``plan.json``'s certificate)."""
    cert = document.get("certificate") or {}
    cls = cert.get("problem_class") or {}
    return {
        "max_contacts": cls.get("max_contacts"),
        "contact_margin_m": cls.get("contact_margin_m"),
        "knots_per_contact": cls.get("knots_per_contact"),
        "contact_cost": (cls.get("cost_weights") or {}).get("contact_cost"),
        "bound_kind": cert.get("bound_kind"),
        "gap_variable": cert.get("gap_variable"),
    }


def run_one(num_faces: int, pose_index: int, pose: list[float], overrides: dict | None = None) -> dict:
    """Plan one instance; never raises (a failure is reported)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import pydrake.common  # noqa: F401  (configures the "drake" logger; quiet it after)

    logging.getLogger("drake").setLevel(logging.WARNING)
    from contactplan.pushing.checker import check_plan
    from contactplan.pushing.planner import PushingPlanner
    from contactplan.pushing.problem import PushingProblem

    entry = {"num_faces": num_faces, "pose_index": pose_index, "start": pose, "success": False, "error": None,
             "source_sha1": source_fingerprint()}
    wall = time.perf_counter()
    try:
        problem = PushingProblem(ngon_slider(num_faces), pose, [0.0, 0.0, 0.0], PUSHER_START, None, planner_config(overrides))
        started = time.perf_counter()
        entry.update(graph_counts(problem))
        entry["count_build_s"] = time.perf_counter() - started
        plan = PushingPlanner().plan(problem)
        stats = plan.stats
        entry.update(
            success=not check_plan(plan.document),
            times=dict(stats["times"]),
            problem_size=dict(stats["problem_size"]),
            lower_bound=plan.lower_bound,
            cost=plan.cost,
            gap=plan.gap,
            certificate=certificate_class(plan.document),
            modes=[m for m in plan.modes if m.startswith("face")],
        )
    except Exception as exc:  # reported, never fatal
        entry.update(error=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc())
    entry["wall_s"] = time.perf_counter() - wall - entry.get("count_build_s", 0.0)
    entry["peak_rss_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    return entry


def fit_power_law(x, y) -> dict:
    """Least squares on log y = log a + b log x; returns a, b, R² and the point count."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    x, y = np.log(x[keep]), np.log(y[keep])
    if len(x) < 2 or np.ptp(x) == 0:
        return {"a": float("nan"), "b": float("nan"), "r2": float("nan"), "points": int(len(x))}
    A = np.column_stack([np.ones_like(x), x])
    (log_a, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    residual = y - A @ np.array([log_a, b])
    total = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residual**2)) / total if total > 0 else float("nan")
    return {"a": float(math.exp(log_a)), "b": float(b), "r2": r2, "points": int(len(x))}


def value(entry: dict, key: str) -> float | None:
    if key in STAGES:
        return (entry.get("times") or {}).get(key)
    if key in ("psd_block_copies", "edges", "vertices") and not entry.get("problem_size"):
        estimate = entry.get("estimate") or {}
        return estimate.get({"psd_block_copies": "psd_blocks"}.get(key, key))
    return (entry.get("problem_size") or {}).get(key)


def fits(entries: list[dict]) -> dict:
    """Times over the successful runs; sizes (deterministic) over every run that built its graph."""
    ok = [e for e in entries if e["success"]]
    built = [e for e in entries if value(e, "vertices") is not None]
    out = {f"{k}_vs_faces": fit_power_law([e["num_faces"] for e in ok], [value(e, k) for e in ok]) for k in STAGES}
    out.update({f"{k}_vs_faces": fit_power_law([e["num_faces"] for e in built], [value(e, k) for e in built]) for k in SIZES})
    for size in ("edges", "psd_block_copies"):
        out[f"relax_vs_{size}"] = fit_power_law([value(e, size) for e in ok], [value(e, "relax") for e in ok])
    return out


def per_faces(entries: list[dict]) -> list[dict]:
    rows = []
    for n in sorted({e["num_faces"] for e in entries}):
        group = [e for e in entries if e["num_faces"] == n]
        ok = [e for e in group if e["success"]]
        counted = [e for e in group if "num_regions" in e]
        first = counted[0] if counted else {}
        certificates = [e["certificate"] for e in ok]
        row = {
            "num_faces": n,
            "runs": len(group),
            "success": len(ok),
            "num_regions": first.get("num_regions", n),
            "region_adjacent_pairs": first.get("region_adjacent_pairs"),
            "max_contacts": (first.get("estimate") or {}).get("max_contacts"),
            "wall_median_s": statistics.median([e["wall_s"] for e in group if "wall_s" in e]) if group else float("nan"),
            "peak_rss_max_gb": max((e.get("peak_rss_gb", 0.0) for e in group), default=float("nan")),
            "bound_kinds": sorted({c["bound_kind"] for c in certificates if c.get("bound_kind")}),
            "contact_margin_m": certificates[0]["contact_margin_m"] if certificates else None,
            "knots_per_contact": certificates[0]["knots_per_contact"] if certificates else None,
            "contact_cost": certificates[0]["contact_cost"] if certificates else None,
        }
        for key in SIZES:
            values = [value(e, key) for e in group if value(e, key) is not None]
            row[key] = statistics.median(values) if values else None
        for stage in STAGES:
            values = [value(e, stage) for e in ok]
            row[f"{stage}_median_s"] = statistics.median(values) if values else float("nan")
        row["gap_median"] = statistics.median([e["gap"] for e in ok]) if ok else float("nan")
        row["gap_mean"] = statistics.fmean([e["gap"] for e in ok]) if ok else float("nan")
        variable = [e["certificate"]["gap_variable"] for e in ok if e["certificate"].get("gap_variable") is not None]
        row["gap_variable_mean"] = statistics.fmean(variable) if variable else float("nan")
        rows.append(row)
    return rows


def markdown(rows: list[dict], fit: dict) -> str:
    head = (
        "| N_F | ok / runs | K (max contacts) | N_R | adjacent region pairs | vertices | edges | PSD blocks solved "
        "| build (s) | relax (s) | round (s) | refine (s) | end to end (s) | wall incl. failures (s) | peak memory (GB) "
        "| gap median | gap mean | gap w/o constant, mean | bound kind |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['num_faces']} | {r['success']}/{r['runs']} | {r['max_contacts']} | {r['num_regions']} | {r['region_adjacent_pairs']} "
        f"| {r['vertices']} | {r['edges']} | {r['psd_block_copies']} "
        f"| {r['build_median_s']:.2f} | {r['relax_median_s']:.2f} | {r['round_median_s']:.2f} | {r['refine_median_s']:.2f} | {r['total_median_s']:.1f} "
        f"| {r['wall_median_s']:.1f} | {r['peak_rss_max_gb']:.2f} "
        f"| {100 * r['gap_median']:.1f} % | {100 * r['gap_mean']:.1f} % | {100 * r['gap_variable_mean']:.1f} % | {', '.join(r['bound_kinds'])} |"
        for r in rows
    ]
    fit_lines = ["| quantity | exponent b | a | R² | points |", "|---|---|---|---|---|"]
    for key, f in fit.items():
        fit_lines.append(f"| {key} | {f['b']:.2f} | {f['a']:.3g} | {f['r2']:.3f} | {f['points']} |")
    return head + "\n".join(lines) + "\n\nPower-law fits y ≈ a·x^b (least squares on log–log; times: successful runs, sizes: all runs):\n\n" + "\n".join(fit_lines) + "\n"


def explanation(rows: list[dict], fit: dict) -> str:
    """What the gaps certify, and the exponents, with the measured numbers filled in."""
    b = {k: fit[k]["b"] for k in fit}
    first = next((r for r in rows if r["contact_margin_m"] is not None), None)
    if first is None:
        return ""
    ks = ", ".join(f"{r['num_faces']}: {r['max_contacts']}" for r in rows)
    return f"""
**What the gaps certify.** Each gap is (cost − lb)/lb of the plan against the bound of its
certificate: plans of at most K sticking contacts (K per N_F: {ks}; the automatic K is the
largest ≤ 3 with at most 128 contact histories), the contact point {first['contact_margin_m']} m
from the face ends, {first['knots_per_contact']} knots per contact, routes at most 1 region longer
than the shortest, constant cost {first['contact_cost']} per contact included (the column "w/o
constant" removes it from both), bound kind as in the last column (`dual`: the relaxation's dual
objective corrected for its residuals). The gaps at different N_F certify different problem
classes where K differs. The certificate covers the polygon, not a disc it approximates.

Fitted exponents in N_F: relax time {b['relax_vs_faces']:.2f}, end to end {b['total_vs_faces']:.2f},
edges {b['edges_vs_faces']:.2f}, PSD blocks solved {b['psd_block_copies_vs_faces']:.2f}; relax time vs
edges {b['relax_vs_edges']:.2f}, vs PSD blocks solved {b['relax_vs_psd_block_copies']:.2f}.
"""


def plot(entries: list[dict], fit: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    ok = [e for e in entries if e["success"]]
    faces = np.array(sorted({e["num_faces"] for e in entries}), float)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, keys, ylabel in (
        (axes[0], ("build", "relax", "round", "refine", "total"), "time (s)"),
        (axes[1], ("vertices", "edges", "psd_blocks", "psd_block_copies"), "count"),
    ):
        for key in keys:
            pts = [(e["num_faces"], value(e, key)) for e in (ok if key in STAGES else entries) if value(e, key)]
            if not pts:
                continue
            line = ax.scatter(*zip(*pts), s=16, label=f"{key}: b = {fit[f'{key}_vs_faces']['b']:.2f}")
            f = fit[f"{key}_vs_faces"]
            if math.isfinite(f["b"]):
                ax.plot(faces, f["a"] * faces ** f["b"], color=line.get_facecolor()[0], lw=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(faces, [str(int(n)) for n in faces])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("number of faces N_F")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    axes[0].set_title("stage times vs N_F (fit a·N_F^b)")
    axes[1].set_title("graph and SDP size vs N_F")
    save_figure(fig, path)


def write_instances(path: Path, faces: list[int], limit: int, seed: int) -> None:
    """The study's problems as an instance file (:func:`contactplan.pushing.instances.load_instances`)."""
    instances = [
        {"slider": f"ngon_{n}", "start": pose, "goal": [0.0, 0.0, 0.0], "pusher_start": list(PUSHER_START), "pusher_goal": list(PUSHER_START)}
        for n in faces for pose in start_poses(n, limit, seed)
    ]
    sliders = {f"ngon_{n}": regular_polygon(n).tolist() for n in faces}
    protocol = f"scaling_study.py: regular N_F-gons of {BOX_AREA_M2} m², N_F in {faces}, the first {limit} accepted start poses of seed {seed}"
    path.write_text(json.dumps({"protocol": protocol, "seed": seed, "sliders": sliders, "instances": instances}, indent=1))
    log.info("wrote %d instances to %s", len(instances), path)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--faces", type=int, nargs="*", default=list(range(3, 13)), help="values of N_F")
    parser.add_argument("--limit", type=int, default=5, help="start poses per N_F")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--tag", default="scaling_study")
    parser.add_argument("--config-json", default="{}", help="PushingConfig overrides as JSON")
    parser.add_argument("--append", action="store_true",
                        help="keep the runs already in the results file (run the study in chunks of N_F values)")
    parser.add_argument("--write-instances", type=Path, default=None, metavar="FILE",
                        help="write the selected problems as an instance file (sliders ngon_N) and exit, for a paired "
                             "run of two versions with compare_configs.py --instances FILE")
    args = parser.parse_args(argv)
    if args.write_instances is not None:
        write_instances(args.write_instances, args.faces, args.limit, args.seed)
        return 0
    setup_run()
    started = time.time()
    overrides = json.loads(args.config_json)
    config = config_record(overrides)
    kept = []
    if args.append and (args.out_dir / f"{args.tag}.json").exists():
        kept = json.loads((args.out_dir / f"{args.tag}.json").read_text())["entries"]
    done = {(e["num_faces"], e["pose_index"]) for e in kept}
    tasks = [(n, k, pose) for n in args.faces for k, pose in enumerate(start_poses(n, args.limit, args.seed)) if (n, k) not in done]
    # Largest first, so the long runs overlap with the short ones.
    tasks.sort(key=lambda t: -t[0])
    log.info("%d runs (N_F in %s, %d poses each) on %d worker(s)", len(tasks), args.faces, args.limit, args.workers)

    def crashed(task, exc):
        n, k, pose = task
        return {"num_faces": n, "pose_index": k, "start": pose, "success": False, "error": f"worker crashed: {exc!r}"}

    def report(task, entry):
        n, k, _ = task
        t = entry.get("times") or {}
        log.info("N_F=%2d pose %d: %s, relax %.1f s, %s edges", n, k, "ok" if entry["success"] else f"FAILED ({entry['error']})",
                 t.get("relax", float("nan")), (entry.get("estimate") or {}).get("edges"))

    partial = Checkpoint(args.out_dir / f"{args.tag}.partial.jsonl")
    jobs = [(task, (*task, overrides)) for task in tasks]
    entries = kept + run_in_workers(run_one, jobs, args.workers, partial, "scaling study", crashed, report)
    entries.sort(key=lambda e: (e["num_faces"], e["pose_index"]))
    rows, fit = per_faces(entries), fits(entries)
    meta = run_meta(argv, args.workers, started)
    drift = source_drift(meta, entries)
    faces = sorted({e["num_faces"] for e in entries})
    meta.update(config_overrides=overrides, config=config, faces=faces, poses_per_face_count=args.limit, seed=args.seed, slider_area_m2=BOX_AREA_M2)
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    stem = out / args.tag
    stem.with_suffix(".json").write_text(
        json.dumps({"meta": meta, "per_faces": rows, "fits": fit, "entries": entries}, indent=1, default=float)
    )
    cols = ["num_faces", "pose_index", "success", "vertices", "edges", "psd_blocks", "relaxed_variables",
            "psd_block_copies", "num_regions", "region_adjacent_pairs", "build", "relax", "round", "total", "wall_s",
            "peak_rss_gb", "gap", "error"]
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(cols)
        for e in entries:
            row = []
            for c in cols:
                if c in STAGES or c in SIZES:
                    row.append(value(e, c))
                else:
                    row.append(e.get(c))
            writer.writerow(row)
    table = markdown(rows, fit)
    stem.with_suffix(".md").write_text(
        f"# Scaling study: planner vs number of faces\n\nRun {meta['date']} on {meta['machine']}, drake "
        f"{meta['drake']}, {args.workers} worker(s), wall time {meta['wall_time_s']:.0f} s.\n\n"
        f"Command: `{meta['command']}`\n\n" + drift + f"Overrides {overrides}. Regular N_F-gons of area {BOX_AREA_M2} m², {args.limit} start pose(s) each "
        f"(seed {args.seed}), goal at the origin, pusher (−0.3, 0). Sizes are medians over the runs; times medians "
        "over the successful runs.\n\n" + table + explanation(rows, fit)
    )
    plot(entries, fit, stem.with_suffix(".png"))
    return finish(partial, stem, table)


if __name__ == "__main__":
    raise SystemExit(main())
