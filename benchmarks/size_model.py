"""Fit the size model of :mod:`contactplan.pushing.size`: memory and time from the counted graph.

For each case (a slider, a start pose, ``max_contacts``) a fresh process counts the graph
(:func:`~contactplan.pushing.size.estimate_size`), builds it and relaxes it (the build and
relax stages of the planner, default options otherwise) and records the counted size, the
built :class:`~contactplan.pushing.build.GraphSize`, the stage times and the process's peak
resident memory. Cases: regular N-gons of the box's area (``scaling_study.py``'s sliders and
first start pose) and the first public instance of the shipped sliders.

Fits, by least squares on the cases:
    memory_GB = m_0 + m_e · E + m_p · P          (linear),
    build + relax time_s = t_e · E + t_p · P     (linear, no intercept),
E the edges, P the PSD blocks solved; prints the coefficients, the worst ratio predicted /
measured of the coefficients in ``contactplan.pushing.size`` (the ones in use) and writes
``benchmarks/results/size_model.{json,md}``.

Usage::

    python benchmarks/size_model.py [--ngons 3 4 5 6 8 10 12 16] [--sliders box tee] [--workers 1]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from runinfo import DEFAULT_INSTANCES, Checkpoint, finish, run_in_workers, run_meta, setup_run

HERE = Path(__file__).resolve().parent
log = logging.getLogger("size_model")


def _problem(case: dict):
    from contactplan.pushing.config import ModelOptions, PushingConfig
    from contactplan.pushing.geometry import Slider, standard_slider
    from contactplan.pushing.problem import PushingProblem

    config = PushingConfig(model=ModelOptions(max_contacts=case.get("max_contacts")))
    if case["slider"].startswith("ngon_"):
        from scaling_study import regular_polygon

        slider = Slider.convex(case["slider"], regular_polygon(int(case["slider"][5:])))
    else:
        slider = standard_slider(case["slider"])
    return PushingProblem(slider, case["start"], [0.0, 0.0, 0.0], (-0.3, 0.0), None, config)


def run_one(case: dict) -> dict:
    """Count, build and relax one case in this (fresh) process; never raises."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import pydrake.common  # noqa: F401

    logging.getLogger("drake").setLevel(logging.WARNING)
    from contactplan.pushing.bounds import relax
    from contactplan.pushing.build import build
    from contactplan.pushing.size import estimate_size

    entry = dict(case, error=None)
    try:
        problem = _problem(case)
        cfg = problem.config
        estimate = estimate_size(problem)
        entry["estimate"] = estimate.to_json()
        built = build(problem, cfg.build)
        entry["built"] = built.size.to_json()
        entry["build_s"] = built.time_s
        entry["rss_after_build_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
        relaxed = relax(built, cfg.relax, cfg.solver, cfg.threads)
        entry["relax_s"] = relaxed.time_s
        entry["lower_bound"] = relaxed.lower_bound
    except Exception as exc:  # reported, never fatal
        entry["error"] = f"{type(exc).__name__}: {exc}"
    entry["peak_rss_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    return entry


def cases(ngons: list[int], sliders: list[str]) -> list[dict]:
    from scaling_study import start_poses

    out = [{"slider": f"ngon_{n}", "start": start_poses(n, 1, 0)[0]} for n in ngons]
    instances = json.loads(DEFAULT_INSTANCES.read_text())["instances"]
    for name in sliders:
        first = next(i for i in instances if i["slider"] == name)
        out.append({"slider": name, "start": first["start"]})
    return out


def fit(entries: list[dict]) -> dict:
    ok = [e for e in entries if e["error"] is None]
    E = np.array([e["estimate"]["edges"] for e in ok], float)
    P = np.array([e["estimate"]["psd_blocks"] for e in ok], float)
    mem = np.array([e["peak_rss_gb"] for e in ok])
    t = np.array([e["build_s"] + e["relax_s"] for e in ok])
    (m0, me, mp), *_ = np.linalg.lstsq(np.column_stack([np.ones_like(E), E, P]), mem, rcond=None)
    (te, tp), *_ = np.linalg.lstsq(np.column_stack([E, P]), t, rcond=None)
    return {"memory": {"base_gb": m0, "per_edge_gb": me, "per_psd_block_gb": mp},
            "time": {"per_edge_s": te, "per_psd_block_s": tp}, "cases": len(ok)}


def markdown(entries: list[dict]) -> str:
    from contactplan.pushing.size import predicted_memory_gb, predicted_time_s

    rows = ["| slider | K | vertices | edges | PSD blocks solved | count (s) | build (s) | relax (s) | peak memory (GB) | predicted GB | predicted s | ratio memory | ratio time |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for e in entries:
        if e["error"] is not None:
            rows.append(f"| {e['slider']} | | | | | | | | {e['peak_rss_gb']:.2f} | | | | error: {e['error'][:80]} |")
            continue
        est = e["estimate"]
        m, t = predicted_memory_gb(est["edges"], est["psd_blocks"]), predicted_time_s(est["edges"], est["psd_blocks"])
        took = e["build_s"] + e["relax_s"]
        rows.append(
            f"| {e['slider']} | {est['max_contacts']} | {est['vertices']} | {est['edges']} | {est['psd_blocks']} | {est['count_time_s']:.2f} "
            f"| {e['build_s']:.1f} | {e['relax_s']:.1f} | {e['peak_rss_gb']:.2f} | {m:.2f} | {t:.0f} | {m / e['peak_rss_gb']:.2f} | {t / took:.2f} |"
        )
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ngons", type=int, nargs="*", default=[3, 4, 5, 6, 8, 10, 12, 16])
    parser.add_argument("--sliders", nargs="*", default=["box", "sugar_box", "triangle", "convex_5", "tee"])
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--tag", default="size_model")
    args = parser.parse_args(argv)
    setup_run()
    started = time.time()
    todo = cases(args.ngons, args.sliders)
    partial = Checkpoint(args.out_dir / f"{args.tag}.partial.jsonl")
    entries = run_in_workers(
        run_one, [(c["slider"], (c,)) for c in todo], args.workers, partial, "size model",
        lambda task, exc: {"slider": task, "error": f"worker crashed: {exc!r}", "peak_rss_gb": float("nan")},
        lambda task, e: log.info("%s: %s", task, e.get("error") or f"build {e['build_s']:.1f} s, relax {e['relax_s']:.1f} s, {e['peak_rss_gb']:.2f} GB"),
    )
    entries.sort(key=lambda e: (e.get("estimate") or {}).get("edges", 0))
    fitted = fit(entries)
    meta = run_meta(argv, args.workers, started)
    stem = args.out_dir / args.tag
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "fit": fitted, "entries": entries}, indent=1, default=float))
    table = markdown(entries)
    stem.with_suffix(".md").write_text(
        f"# Size model: memory and time against the counted graph\n\nRun {meta['date']} on {meta['machine']}, "
        f"{args.workers} worker(s). Command: `{meta['command']}`\n\nBuild and relax stages only (default options); "
        "peak memory is the process's maximum resident set. Predicted: the coefficients of `contactplan.pushing.size`; "
        f"fitted on these cases: `{json.dumps(fitted)}`.\n\n" + table
    )
    return finish(partial, stem, table)


if __name__ == "__main__":
    raise SystemExit(main())
