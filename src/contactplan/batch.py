"""Many pushing plans at once: a batch runner over an instance file
(:mod:`contactplan.pushing.instances`).

Each instance is planned in its own child interpreter (:func:`contactplan.isolation.run_planner`),
which also writes the instance's plan and media, so peak memory is measured per instance and
a crash fails that instance only. ``workers`` threads of this process each wait on one child
at a time: every process of the batch is a direct child of this one, so stopping the batch
(:func:`contactplan.isolation.stop_children`, which the command line's signal handler calls)
stops all of them, and temporary files of unfinished plans are removed.
"""

from __future__ import annotations

import functools
import logging
import os
import time
import traceback
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

from contactplan import isolation
from contactplan.errors import ContactPlanError, InfeasibleProblemError, InputError, SolverError
from contactplan.pushing.config import PushingConfig
from contactplan.pushing.instances import Instance, load_instances, resolve_slider, select_instances

log = logging.getLogger(__name__)


def instance_folder(instance: Instance) -> str:
    """The folder name of an instance's files in the batch's output folder."""
    return f"{instance.index:03d}_{instance.slider_name}"


def plan_and_write(problem, folder: Path | None, media: bool) -> dict:
    """Plan ``problem`` and write ``folder/plan.json`` (and its media); runs in the child.
    Returns the plan document."""
    from contactplan import outputs
    from contactplan.isolation import plan_document

    document = plan_document(problem)
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        outputs.write_json(folder / "plan.json", document)
        if media:
            from contactplan.viz.pushing import write_media

            write_media(document, folder)
    return document


def _entry(instance: Instance) -> dict:
    return {
        "index": instance.index, "slider": instance.slider_name, "start": instance.start, "goal": instance.goal,
        "success": False, "lower_bound": None, "cost": None, "gap": None, "times": None, "plan": None,
        "error": None, "status": None,
    }


def _solved(entry: dict, run: isolation.ChildRun, folder: Path | None) -> None:
    from contactplan.pushing.plan import Plan

    plan = Plan(run.value)
    entry.update(
        success=True, lower_bound=plan.lower_bound, cost=plan.cost, gap=plan.gap, times=plan.stats["times"],
        status="solved", modes=plan.modes,
        tightness={
            "max_eigenvalue_ratio": plan.stats["tightness"]["max_eigenvalue_ratio"],
            "equality_violation": plan.stats["tightness"]["equality_violation"],
        },
        restriction_cost=plan.stats["restriction_cost"], bounds=plan.stats["bounds"],
        problem_size=plan.stats["problem_size"], peak_memory_mb=run.peak_memory_mb,
        plan=None if folder is None else str(Path(folder.name) / "plan.json"),
    )


def plan_instance(
    instance: Instance,
    description: object | None,
    config: PushingConfig,
    out_dir: Path | None,
    media: bool,
) -> dict:
    """Plan one instance in a child interpreter and return its summary entry; never raises
    for a planning failure (it is reported in the entry's ``error`` and ``status``)."""
    from contactplan.pushing.problem import PushingProblem

    entry = _entry(instance)
    started = time.perf_counter()
    folder = None if out_dir is None else Path(out_dir) / instance_folder(instance)
    try:
        slider = resolve_slider(instance.slider_name, description)
        problem = PushingProblem(slider, instance.start, instance.goal, instance.pusher_start, instance.pusher_goal, config)
        writer = functools.partial(plan_and_write, folder=folder, media=media)
        run = isolation.run_planner(problem, writer, label=f"#{instance.index} {instance.slider_name}", stages=False)
        _solved(entry, run, folder)
    except InputError as exc:
        entry.update(error=f"bad input: {exc}", status="bad_input")
    except InfeasibleProblemError as exc:
        entry.update(error=str(exc), status=exc.status)
    except SolverError as exc:
        entry.update(error=str(exc), status=exc.status or "solver_failed")
    except ContactPlanError as exc:
        entry.update(error=str(exc), status="failed")
    except isolation.ChildBug as exc:  # a bug must not take the batch down; it is reported with its trace
        entry.update(error=f"internal error: {exc}\n{exc.trace}", status="internal_error")
    except Exception as exc:  # noqa: BLE001 -- likewise for a bug on this side
        entry.update(error=f"internal error: {exc!r}\n{traceback.format_exc()}", status="internal_error")
    if entry["times"] is None:
        entry["times"] = {"total": time.perf_counter() - started}
    entry.setdefault("peak_memory_mb", None)
    return entry


def _thread_budget(config: PushingConfig, workers: int) -> PushingConfig:
    """``config`` with at most cpu_count / workers solves at the same time per instance."""
    threads = max(1, (os.cpu_count() or 1) // max(1, workers))
    if config.threads > threads:
        log.info("%d workers: solving with %d thread(s) each instead of %d", workers, threads, config.threads)
        config = replace(config, threads=threads)
    return config


def _report(entry: dict, done: int, total: int) -> None:
    """The stage line of a finished instance (in place of the progress bar)."""
    from contactplan.logs import stage

    outcome = f"cost {entry['cost']:.4g}, gap {100 * entry['gap']:.1f} %" if entry["success"] else entry["status"]
    stage(log, "%d/%d: #%d %s %s in %.1f s", done, total, entry["index"], entry["slider"], outcome, entry["times"]["total"])


def _remove_partials(out: Path) -> None:
    from contactplan.outputs import PARTIAL_MARK

    for leftover in out.glob(f"*/.*{PARTIAL_MARK}*"):
        leftover.unlink(missing_ok=True)


def run_batch(
    path: str | Path,
    out_dir: str | Path | None,
    config: PushingConfig = PushingConfig(),
    workers: int = 1,
    media: bool = True,
    sliders: list[str] | None = None,
    limit: int | None = None,
    progress: bool = True,
) -> list[dict]:
    """Plan every instance of ``path`` (optionally filtered) and write ``summary.json``.

    Args:
        path: instance file.
        out_dir: where plans (and ``summary.json``) go; None writes nothing.
        config: planner configuration.
        workers: instances planned at the same time (one child interpreter each).
        media: also write PNG/GIF/MP4 per plan.
        sliders: keep only these slider names.
        limit: keep at most this many instances per slider.
        progress: draw a progress bar on stderr.

    Returns:
        The summary entries, in instance order.

    Raises:
        InputError: the instance file cannot be read, or the filter keeps no instance.
    """
    from tqdm import tqdm

    from contactplan import outputs

    descriptions, instances = load_instances(path)
    instances = select_instances(instances, sliders, limit)
    if not instances:
        raise InputError(f"no instance of {str(path)!r} matches the slider filter {sliders}.")
    config = _thread_budget(config, workers)
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    entries = []
    pool = ThreadPoolExecutor(max_workers=max(1, workers), thread_name_prefix="batch")
    try:
        futures = {
            pool.submit(plan_instance, inst, descriptions.get(inst.slider_name), config, out, media): inst
            for inst in instances
        }
        with tqdm(total=len(futures), desc="pushing plans", unit="plan", disable=not progress) as bar:
            for future in as_completed(futures):
                entry = future.result()
                entries.append(entry)
                bar.set_postfix(ok=sum(e["success"] for e in entries), failed=sum(not e["success"] for e in entries))
                bar.update()
                if not progress:
                    _report(entry, len(entries), len(futures))
                if not entry["success"]:
                    log.warning("instance %d (%s) failed: %s", entry["index"], entry["slider"], str(entry["error"]).splitlines()[0])
    except BaseException:
        isolation.stop_children()
        pool.shutdown(wait=True, cancel_futures=True)
        if out is not None:
            _remove_partials(out)
        raise
    pool.shutdown(wait=True)
    entries.sort(key=lambda e: e["index"])
    if out is not None:
        outputs.write_json(out / "summary.json", entries)
    return entries
