"""How the planner scales with the number of slider faces N_F.

Sliders: regular N_F-gons, N_F = 3 … 10, with the area of the 0.2 m box (0.04 m²;
N_F = 4 is that box), vertices at angles π(2i + 1)/N_F. Start poses: drawn from a fixed
seed uniformly in the 0.6 m workspace with θ uniform in (−π, π), rejected if a vertex
leaves the workspace or the pusher start (−0.3, 0) is within R + 2 cm of the slider;
each N_F takes the first ``--limit`` accepted draws of the same random sequence. Goal:
the origin; the pusher starts and ends at (−0.3, 0).

Recorded per run: the planner's problem size (graph vertices and edges, PSD blocks and
relaxed variables of the face-mode relaxations) and stage times (build, relax, round),
and, from a separate build of the same graph, what the GCS relaxation really solves:
the degree of every face vertex and the *copies* of its SDP (Drake's relaxation imposes
a vertex's constraints on the perspective copy of its variables on every incident
edge): PSD copies = Σ_face blocks_f · deg(f), likewise relaxed variables.

Power laws y ≈ a·N_F^b are fitted by least squares on log y vs log N_F; relax time is
also fitted against the problem size (t ≈ a·size^c). Writes
``benchmarks/results/scaling_study.{json,csv,md,png}``.

Usage::

    python benchmarks/scaling_study.py [--faces 3 4 5 6 7 8 9 10] [--limit 3] [--workers 2] [--seed 0]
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

from runinfo import Checkpoint, config_record, finish, planner_config, run_in_workers, run_meta, save_figure, setup_run, source_drift, source_fingerprint

HERE = Path(__file__).resolve().parent
BOX_AREA_M2 = 0.04
PUSHER_START = (-0.3, 0.0)
CLEARANCE_M = 0.02
STAGES = ("build", "relax", "round", "total")
SIZES = ("vertices", "edges", "psd_blocks", "relaxed_variables", "psd_block_copies", "relaxed_variable_copies")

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
    """Face-vertex degrees and SDP copies of the whole tree of ``problem`` (its branches hold
    the same vertices once each, with their own copies of the routes)."""
    from contactplan.pushing.build import build_tree
    from contactplan.pushing.regions import region_adjacency

    built = build_tree(problem)
    mg = built.graph
    degree = {f: 0 for f in mg.relaxations}
    for u, v in mg.graph.edges:
        for endpoint in (u, v):
            if endpoint in degree:
                degree[endpoint] += 1
    copies = {f: mg.graph.program_copies(f) for f in mg.relaxations}
    face_edges = sum(1 for u, v in mg.graph.edges if u in degree or v in degree)
    return {
        "num_face_vertices": len(degree),
        "num_regions": len(problem.regions),
        "region_adjacent_pairs": len(region_adjacency(list(problem.regions))),
        "face_degree_mean": statistics.fmean(degree.values()) if degree else 0.0,
        "face_edges": face_edges,
        "psd_block_copies": sum(mg.relaxations[f].num_psd_blocks * n for f, n in copies.items()),
        "relaxed_variable_copies": sum(mg.relaxations[f].num_variables * n for f, n in copies.items()),
        "graph_size": built.size.to_json(),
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
            modes=[m for m in plan.modes if m.startswith("face")],
        )
    except Exception as exc:  # reported, never fatal
        entry.update(error=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc())
    entry["wall_s"] = time.perf_counter() - wall - entry.get("count_build_s", 0.0)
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
    if key in ("psd_block_copies", "relaxed_variable_copies"):
        return entry.get(key)
    return (entry.get("problem_size") or entry.get("graph_size") or {}).get(key)


def fits(entries: list[dict]) -> dict:
    """Times over the successful runs; sizes (deterministic) over every run that built its graph."""
    ok = [e for e in entries if e["success"]]
    built = [e for e in entries if value(e, "vertices") is not None]
    out = {f"{k}_vs_faces": fit_power_law([e["num_faces"] for e in ok], [value(e, k) for e in ok]) for k in STAGES}
    out.update({f"{k}_vs_faces": fit_power_law([e["num_faces"] for e in built], [value(e, k) for e in built]) for k in SIZES})
    for size in ("edges", "psd_block_copies", "relaxed_variable_copies"):
        out[f"relax_vs_{size}"] = fit_power_law([value(e, size) for e in ok], [value(e, "relax") for e in ok])
    return out


def per_faces(entries: list[dict]) -> list[dict]:
    rows = []
    for n in sorted({e["num_faces"] for e in entries}):
        group = [e for e in entries if e["num_faces"] == n]
        ok = [e for e in group if e["success"]]
        counted = [e for e in group if "num_regions" in e]
        first = counted[0] if counted else {}
        n_r = first.get("num_regions", n)
        row = {
            "num_faces": n,
            "runs": len(group),
            "success": len(ok),
            "num_regions": n_r,
            "region_adjacent_pairs": first.get("region_adjacent_pairs"),
            "face_degree_mean": first.get("face_degree_mean"),
            "num_face_vertices": first.get("num_face_vertices"),
            "wall_median_s": statistics.median([e["wall_s"] for e in group if "wall_s" in e]) if group else float("nan"),
        }
        for key in SIZES:
            values = [value(e, key) for e in counted]
            row[key] = statistics.median(values) if values else None
        for stage in STAGES:
            values = [value(e, stage) for e in ok]
            row[f"{stage}_median_s"] = statistics.median(values) if values else float("nan")
        row["gap_median"] = statistics.median([e["gap"] for e in ok]) if ok else float("nan")
        rows.append(row)
    return rows


def markdown(rows: list[dict], fit: dict) -> str:
    head = (
        "| N_F | ok / runs | N_R | adjacent region pairs | vertices"
        " | edges | face vertices | face degree | PSD blocks | PSD copies in GCS | relaxed vars | relaxed-var copies "
        "| build (s) | relax (s) | round (s) | wall incl. failures (s) | gap median |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['num_faces']} | {r['success']}/{r['runs']} | {r['num_regions']} | {r['region_adjacent_pairs']} "
        f"| {r['vertices']}"
        f" | {r['edges']} | {r['num_face_vertices']} | {r['face_degree_mean']:.1f} | {r['psd_blocks']} "
        f"| {r['psd_block_copies']} | {r['relaxed_variables']} | {r['relaxed_variable_copies']} "
        f"| {r['build_median_s']:.2f} | {r['relax_median_s']:.2f} | {r['round_median_s']:.2f} | {r['wall_median_s']:.1f} "
        f"| {100 * r['gap_median']:.1f} % |"
        for r in rows
    ]
    fit_lines = ["| quantity | exponent b | a | R² | points |", "|---|---|---|---|---|"]
    for key, f in fit.items():
        fit_lines.append(f"| {key} | {f['b']:.2f} | {f['a']:.3g} | {f['r2']:.3f} | {f['points']} |")
    return head + "\n".join(lines) + "\n\nPower-law fits y ≈ a·x^b (least squares on log–log; times: successful runs, sizes: all runs):\n\n" + "\n".join(fit_lines) + "\n"


def explanation(rows: list[dict], fit: dict) -> str:
    """Why the relax-time exponent is not 2, with the measured numbers filled in."""
    b = {k: fit[k]["b"] for k in fit}
    adj = ", ".join(f"{r['num_faces']}: {r['region_adjacent_pairs']}" for r in rows)
    faces = ", ".join(f"{r['num_faces']}: {r['num_face_vertices']}" for r in rows)
    counting = f"""*Counting the graph* (the tree of contact histories). With K contacts there are
Σ_k N_F (N_F − 1)^(k−1) contact histories (K = 2: N_F²), each with a final face vertex and,
below K, a going one, so the face vertices grow like N_F^K (measured: {faces}); each carries its
SDP on its single outgoing edge, so the PSD blocks solved grow the same way. Every going and
final vertex also owns a trie of region vertices over the routes round the slider, and the
routes multiply because the regions in front of the faces of a regular polygon overlap for all
but nearly opposite faces (adjacent region pairs, measured: {adj}). Fitted exponents: vertices
{b['vertices_vs_faces']:.2f}, edges {b['edges_vs_faces']:.2f}."""
    return f"""
## Why the exponent is not 2

{counting}
Drake's GCS relaxation imposes a vertex's constraints on the perspective copy of its
variables on *every incident edge* (a vertex of the tree: on its outgoing edges only), so the
SDP actually solved contains Σ_f blocks_f · copies(f) PSD blocks — exponent {b['psd_block_copies_vs_faces']:.2f} in N_F — where the vertex-level count
(``psd_blocks`` in ``Plan.stats``) has exponent {b['psd_blocks_vs_faces']:.2f}. The free-motion vertices
and the edges add linear and second-order-cone constraints on top (edges: exponent
{b['edges_vs_faces']:.2f}).

*Interior-point cost.* Every Clarabel iteration factorizes a KKT system whose dimension is the
number of variables plus constraints of all these copies, so the cost per iteration grows
super-linearly in the size. Measured relax time vs size: t ∝ edges^{b['relax_vs_edges']:.2f},
t ∝ (PSD copies)^{b['relax_vs_psd_block_copies']:.2f}, t ∝ (relaxed-variable copies)^{b['relax_vs_relaxed_variable_copies']:.2f}.
Together: relax time ∝ N_F^{b['relax_vs_faces']:.2f} over this range, not N_F²: "O(N_F²)" counts
modes, not the size of the program the relaxation of this graph solves. The time fits use
the successful runs only (see the R² and point counts above); runs whose relaxation failed
count in the wall-time column.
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
        (axes[0], ("build", "relax", "round"), "time (s)"),
        (axes[1], ("vertices", "edges", "psd_blocks", "psd_block_copies", "relaxed_variable_copies"), "count"),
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


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--faces", type=int, nargs="*", default=list(range(3, 11)), help="values of N_F")
    parser.add_argument("--limit", type=int, default=5, help="start poses per N_F")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--tag", default="scaling_study")
    parser.add_argument("--config-json", default="{}", help="PushingConfig overrides as JSON")
    args = parser.parse_args(argv)
    setup_run()
    started = time.time()
    overrides = json.loads(args.config_json)
    config = config_record(overrides)
    tasks = [(n, k, pose) for n in args.faces for k, pose in enumerate(start_poses(n, args.limit, args.seed))]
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
                 t.get("relax", float("nan")), entry.get("graph_size", {}).get("edges"))

    partial = Checkpoint(args.out_dir / f"{args.tag}.partial.jsonl")
    jobs = [(task, (*task, overrides)) for task in tasks]
    entries = run_in_workers(run_one, jobs, args.workers, partial, "scaling study", crashed, report)
    entries.sort(key=lambda e: (e["num_faces"], e["pose_index"]))
    rows, fit = per_faces(entries), fits(entries)
    meta = run_meta(argv, args.workers, started)
    drift = source_drift(meta, entries)
    meta.update(config_overrides=overrides, config=config, faces=args.faces, poses_per_face_count=args.limit, seed=args.seed, slider_area_m2=BOX_AREA_M2)
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    stem = out / args.tag
    stem.with_suffix(".json").write_text(
        json.dumps({"meta": meta, "per_faces": rows, "fits": fit, "entries": entries}, indent=1, default=float)
    )
    cols = ["num_faces", "pose_index", "success", "vertices", "edges", "psd_blocks", "relaxed_variables",
            "psd_block_copies", "relaxed_variable_copies", "face_degree_mean", "num_regions", "region_adjacent_pairs",
            "build", "relax", "round", "total", "gap", "error"]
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
