"""Where can the iiwa's finger push? A reach map of the 0.6 m workspace for two ways to stand the arm.

For each placement, every point of a grid over the workspace (and a margin around it) is
solved by the finger IK (:func:`contactplan.sim.reach.reach_map`: finger tip 5 mm above the
table, pointing down, joints 0.05 rad inside their limits), and the pusher path of every plan
in ``--plans`` is checked as a whole (:func:`contactplan.sim.reach.path_reach`, continuous
joint motion). Placements:

* ``overhead`` (the default of :class:`contactplan.sim.iiwa.IiwaConfig`): the base hangs
  1.1 m above the workspace centre;
* ``beside``: the base on a 0.3 m pedestal 0.45 m from the centre, beside the +y edge, facing
  the table (the best of the placements beside the table tried; see benchmarks/RESULTS.md).

Writes ``benchmarks/results/reach_map.{json,md,png}``.

Usage::

    python benchmarks/reach_map.py --plans DIR [--step 0.025]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from runinfo import run_meta, save_figure, setup_run

HERE = Path(__file__).resolve().parent
HALF = 0.3


def placements():
    from contactplan.sim.iiwa import IiwaConfig

    overhead = IiwaConfig()
    beside = replace(overhead, base_xyz_m=(0.0, 0.45, 0.3), base_yaw_rad=-math.pi / 2, base_inverted=False,
                     nominal_q_rad=(0.0, 0.6, 0.0, -1.7, 0.0, 0.85, 0.0))
    return {"overhead": overhead, "beside": beside}


def plan_paths(folder: Path | None) -> dict[str, np.ndarray]:
    from contactplan.sim.open_loop import PlanMotion

    if folder is None:
        return {}
    return {p.parent.name: PlanMotion.from_document(json.loads(p.read_text())).pusher_path() for p in sorted(folder.glob("*/plan.json"))}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--plans", type=Path, default=None, help="folder of plans (contactplan push --instances ... --out DIR)")
    parser.add_argument("--step", type=float, default=0.025, help="grid pitch (m)")
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    args = parser.parse_args(argv)
    setup_run()
    from contactplan.sim import SimConfig
    from contactplan.sim.reach import path_reach, reach_map

    started = time.time()
    height = SimConfig().pusher_clearance_m
    xs = ys = np.arange(-HALF - 0.1, HALF + 0.1 + 1e-9, args.step)
    paths = plan_paths(args.plans)
    results = {}
    for name, config in placements().items():
        t0 = time.perf_counter()
        grid = reach_map(config, 0.015, height, xs, ys)
        inside = (np.abs(xs)[None, :] <= HALF + 1e-9) & (np.abs(ys)[:, None] <= HALF + 1e-9)
        plans = {key: bool(path_reach(path, config, 0.015, height).reachable) for key, path in paths.items()}
        results[name] = {
            "config": {"base_xyz_m": list(config.base_xyz_m), "base_yaw_rad": config.base_yaw_rad, "base_inverted": config.base_inverted},
            "workspace_reachable": float(grid[inside].mean()),
            "plans_reachable": sum(plans.values()),
            "plans": len(plans),
            "unreachable_plans": sorted(k for k, ok in plans.items() if not ok),
            "grid": grid.astype(int).tolist(),
            "time_s": time.perf_counter() - t0,
        }
        print(f"{name}: {100 * results[name]['workspace_reachable']:.0f} % of the workspace, {results[name]['plans_reachable']} / {len(plans)} plans")
    table = "| placement | base p_WB (m) | workspace reachable | plans reachable (whole pusher path) | unreachable |\n|---|---|---|---|---|\n" + "\n".join(
        f"| {name} | {tuple(round(v, 2) for v in r['config']['base_xyz_m'])}{' inverted' if r['config']['base_inverted'] else ''} "
        f"| {100 * r['workspace_reachable']:.0f} % | {r['plans_reachable']} / {r['plans']} | {', '.join(r['unreachable_plans'][:8])}{' …' if len(r['unreachable_plans']) > 8 else ''} |"
        for name, r in results.items()
    ) + "\n"
    meta = run_meta(argv, 1, started)
    stem = args.out_dir / "reach_map"
    stem.parent.mkdir(parents=True, exist_ok=True)
    stem.with_suffix(".json").write_text(json.dumps({"meta": meta, "xs": xs.tolist(), "ys": ys.tolist(), "results": results}, indent=1))
    stem.with_suffix(".md").write_text(f"# Reach map of the iiwa's finger\n\nRun {meta['date']}, command `{meta['command']}`.\n\n" + table)
    _plot(xs, ys, results, paths, stem.with_suffix(".png"))
    print(table)
    return 0


def _plot(xs, ys, results, paths, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(5.6 * len(results), 5.4), squeeze=False)
    step = xs[1] - xs[0]
    for ax, (name, r) in zip(axes[0], results.items()):
        grid = np.array(r["grid"], dtype=float)
        ax.imshow(grid, origin="lower", extent=(xs[0] - step / 2, xs[-1] + step / 2, ys[0] - step / 2, ys[-1] + step / 2),
                  cmap="RdYlGn", vmin=-0.3, vmax=1.3, alpha=0.55)
        for key, pts in paths.items():
            bad = key in r["unreachable_plans"]
            ax.plot(pts[:, 0], pts[:, 1], color="#c0392b" if bad else "0.25", lw=1.2 if bad else 0.4, alpha=0.9 if bad else 0.35)
        ax.add_patch(plt.Rectangle((-HALF, -HALF), 2 * HALF, 2 * HALF, fill=False, ec="k", lw=1.5, ls="--"))
        base = r["config"]["base_xyz_m"]
        ax.plot(base[0], base[1], marker="o", ms=12, mfc="none", mec="#2c3e50", mew=2)
        ax.set_title(f"{name}: {100 * r['workspace_reachable']:.0f} % of the workspace, {r['plans_reachable']} / {r['plans']} plans")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
    fig.suptitle("iiwa 7 finger reach (green: IK solved, finger down 5 mm above the table); plans' pusher paths, unreachable in red")
    save_figure(fig, path)


if __name__ == "__main__":
    raise SystemExit(main())
