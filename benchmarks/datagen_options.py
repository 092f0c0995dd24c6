"""What a dataset's episode costs under other settings, paired on the same draws.

Each draw k of the dataset spec is executed (plan, closed loop, recording: the episode's
own child process, as ``contactplan generate`` runs it) once per variant; the variants of
one draw run side by side (``--workers`` at a time), so that machine load hits them alike.
A variant is a JSON object of overrides: ``"spec"`` on the :class:`DatasetSpec` (e.g.
``{"planner": "default"}``, ``{"replans": 0}``), ``"sim"`` on the :class:`SimConfig` the
episode builds (e.g. ``{"time_step_s": 0.002}``, the arm's options under ``"iiwa"``), ``"mpc"`` on its :class:`MPCConfig`,
``"planner"`` on the stage options of the spec's planner preset (e.g. ``{"round":
{"num_paths": 2}}``; the replans use them too)::

    python benchmarks/datagen_options.py --draws 6 --robot finger --sliders box \\
        --variant base '{}' --variant dt2ms '{"sim": {"time_step_s": 0.002}}'

Per variant: success rate, mean CPU s per draw split into start / plan / simulate /
record, CPU s per successful episode, frames per episode; rows in
``benchmarks/results/datagen_options.json`` (and ``.md``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from functools import partial

from runinfo import HERE, run_meta, setup_run

RESULTS = HERE / "results" / "datagen_options"
PARTS = ("start", "plan", "simulate", "record")


def work_variant(variant: dict, request):
    """:func:`contactplan.datagen.episode.execute` with the variant's overrides (runs in the
    episode's child process)."""
    import contactplan.datagen.episode as episode
    import contactplan.sim as sim

    task, options, attempt = request
    if variant.get("sim"):
        base, changes = episode._sim_config, dict(variant["sim"])
        arm = changes.pop("iiwa", None)

        def sim_config(t, o):
            config = replace(base(t, o), **changes)
            return replace(config, iiwa=replace(config.iiwa, **arm)) if arm else config

        episode._sim_config = sim_config
    if variant.get("mpc"):
        sim.MPCConfig = partial(sim.MPCConfig, **variant["mpc"])
    if variant.get("planner"):
        from contactplan.datagen import spec as presets
        from contactplan.pushing.config import PushingConfig

        preset = dict(presets.PLANNERS[options.spec.planner])
        for stage, values in variant["planner"].items():
            preset[stage] = replace(preset.get(stage, getattr(PushingConfig(), stage)), **values)
        presets.PLANNERS[options.spec.planner] = preset
    if variant.get("spec"):
        options = replace(options, spec=replace(options.spec, **variant["spec"]))
    return episode.execute((task, options, attempt))


def _row(name: str, variant: dict, results: list) -> dict:
    ok = [r for r in results if r.success]
    timed = [r for r in results if "cpu_plan" in r.times]
    split = {p: sum(r.times.get(f"cpu_{p}", 0.0) for r in results) / len(results) for p in PARTS}
    cpu = [r.times.get("cpu", 0.0) for r in results]
    return {
        "variant": name, "overrides": variant, "draws": len(results), "successes": len(ok),
        "success_rate": len(ok) / len(results), "replans": sum(r.replans for r in results),
        "statuses": [r.status.value for r in results],
        "cpu_s_per_draw_mean": statistics.mean(cpu), "cpu_s_per_draw_split": split,
        "cpu_s_per_success": sum(cpu) / len(ok) if ok else None,
        "sim_wall_s_mean": statistics.mean(r.times.get("simulate", 0.0) for r in timed) if timed else None,
        "frames_mean": statistics.mean(r.data.length for r in ok) if ok else None,
        "final_position_error_mm": [None if r.final_position_error_m is None else 1e3 * r.final_position_error_m for r in results],
    }


def _table(rows: list[dict]) -> str:
    lines = [
        "| run | variant | robot | draws | success | replans | CPU s / draw | start / plan / simulate / record | CPU s / success | frames / ep | load |",
        "|" + "---|" * 11,
    ]
    for r in rows:
        s = r["cpu_s_per_draw_split"]
        per_success = "-" if r["cpu_s_per_success"] is None else f"{r['cpu_s_per_success']:.1f}"
        frames = "-" if r["frames_mean"] is None else f"{r['frames_mean']:.0f}"
        lines.append(
            f"| {r['tag']} | {r['variant']} | {r['robot']} | {r['draws']} | {r['successes']} / {r['draws']} | {r['replans']} "
            f"| {r['cpu_s_per_draw_mean']:.1f} | {' / '.join(f'{s[p]:.1f}' for p in PARTS)} | {per_success} | {frames} | {r['load_average_1min']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    import os

    from contactplan.datagen.episode import EpisodeOptions, run_episode
    from contactplan.datagen.spec import DatasetSpec
    from contactplan.datagen.tasks import draw_task
    from datagen_options import work_variant  # by module name: the episodes' children cannot import __main__

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--draws", type=int, default=6)
    parser.add_argument("--first", type=int, default=0, help="first draw index")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--robot", default="finger")
    parser.add_argument("--sliders", default="box")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variant", nargs=2, action="append", metavar=("NAME", "JSON"), required=True)
    parser.add_argument("--tag", default="run")
    args = parser.parse_args(argv)
    setup_run()
    spec = DatasetSpec(seed=args.seed, sliders=tuple(args.sliders.split(",")), robot=args.robot)
    options = EpisodeOptions(spec)
    variants = [(name, json.loads(text)) for name, text in args.variant]
    jobs = [(k, name, variant) for k in range(args.first, args.first + args.draws) for name, variant in variants]
    started = time.time()
    with ThreadPoolExecutor(args.workers) as pool:
        done = list(pool.map(lambda job: (job[1], run_episode(draw_task(spec, job[0]), options, 0, partial(work_variant, job[2]))), jobs))
    rows = []
    for name, variant in variants:
        row = _row(name, variant, [r for n, r in done if n == name])
        row.update(tag=args.tag, robot=args.robot, sliders=args.sliders, first=args.first, load_average_1min=os.getloadavg()[0],
                   meta=run_meta(sys.argv[1:], args.workers, started))
        rows.append(row)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    path = RESULTS.with_suffix(".json")
    previous = json.loads(path.read_text()) if path.exists() else []
    path.write_text(json.dumps(previous + rows, indent=1))
    RESULTS.with_suffix(".md").write_text(_table(previous + rows))
    print(_table(rows))


if __name__ == "__main__":
    main()
