"""Mode-free planner: certified gaps on the ablation ladder, with a reference that splits them.

Rows climb the ladder push-1d → planar push with θ fixed → full push → flips, each with
the relaxation's tightenings off (``baseline``: the transcription without heading arcs or
linearized rotations) and on (``default``), plus the one-link finger and a three-finger
task made by configuration only. For every task the reference is the best of
``--reference`` local solves from random starts (:mod:`contactplan.implicit.reference`);
the table splits each gap into the bound's part (reference − bound) and the rounding's
part (cost − reference), both divided by the bound. Every plan is re-checked by the
independent checker. Results accumulate in ``benchmarks/results/implicit_certificate.json``
(one entry per row, replaced when the row is run again), so the rows can be run in
chunks under the heavy lock; the table ``implicit_certificate.md`` is rewritten each time.

Usage::

    flock /tmp/contactplan-heavy.lock python benchmarks/implicit_certificate.py --rows push/default push/baseline
    python benchmarks/implicit_certificate.py --list
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import os
import platform
import statistics
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
NAME = "implicit_certificate"

log = logging.getLogger(NAME)


def three_finger_task(horizon: int = 10):
    """The two-finger flip-up with a third frictionless finger on the right face, built
    from the task's JSON description (configuration only, no code)."""
    from contactplan.implicit import make_task, task_from_dict, task_to_dict

    data = task_to_dict(make_task("two-finger", horizon))
    data["name"] = "three-finger"
    data["description"] = "three fingers (left, top, right faces) tip the box 90° onto its side"
    data["fingers"].append({"name": "finger3", "position": [0.2, 0.2], "max_step": 0.15})
    data["contacts"].insert(2, {"type": "finger", "finger": "finger3", "body": "box", "face": "right", "friction": 0.0})
    return task_from_dict(json.loads(json.dumps(data)))


def _task(spec: dict):
    from contactplan.implicit import make_task

    task = three_finger_task(spec["horizon"]) if spec["task"] == "three-finger" else make_task(spec["task"], spec["horizon"])
    box = task.bodies[0]
    if spec.get("motion"):
        box = dataclasses.replace(box, motion=spec["motion"])
    if spec.get("heading_range"):
        box = dataclasses.replace(box, heading_range=tuple(spec["heading_range"]))
    return dataclasses.replace(task, bodies=(box,) + task.bodies[1:])


def rows(horizon: int) -> dict[str, dict]:
    """Every row of the ladder by id ``task[/variant]/config``."""
    out = {}

    def add(row_id, task, config, note, **extra):
        out[row_id] = {"id": row_id, "task": task, "config": config, "note": note, "horizon": horizon, **extra}

    add("push-1d/default", "push-1d", "default", "1-D push")
    add("push-translate/baseline", "push", "baseline", "planar push, θ held (translate)", motion="translate")
    add("push-translate/default", "push", "default", "planar push, θ held (translate)", motion="translate")
    for config in ("baseline", "arcs", "default"):
        add(f"push/{config}", "push", config, "full push")
    add("push-heading/default", "push", "default", "push, |θ| ≤ 0.3 rad imposed", heading_range=[-0.3, 0.3])
    add("push-heading-0.1/default", "push", "default", "push, |θ| ≤ 0.1 rad imposed", heading_range=[-0.1, 0.1])
    add("push-heading-0.03/default", "push", "default", "push, |θ| ≤ 0.03 rad imposed", heading_range=[-0.03, 0.03])
    for task in ("flipup", "flipup-in-place", "two-finger"):
        for config in ("baseline", "default"):
            add(f"{task}/{config}", task, config, "flip")
    add("push-link/default", "push-link", "default", "one-link finger")
    add("three-finger/default", "three-finger", "default", "three point fingers (configuration)")
    add("three-finger-5/default", "three-finger", "default", "three point fingers (configuration)", horizon=5)
    add("two-finger-5/default", "two-finger", "default", "two point fingers", horizon=5)
    return out


def _options(config: str):
    from contactplan.implicit import PlannerOptions
    from contactplan.implicit.transcription import Tightening

    tightening = {"baseline": Tightening(False, False), "arcs": Tightening(True, False), "default": Tightening()}[config]
    return PlannerOptions(tightening=tightening)


def run_row(spec: dict, repeats: int) -> dict:
    """Plan ``repeats`` times (median time), check the plan; failures become a status."""
    from contactplan.errors import ContactPlanError
    from contactplan.implicit import check_plan, plan, plan_to_dict

    task = _task(spec)
    row = dict(spec)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        try:
            result = plan(task, _options(spec["config"]))
        except ContactPlanError as exc:
            row.update(status=type(exc).__name__, message=str(exc)[:200], time=time.perf_counter() - start)
            return row
        times.append(time.perf_counter() - start)
    violations = check_plan(plan_to_dict(result))
    row.update(
        status="ok" if not violations else "checker failed",
        lower_bound=result.lower_bound, cost=result.cost, gap=result.gap,
        times=dict(result.times), time=statistics.median(times), all_times=times,
        max_eigenvalue_ratio=result.tightness.max_eigenvalue_ratio,
        violations=dict(result.tightness.violations), problem_size=dict(result.problem_size),
        rounding=result.statuses["rounding"], sdp_status=result.statuses["sdp"], checker_violations=len(violations),
    )
    return row


def run_reference(spec: dict, starts: int) -> dict:
    from contactplan.implicit.reference import reference_search

    ref = reference_search(_task(spec), starts=starts)
    return {"reference_cost": ref.best_cost, "reference_feasible": ref.feasible, "reference_starts": ref.starts,
            "reference_seconds": ref.seconds}


def _pct(value) -> str:
    return f"{100 * value:.1f} %" if isinstance(value, (int, float)) and math.isfinite(value) else "–"


def _num(value, spec=".4f") -> str:
    return format(value, spec) if isinstance(value, (int, float)) else "–"


def markdown(entries: list[dict], meta: dict) -> str:
    lines = [
        "# Mode-free planner: certified gaps on the ablation ladder",
        "",
        f"Machine: {meta['machine']} (shared: other jobs ran at the same time, so times are "
        "upper estimates). Clarabel through Drake (`rlt` relaxation, band-sparse), rounding "
        "SNOPT (homotopy / IPOPT fallback); `OPENBLAS_NUM_THREADS=1`. Generated by "
        "`benchmarks/implicit_certificate.py`.",
        "",
        "Config: `baseline` = the transcription without the tightenings; `arcs` = reachable "
        "heading arcs only; `default` = arcs + rotations linearized around the arc's middle with "
        "bounded corrections (`Tightening()`). Every bound is a lower bound of the task as stated "
        "(horizon, polyhedral Coulomb friction, the task's step, force and workspace limits; rows "
        "marked *imposed* add a heading limit to the task, which changes the problem). "
        "gap = (cost − lb)/lb; reference = best of the random-start local solves; bound's part = "
        "(min(reference, cost) − lb)/lb, rounding's part = (cost − min(reference, cost))/lb.",
        "",
        "| row | what | N | lower bound | cost | gap | reference (feasible/starts) | bound's part | "
        "rounding's part | max λ₂/λ₁ | largest block | SDP s | total s | checker |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    references = {e["id"].split("/")[0]: e for e in entries if "reference_starts" in e}
    for e in entries:
        source = references.get(e["id"].split("/")[0], {})
        ref = source.get("reference_cost")
        head = f"| {e['id']} | {e['note'].replace('|', '\\|')} | {e['horizon']} | "
        if "lower_bound" not in e:
            lines.append(head + f"– | – | {e['status']} | | | | | | | | {_num(e.get('time'), '.1f')} | {e.get('message', '')[:80]} |")
            continue
        best = min(ref, e["cost"]) if isinstance(ref, (int, float)) else None
        bound_part = (best - e["lower_bound"]) / e["lower_bound"] if best is not None else None
        round_part = (e["cost"] - best) / e["lower_bound"] if best is not None else None
        refs = (f"{_num(ref)} ({source['reference_feasible']}/{source['reference_starts']})"
                if "reference_starts" in source else "–")
        lines.append(
            head + f"{_num(e['lower_bound'])} | {_num(e['cost'])} | {_pct(e['gap'])} | {refs} | {_pct(bound_part)} | "
            f"{_pct(round_part)} | {e['max_eigenvalue_ratio']:.1e} | {e['problem_size']['largest_psd_block']} | "
            f"{e['times']['sdp']:.1f} | {e['time']:.1f} | {'pass' if e['checker_violations'] == 0 else e['status']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", nargs="+", help="row ids to run (default: all)")
    parser.add_argument("--list", action="store_true", help="print the row ids and exit")
    parser.add_argument("--horizon", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=1, help="plans per row; the time is their median")
    parser.add_argument("--reference", type=int, default=20, help="random starts of the reference (0: none)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    table = rows(args.horizon)
    if args.list:
        print("\n".join(table))
        return 0
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("drake").setLevel(logging.WARNING)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    path = args.out / f"{NAME}.json"
    done = json.loads(path.read_text())["rows"] if path.exists() else {}
    for row_id in args.rows or list(table):
        spec = table[row_id]
        log.info("%s ...", row_id)
        entry = run_row(spec, args.repeats)
        if args.reference and spec["config"] == "default" and entry.get("status") == "ok":
            entry.update(run_reference(spec, args.reference))
        elif row_id in done and "reference_cost" in done[row_id]:
            entry.update({k: v for k, v in done[row_id].items() if k.startswith("reference")})
        log.info("%s: %s lb %s cost %s gap %s in %.1f s", row_id, entry["status"], _num(entry.get("lower_bound")),
                 _num(entry.get("cost")), _pct(entry.get("gap")), entry.get("time", 0.0))
        done[row_id] = entry
        meta = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"}
        args.out.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"meta": meta, "rows": done}, indent=1) + "\n")
        ordered = [done[r] for r in table if r in done]
        (args.out / f"{NAME}.md").write_text(markdown(ordered, meta))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
