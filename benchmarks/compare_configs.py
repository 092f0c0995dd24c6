"""Two planner configurations, or two versions of the planner, side by side on the same
instances (a paired A/B benchmark).

Every instance is planned with configuration A and with configuration B, each run in a
fresh worker process (with ``--a-src`` / ``--b-src``, a fresh interpreter importing
``contactplan`` from that source tree, e.g. a worktree of an older commit; the overrides are
then in that tree's own configuration vocabulary), the two runs of an instance queued next to each other (A first on
even instances, B first on odd ones), so that a load change on the machine hits both
configurations alike. Every plan is re-checked from its file by the independent checker.
Besides each configuration's per-slider table (as in ``pushing_benchmark.py``) it reports
per-instance *ratios* B / A — end-to-end time, lower bound, cost — and their medians, which
are what a noisy shared machine can still compare.

Writes ``benchmarks/results/<tag>.{json,csv,md,png}``; plans go to ``benchmarks/out/<tag>/``.

Usage::

    python benchmarks/compare_configs.py --b-json '{"round": {"num_paths": 15}}' \\
        [--a-json '{}'] [--names paths5 paths15] [--sliders box tee] [--limit N] \\
        [--workers 1] [--tag compare_paths15] [--instances FILE] [--first K]
    python benchmarks/compare_configs.py --a-src ../base/src --b-json '{}' --names old new --tag compare_versions
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

from pushing_benchmark import markdown_table, summarize
from runinfo import (
    Checkpoint,
    add_instance_arguments,
    config_record,
    finish,
    gap_variable,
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
log = logging.getLogger("compare_configs")


def run_one(name: str, overrides: dict, instance, description, out_dir: Path, threads: int, src: str | None = None) -> dict:
    """Plan ``instance`` with configuration ``name`` (in a worker process) and check the plan;
    with ``src``, in a fresh interpreter that imports ``contactplan`` from that tree."""
    if src is not None:
        return _run_in_tree(src, name, overrides, instance, description, out_dir)
    logging.getLogger("drake").setLevel(logging.WARNING)
    from contactplan.batch import plan_instance
    from contactplan.pushing.checker import check_plan_file

    config = planner_config(overrides)
    if config.threads > threads:
        config = replace(config, threads=threads)
    folder = out_dir / name
    entry = plan_instance(instance, description, config, folder, media=False)
    if entry["success"]:
        entry["checker_violations"] = len(check_plan_file(folder / entry["plan"]))
    entry["config"] = name
    entry["source_sha1"] = source_fingerprint()
    entry["contactplan_path"] = str(Path(__import__("contactplan").__file__).parent)
    return entry


_TREE_WORKER = """
import dataclasses, json, logging, sys
from pathlib import Path
logging.getLogger("drake").setLevel(logging.WARNING)
request = json.loads(sys.argv[1])
from contactplan.batch import plan_instance
from contactplan.pushing.checker import check_plan_file
from contactplan.pushing.config import PushingConfig
from contactplan.pushing.instances import Instance

def apply(obj, values):
    return dataclasses.replace(obj, **{
        k: apply(getattr(obj, k), v) if dataclasses.is_dataclass(getattr(obj, k)) and isinstance(v, dict) else v
        for k, v in values.items()})

folder = Path(request["folder"])
entry = plan_instance(Instance(**request["instance"]), request["description"], apply(PushingConfig(), request["overrides"]), folder, False)
if entry["success"]:
    entry["checker_violations"] = len(check_plan_file(folder / entry["plan"]))
import contactplan
entry["contactplan_path"] = str(Path(contactplan.__file__).parent)
Path(request["result"]).write_text(json.dumps(entry, default=float))
"""


def _run_in_tree(src: str, name: str, overrides: dict, instance, description, out_dir: Path) -> dict:
    """:func:`run_one` in a child interpreter with ``src`` first on its path."""
    import dataclasses
    import subprocess
    import tempfile

    folder = out_dir / name
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / "entry.json"
        request = {"instance": dataclasses.asdict(instance), "description": description, "overrides": overrides,
                   "folder": str(folder), "result": str(result)}
        env = dict(os.environ, PYTHONPATH=str(Path(src).resolve()), OPENBLAS_NUM_THREADS="1")
        child = subprocess.run([sys.executable, "-c", _TREE_WORKER, json.dumps(request)], env=env, check=False)
        if child.returncode != 0 or not result.exists():
            raise RuntimeError(f"the planner of {src} exited with {child.returncode}")
        entry = json.loads(result.read_text())
    entry["config"] = name
    entry["source_sha1"] = _tree_fingerprint(src)
    return entry


def _tree_fingerprint(src: str) -> str:
    """SHA-1 of the ``contactplan`` sources under ``src``."""
    import hashlib

    digest, root = hashlib.sha1(), Path(src) / "contactplan"
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def _valid(entry: dict | None) -> bool:
    return bool(entry and entry["success"] and entry.get("checker_violations") == 0)


def pairs(entries: list[dict], names: tuple[str, str]) -> list[dict]:
    """One row per instance: both configurations' results and the ratios B / A."""
    a, b = names
    by_key = {(e["index"], e["config"]): e for e in entries}
    rows = []
    for index in sorted({e["index"] for e in entries}):
        ea, eb = by_key.get((index, a)), by_key.get((index, b))
        row = {"index": index, "slider": (ea or eb)["slider"]}
        for name, e in ((a, ea), (b, eb)):
            ok = _valid(e)
            row[f"{name}_valid"] = ok
            row[f"{name}_lower_bound"] = e["lower_bound"] if ok else None
            row[f"{name}_cost"] = e["cost"] if ok else None
            row[f"{name}_gap"] = e["gap"] if ok else None
            row[f"{name}_gap_variable"] = gap_variable(e) if ok else None
            for stage in ("build", "relax", "round", "refine", "total"):
                row[f"{name}_{stage}_s"] = (e.get("times") or {}).get(stage) if e else None
        if row[f"{a}_valid"] and row[f"{b}_valid"]:
            for q in ("lower_bound", "cost", "total_s", "build_s", "relax_s"):
                row[f"ratio_{q}"] = row[f"{b}_{q}"] / row[f"{a}_{q}"]
        rows.append(row)
    return rows


def paired_summary(rows: list[dict], names: tuple[str, str]) -> list[dict]:
    """Per slider: medians (min, max) of the B / A ratios and who found the cheaper plan."""
    a, b = names
    out = []
    for slider in dict.fromkeys(r["slider"] for r in rows):
        both = [r for r in rows if r["slider"] == slider and "ratio_cost" in r]
        summary = {"slider": slider, "both_valid": len(both), "instances": sum(r["slider"] == slider for r in rows)}
        for q in ("total_s", "build_s", "relax_s", "lower_bound", "cost"):
            values = [r[f"ratio_{q}"] for r in both]
            summary[f"ratio_{q}"] = [statistics.median(values), min(values), max(values)] if values else None
        summary[f"{a}_cheaper"] = sum(r["ratio_cost"] > 1.001 for r in both)
        summary[f"{b}_cheaper"] = sum(r["ratio_cost"] < 0.999 for r in both)
        out.append(summary)
    return out


def paired_table(summary: list[dict], names: tuple[str, str]) -> str:
    a, b = names

    def cell(r: dict, q: str) -> str:
        v = r[f"ratio_{q}"]
        return "n/a" if v is None else f"{v[0]:.3f} ({v[1]:.3f}–{v[2]:.3f})"

    head = (
        f"| slider | both valid / n | time {b} / {a}: median (min–max) | build + relax time {b} / {a} | lower bound {b} / {a} "
        f"| cost {b} / {a} | {a} cheaper | {b} cheaper |\n|---|---|---|---|---|---|---|---|\n"
    )
    return head + "\n".join(
        f"| {r['slider']} | {r['both_valid']} / {r['instances']} | {cell(r, 'total_s')} | {cell(r, 'build_s')}, {cell(r, 'relax_s')} "
        f"| {cell(r, 'lower_bound')} | {cell(r, 'cost')} | {r[f'{a}_cheaper']} | {r[f'{b}_cheaper']} |"
        for r in summary
    ) + "\n"


def plot(rows: list[dict], names: tuple[str, str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = names
    sliders = list(dict.fromkeys(r["slider"] for r in rows))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for ax, q, label in zip(axes, ("total_s", "lower_bound", "cost"), ("end-to-end time", "lower bound", "cost")):
        data = [[r[f"ratio_{q}"] for r in rows if r["slider"] == s and f"ratio_{q}" in r] or [float("nan")] for s in sliders]
        ax.boxplot(data, tick_labels=sliders)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_yscale("log")
        ax.set_title(f"{label}: {b} / {a} per instance")
        ax.grid(alpha=0.3)
    save_figure(fig, path)


def write_csv(path: Path, rows: list[dict]) -> None:
    cols = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=cols)
        writer.writeheader()
        writer.writerows(rows)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_instance_arguments(parser)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--a-json", default="{}", help="PushingConfig overrides of configuration A (JSON)")
    parser.add_argument("--b-json", required=True, help="PushingConfig overrides of configuration B (JSON)")
    parser.add_argument("--a-src", default=None, help="run A with contactplan from this source tree (e.g. an older worktree's src)")
    parser.add_argument("--b-src", default=None, help="run B with contactplan from this source tree")
    parser.add_argument("--first", type=int, default=0, help="skip the first K selected instances (to run in chunks)")
    parser.add_argument("--merge", nargs="+", type=Path, default=None, metavar="JSON",
                        help="no runs: the tables of the entries of these result files together (chunks of one comparison)")
    parser.add_argument("--names", nargs=2, default=["A", "B"], metavar=("A", "B"), help="labels of the two configurations")
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--tag", default="compare", help="file stem of the results")
    args = parser.parse_args(argv)
    setup_run()
    started = time.time()
    names = tuple(args.names)
    if names[0] == names[1]:
        parser.error("--names must differ")
    overrides = dict(zip(names, (json.loads(args.a_json), json.loads(args.b_json))))
    sources = dict(zip(names, (args.a_src, args.b_src)))
    configs = {n: config_record(o) if sources[n] is None else {"src": sources[n], "overrides": o} for n, o in overrides.items()}
    descriptions, instances = selected_instances(args)
    instances = instances[args.first:]
    tasks = [(n, inst) for k, inst in enumerate(instances) for n in (names if k % 2 == 0 else names[::-1])]
    threads = max(1, (os.cpu_count() or 1) // max(1, args.workers))
    out_dir = HERE / "out" / args.tag
    log.info("%d instances × %s = %d runs on %d worker(s)", len(instances), list(names), len(tasks), args.workers)

    def crashed(task, exc):
        n, inst = task
        return {"index": inst.index, "slider": inst.slider_name, "config": n, "success": False,
                "status": "crashed", "error": repr(exc), "times": {}}

    def report(task, entry):
        n, inst = task
        log.info("instance %3d %-9s %-10s %s gap %s in %.1f s", inst.index, inst.slider_name, n,
                 "ok" if _valid(entry) else f"FAILED ({entry.get('status')})",
                 f"{100 * entry['gap']:.1f} %" if entry.get("gap") is not None else "-",
                 (entry.get("times") or {}).get("total", float("nan")))

    partial = Checkpoint(args.out_dir / f"{args.tag}.partial.jsonl")
    if args.merge:
        entries = [e for path in args.merge for e in json.loads(path.read_text())["entries"]]
    else:
        jobs = [((n, inst), (n, overrides[n], inst, descriptions.get(inst.slider_name), out_dir, threads, sources[n])) for n, inst in tasks]
        entries = run_in_workers(run_one, jobs, args.workers, partial, "A/B runs", crashed, report)
    entries.sort(key=lambda e: (e["index"], e["config"]))
    rows = pairs(entries, names)
    summary = paired_summary(rows, names)
    per_config = {n: summarize([e for e in entries if e["config"] == n]) for n in names}
    meta = run_meta(argv, args.workers, started)
    drifts: dict = {n: {} for n in names}
    drift = "".join(source_drift(drifts[n], [e for e in entries if e["config"] == n]) for n in names)
    meta["run_sources"] = {n: d["run_sources"] for n, d in drifts.items()}
    meta.update(instances=str(args.instances), limit=args.limit, sliders=args.sliders, first=args.first, names=list(names),
                config_overrides=overrides, configs=configs, sources=sources, merged=[str(p) for p in args.merge or []])
    args.out_dir.mkdir(parents=True, exist_ok=True)
    stem = args.out_dir / args.tag
    stem.with_suffix(".json").write_text(json.dumps(
        {"meta": meta, "paired": summary, "per_config": per_config, "pairs": rows, "entries": entries},
        indent=1, default=float))
    write_csv(stem.with_suffix(".csv"), rows)
    table = (
        drift
        + f"Run {meta['date']}, {meta['machine']}, Python {meta['python']}, drake {meta['drake']}, "
        f"{args.workers} worker(s), wall time {meta['wall_time_s']:.0f} s; A = {names[0]} {overrides[names[0]]}, "
        f"B = {names[1]} {overrides[names[1]]}\n\n"
        + paired_table(summary, names)
        + "".join(f"\n{n}:\n\n" + markdown_table(per_config[n]) for n in names)
    )
    stem.with_suffix(".md").write_text(table)
    plot(rows, names, stem.with_suffix(".png"))
    finish(partial, stem, table)
    return 0 if all(_valid(e) for e in entries) else 1


if __name__ == "__main__":
    raise SystemExit(main())
