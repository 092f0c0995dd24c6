"""Many pushing plans at once: a batch runner over an instance file
(:mod:`contactplan.pushing.instances`).

Each instance runs in its own worker process (``concurrent.futures``), so peak memory is
measured per instance and a crash cannot take the batch down.
"""

from __future__ import annotations

import json
import logging
import os
import resource
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

from contactplan.errors import ContactPlanError, InfeasibleProblemError, InputError, SolverError
from contactplan.pushing.config import PushingConfig
from contactplan.pushing.instances import Instance, load_instances, resolve_slider, select_instances

log = logging.getLogger(__name__)


def plan_instance(
    instance: Instance,
    description: object | None,
    config: PushingConfig,
    out_dir: Path | None,
    media: bool,
) -> dict:
    """Plan one instance; never raises for a planning failure (it is reported). The planner
    runs in a child process, so a crashing solver fails this instance only."""
    logging.getLogger("drake").setLevel(logging.WARNING)
    from contactplan.isolation import plan_in_child
    from contactplan.pushing.problem import PushingProblem

    entry: dict = {
        "index": instance.index,
        "slider": instance.slider_name,
        "start": instance.start,
        "goal": instance.goal,
        "success": False,
        "lower_bound": None,
        "cost": None,
        "gap": None,
        "times": None,
        "plan": None,
        "error": None,
        "status": None,
    }
    started = time.perf_counter()
    try:
        slider = resolve_slider(instance.slider_name, description)
        problem = PushingProblem(
            slider, instance.start, instance.goal, instance.pusher_start, instance.pusher_goal, config
        )
        plan = plan_in_child(problem)
        entry.update(
            success=True,
            lower_bound=plan.lower_bound,
            cost=plan.cost,
            gap=plan.gap,
            times=plan.stats["times"],
            status="solved",
            modes=plan.modes,
            tightness={
                "max_eigenvalue_ratio": plan.stats["tightness"]["max_eigenvalue_ratio"],
                "equality_violation": plan.stats["tightness"]["equality_violation"],
            },
            restriction_cost=plan.stats["restriction_cost"],
            bounds=plan.stats["bounds"],
            problem_size=plan.stats["problem_size"],
        )
        if out_dir is not None:
            folder = out_dir / f"{instance.index:03d}_{instance.slider_name}"
            plan.save(folder / "plan.json")
            entry["plan"] = str(Path(folder.name) / "plan.json")
            if media:
                from contactplan.viz.pushing import write_media

                write_media(plan.document, folder)
    except InputError as exc:
        entry.update(error=f"bad input: {exc}", status="bad_input")
    except InfeasibleProblemError as exc:
        entry.update(error=str(exc), status=exc.status)
    except SolverError as exc:
        entry.update(error=str(exc), status=exc.status or "solver_failed")
    except ContactPlanError as exc:
        entry.update(error=str(exc), status="failed")
    except Exception as exc:  # a bug must not take the batch down; it is reported with its trace
        entry.update(error=f"internal error: {exc!r}\n{traceback.format_exc()}", status="internal_error")
    if entry["times"] is None:
        entry["times"] = {"total": time.perf_counter() - started}
    # The planner ran in a child process (plan_in_child): its peak counts, not only this one's.
    peak_kb = max(resource.getrusage(who).ru_maxrss for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    entry["peak_memory_mb"] = peak_kb / 1024.0
    return entry


def run_batch(
    path: str | Path,
    out_dir: str | Path | None,
    config: PushingConfig = PushingConfig(),
    workers: int = 1,
    media: bool = True,
    sliders: list[str] | None = None,
    limit: int | None = None,
) -> list[dict]:
    """Plan every instance of ``path`` (optionally filtered) and write ``summary.json``.

    Args:
        path: instance file.
        out_dir: where plans (and ``summary.json``) go; None writes nothing.
        config: planner configuration.
        workers: worker processes (one fresh process per instance).
        media: also write PNG/GIF per plan.
        sliders: keep only these slider names.
        limit: keep at most this many instances per slider.

    Returns:
        The summary entries, in instance order.
    """
    from tqdm import tqdm

    threads = max(1, (os.cpu_count() or 1) // max(1, workers))
    if config.threads > threads:
        log.info("%d workers: solving with %d thread(s) each instead of %d", workers, threads, config.threads)
        config = replace(config, threads=threads)
    descriptions, instances = load_instances(path)
    instances = select_instances(instances, sliders, limit)
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    entries = []
    with ProcessPoolExecutor(max_workers=max(1, workers), max_tasks_per_child=1) as pool:
        futures = {
            pool.submit(plan_instance, inst, descriptions.get(inst.slider_name), config, out, media): inst
            for inst in instances
        }
        with tqdm(total=len(futures), desc="pushing plans", unit="plan") as bar:
            for future in as_completed(futures):
                inst = futures[future]
                try:
                    entry = future.result()
                except Exception as exc:  # the worker process died (e.g. out of memory)
                    entry = {"index": inst.index, "slider": inst.slider_name, "start": inst.start, "goal": inst.goal,
                             "success": False, "error": f"worker crashed: {exc!r}", "status": "crashed"}
                entries.append(entry)
                bar.set_postfix(ok=sum(e["success"] for e in entries), failed=sum(not e["success"] for e in entries))
                bar.update()
                if not entry["success"]:
                    log.warning("instance %d (%s) failed: %s", inst.index, inst.slider_name, str(entry["error"]).splitlines()[0])
    entries.sort(key=lambda e: e["index"])
    if out is not None:
        (out / "summary.json").write_text(json.dumps(entries, indent=1))
    return entries
