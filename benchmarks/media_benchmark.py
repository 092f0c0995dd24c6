"""Time the animations written next to a plan: the GIF alone and the GIF with the MP4.

    python benchmarks/media_benchmark.py --runs 3
    git show main:src/contactplan/viz/pushing.py > /tmp/old_pushing.py   # an A/B against another commit
    git show main:src/contactplan/viz/implicit.py > /tmp/old_implicit.py
    python benchmarks/media_benchmark.py --runs 3 --baseline-pushing /tmp/old_pushing.py --baseline-implicit /tmp/old_implicit.py

The pushing plan is the demo's (box from (-0.15, 0.05, 1.2), planned first unless --plan is
given), the mode-free one ``push-1d``. A baseline is a viz module of another commit whose
``animate_plan(plan, path)`` writes a GIF; its runs are interleaved with the current ones.
Writes ``benchmarks/results/media_<tag>.{json,md}`` and prints the table.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from runinfo import HERE, run_meta, setup_run


def _module(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _plans(args) -> tuple[dict, dict]:
    from contactplan.implicit import make_task
    from contactplan.implicit.plan_io import plan_to_dict
    from contactplan.implicit.planner import plan as plan_implicit

    if args.plan is not None:
        pushing = json.loads(args.plan.read_text())
    else:
        from contactplan.pushing.geometry import standard_slider
        from contactplan.pushing.planner import PushingPlanner
        from contactplan.pushing.problem import PushingProblem

        pushing = PushingPlanner().plan(PushingProblem(standard_slider("box"), [-0.15, 0.05, 1.2], [0, 0, 0])).document
    return pushing, plan_to_dict(plan_implicit(make_task("push-1d")))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--plan", type=Path, default=None, help="a pushing plan file (default: plan the demo)")
    parser.add_argument("--baseline-pushing", type=Path, default=None, help="viz/pushing.py of another commit")
    parser.add_argument("--baseline-implicit", type=Path, default=None, help="viz/implicit.py of another commit")
    parser.add_argument("--tag", default="default")
    args = parser.parse_args(argv)
    setup_run()
    started = time.time()
    from contactplan.viz import implicit, pushing
    from contactplan.viz.media import encode

    documents = dict(zip(("pushing", "implicit"), _plans(args)))
    now = {"pushing": pushing, "implicit": implicit}
    baselines = {kind: _module(f"baseline_{kind}", path) for kind, path in
                 (("pushing", args.baseline_pushing), ("implicit", args.baseline_implicit)) if path is not None}
    out = Path(tempfile.mkdtemp())
    rows: dict[str, list[float]] = {}
    sizes: dict[str, int] = {}

    def timed(key: str, write, *paths: Path) -> None:
        begin = time.perf_counter()
        write()
        rows.setdefault(key, []).append(time.perf_counter() - begin)
        sizes[key] = sum(p.stat().st_size for p in paths)

    for _ in range(args.runs):
        for kind, document in documents.items():
            if kind in baselines:
                timed(f"{kind}: baseline GIF", lambda: baselines[kind].animate_plan(document, out / "b.gif"), out / "b.gif")
            timed(f"{kind}: GIF", lambda: now[kind].animate_plan(document, out / "n.gif"), out / "n.gif")
            both = (out / "n2.gif", out / "n2.mp4")
            timed(f"{kind}: GIF + MP4", lambda: encode(now[kind].plan_frames(document), list(both)), *both)
    table = ["| animation | median (s) | runs (s) | bytes |", "|---|---|---|---|"]
    table += [f"| {k} | {statistics.median(v):.2f} | {' '.join(f'{x:.2f}' for x in v)} | {sizes[k]} |" for k, v in rows.items()]
    stem = HERE / "results" / f"media_{args.tag}"
    meta = run_meta(sys.argv[1:] if argv is None else argv, 1, started)
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "runs_s": rows, "bytes": sizes}, indent=1))
    stem.with_suffix(".md").write_text(f"# Animation times ({args.tag})\n\nCommand: `{meta['command']}`\n\n" + "\n".join(table) + "\n")
    print("\n".join(table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
