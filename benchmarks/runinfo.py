"""What every benchmark run records about itself, and the planner configuration it used.

Shared by the runners in this folder (run them as ``python benchmarks/<runner>.py``, which
puts this folder on ``sys.path``).
"""

from __future__ import annotations

import json
import logging
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_INSTANCES = HERE / "instances" / "pushing_public.json"
"""The 120 public benchmark instances, shipped with the benchmarks."""


def add_instance_arguments(parser) -> None:
    """``--instances FILE``, ``--sliders NAME ...`` and ``--limit N`` (instances per slider)."""
    parser.add_argument("--instances", type=Path, default=DEFAULT_INSTANCES)
    parser.add_argument("--sliders", nargs="*", default=None, help="slider names to keep (default: all)")
    parser.add_argument("--limit", type=int, default=None, help="instances per slider (default: all)")


def selected_instances(args) -> tuple[dict, list]:
    """(slider descriptions, instances) of ``args.instances`` filtered by ``--sliders`` and ``--limit``."""
    from contactplan.pushing.instances import load_instances, select_instances

    descriptions, instances = load_instances(args.instances)
    return descriptions, select_instances(instances, args.sliders, args.limit)


def with_overrides(obj, overrides: dict):
    """``obj`` (a frozen dataclass) with ``overrides`` applied; a dict given for a field that
    holds a dataclass updates that dataclass's fields (e.g. ``{"round": {"num_paths": 15}}``)."""
    from dataclasses import is_dataclass, replace

    changes = {}
    for key, value in overrides.items():
        if not hasattr(obj, key):
            raise SystemExit(f"unknown option {key!r} of {type(obj).__name__}")
        current = getattr(obj, key)
        changes[key] = with_overrides(current, value) if is_dataclass(current) and isinstance(value, dict) else value
    return replace(obj, **changes)


def planner_config(overrides: dict | None = None):
    """``PushingConfig`` with JSON overrides (nested options given as dicts)."""
    from contactplan.pushing.config import PushingConfig

    return with_overrides(PushingConfig(), overrides or {})


def config_record(overrides: dict | None) -> dict:
    """The effective planner configuration (JSON-friendly)."""
    from dataclasses import asdict

    return json.loads(json.dumps(asdict(planner_config(overrides)), default=str))


def gap_variable(entry: dict, contact_cost: float = 1.0) -> float | None:
    """The gap without the constant cost per contact, (J − L)/(L − C n), of a summary entry
    (C = ``contact_cost``, n the plan's contacts); None where L ≤ C n. The same number as the
    plan file's ``certificate.gap_variable``, computed from the entry, so that it exists for
    plans of any version."""
    if not entry.get("success") or entry.get("lower_bound") is None:
        return None
    constant = contact_cost * sum(str(m).startswith("face_") for m in entry.get("modes") or [])
    variable = entry["lower_bound"] - constant
    return (entry["cost"] - entry["lower_bound"]) / variable if variable > 0 else None


def source_fingerprint() -> str:
    """SHA-1 of the ``contactplan`` sources this process imports (the planner may change during a run)."""
    import hashlib
    import importlib.util

    digest = hashlib.sha1()
    for root in importlib.util.find_spec("contactplan").submodule_search_locations:
        for path in sorted(Path(root).rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()

def git_state() -> dict:
    """Commit of the repository and a hash of the uncommitted changes of ``src/`` (the planner is a moving target)."""
    import hashlib
    import subprocess

    def git(*cmd: str) -> str:
        try:
            return subprocess.run(["git", *cmd], capture_output=True, text=True, timeout=30, cwd=HERE.parent).stdout
        except (OSError, subprocess.SubprocessError):
            return ""

    diff = git("diff", "HEAD", "--", "src")
    for name in git("ls-files", "--others", "--exclude-standard", "--", "src").split():
        path = HERE.parent / name
        diff += f"\n?? {name}\n" + (path.read_text(errors="replace") if path.is_file() else "")
    return {
        "commit": git("rev-parse", "HEAD").strip() or None,
        "src_dirty": bool(diff),
        "src_diff_sha1": hashlib.sha1(diff.encode()).hexdigest() if diff else None,
    }

def run_meta(argv: list[str], workers: int, started: float) -> dict:
    """Date, machine, Drake version, command line and source state of this run."""
    from importlib.metadata import version

    return {
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "wall_time_s": time.time() - started,
        "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}",
        "python": platform.python_version(),
        "drake": version("drake"),
        "workers": workers,
        "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "pythonpath": os.environ.get("PYTHONPATH"),
        "command": " ".join([sys.executable, str(Path(sys.argv[0]))] + argv),
        "git": git_state(),
        "source_sha1": source_fingerprint(),
        "contactplan_path": str(Path(__import__("contactplan").__file__).parent),
    }


def setup_run() -> None:
    """Per-stage log lines, quiet Drake, one BLAS thread (faster on these solves)."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("drake").setLevel(logging.WARNING)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def source_drift(meta: dict, entries: list[dict]) -> str:
    """Record the source hashes the workers saw; a Markdown warning if there was more than one."""
    meta["run_sources"] = sorted({e["source_sha1"] for e in entries if e.get("source_sha1")})
    if len(meta["run_sources"]) <= 1:
        return ""
    logging.getLogger(__name__).warning("the contactplan sources changed during this run: %s", meta["run_sources"])
    return (
        f"**Warning: the contactplan sources changed during this run ({len(meta['run_sources'])} versions "
        "in the workers); the results mix planner versions. Re-run on a frozen tree.**\n\n"
    )


def run_in_workers(worker, jobs: list[tuple], workers: int, partial: "Checkpoint", desc: str, crashed, report) -> list[dict]:
    """Run ``worker(*args)`` for every ``(task, args)`` of ``jobs``, each in a fresh process.

    At most ``workers`` processes run at a time, each in its own one-process pool, so a
    process that dies (out of memory, or a native abort such as a Rust panic in a solver)
    only loses its own task: that entry becomes ``crashed(task, exc)`` and the others go
    on. Shows a progress bar, checkpoints every entry, logs it with ``report(task, entry)``;
    returns the entries in completion order.
    """
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    from tqdm import tqdm

    entries, queue, running = [], list(jobs), {}
    with tqdm(total=len(queue), desc=desc, unit="run") as bar:
        while queue or running:
            while queue and len(running) < max(1, workers):
                task, args = queue.pop(0)
                pool = ProcessPoolExecutor(max_workers=1)
                running[pool.submit(worker, *args)] = (task, pool)
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                task, pool = running.pop(future)
                try:
                    entry = future.result()
                except Exception as exc:  # the worker process died
                    entry = crashed(task, exc)
                pool.shutdown(wait=False)
                entries.append(entry)
                partial.add(entry)
                report(task, entry)
                bar.update()
    return entries


class Checkpoint:
    """One JSON line per finished run, so a crash of the runner loses nothing; removed at the end."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("")
        self.path = path

    def add(self, entry: dict) -> None:
        with open(self.path, "a") as fh:
            fh.write(json.dumps(entry, default=float) + "\n")

    def close(self) -> None:
        self.path.unlink(missing_ok=True)


def finish(partial: Checkpoint, stem: Path, table: str) -> int:
    """End a study: drop its checkpoint, say where the results are, print the table (exit code 0)."""
    partial.close()
    logging.getLogger(__name__).info("results in %s.{json,csv,md,png}", stem)
    sys.stdout.write(table + "\n")
    return 0


def percent(x: float) -> str:
    """A fraction as "12.3 %" ("n/a" if it is not finite)."""
    import math

    return f"{100 * x:.1f} %" if math.isfinite(x) else "n/a"


def save_figure(fig, path: Path) -> None:
    """Write a study's figure (tight layout, 110 dpi) and release it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
