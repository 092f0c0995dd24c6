"""``contactplan generate``: make (or continue) a demonstration dataset.

Draws k = 0, 1, 2, … are executed on the engine, ``workers`` at a time, and resolved in
draw order: a successful one (or any recorded one with ``keep_failures``) is appended
to the dataset and committed, then journaled; a failure is journaled only. The run
stops when the dataset holds ``episodes`` episodes, or when ``max_attempts`` draws are
resolved. Results that finish before an earlier draw are staged on disk until their
turn. The dataset therefore holds the first ``episodes`` successful draws, whatever the
engine, the number of workers or the number of sittings — a run killed at any moment and
started again (the same command, or ``--resume``) makes the same dataset as one that was
never interrupted, losing only the episodes that were running.

A draw is started only while the dataset may still need it: while the episodes
committed, the finished draws that will be kept and the running ones, all before it,
are fewer than the target. No work goes to draws the dataset will not take.
"""

from __future__ import annotations

import logging
import shutil
import statistics
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

from contactplan.datagen.engines import make_engine
from contactplan.datagen.episode import EpisodeOptions, EpisodeResult, EpisodeStatus, execute
from contactplan.datagen.formats import create_store, episode_metadata, open_store, remove_partials
from contactplan.datagen.manifest import FOLDER, DirectoryLock, Journal, Manifest, Staging, check_target, write_manifest
from contactplan.datagen.spec import DatasetSpec, RunOptions
from contactplan.datagen.tasks import draw_task

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GenerationReport:
    """The outcome of a run (counts over every sitting unless named for this run).

    Attributes:
        out: the dataset directory.
        dataset_format: its format.
        episodes, steps: episodes and frames in the dataset.
        target: the episodes asked for.
        draws: draws resolved (successful or not).
        new_episodes: episodes this run added.
        failures: failed draws by status.
        success_rate: successful draws / draws.
        wall_time_s: this run's wall time.
        episodes_per_hour: this run's new episodes per hour of wall time.
        cpu_s_per_draw: median CPU time of this run's draws (s).
        complete: whether the dataset holds the target.
    """

    out: str
    dataset_format: str
    episodes: int
    steps: int
    target: int
    draws: int
    new_episodes: int
    failures: dict = field(default_factory=dict)
    success_rate: float = 0.0
    wall_time_s: float = 0.0
    episodes_per_hour: float = 0.0
    cpu_s_per_draw: float | None = None
    complete: bool = False

    def to_json(self) -> dict:
        return asdict(self)


def _store_ready(root: Path, dataset_format: str) -> bool:
    marker = "meta/episode_ends/.zarray" if dataset_format == "zarr" else "meta/info.json"
    return (Path(root) / marker).exists()


def _open_dataset(out: Path, manifest: Manifest):
    """The store of ``out`` (created, or re-created when a run died while creating it)."""
    if _store_ready(out, manifest.dataset_format):
        return open_store(out, manifest, "r+")
    for child in out.iterdir():
        if child.name != FOLDER:
            shutil.rmtree(child) if child.is_dir() else child.unlink()
    return create_store(out, manifest)


def _entry(result: EpisodeResult, kept: bool) -> dict:
    return {
        "episode_id": result.task.episode_id, "status": result.status.value, "kept": kept, "message": result.message,
        "plan_cost": result.plan_cost, "lower_bound": result.lower_bound, "slider": result.task.slider_name,
        "final_position_error_m": result.final_position_error_m, "final_angle_error_rad": result.final_angle_error_rad,
        "replans": result.replans, "attempts": result.attempts, "times": result.times,
        "steps": None if result.data is None else result.data.length,
    }


def _repair_journal(journal: Journal, store) -> dict[int, dict]:
    """Journal entries, with those of committed episodes whose line a killed run did not write."""
    entries = journal.entries()
    for meta in store.metadata():
        episode_id = int(meta["episode_id"])
        if episode_id not in entries:
            status = EpisodeStatus.SUCCESS if bool(meta["success"]) else EpisodeStatus.OFF_GOAL
            entry = {"episode_id": episode_id, "status": status.value, "kept": True, "recovered": True, "times": {}}
            journal.append(entry)
            entries[episode_id] = entry
    return entries


class _Run:
    """The state of one run over a dataset directory (see module docstring)."""

    def __init__(self, spec: DatasetSpec, options: RunOptions, store, journal: Journal, staging: Staging) -> None:
        self.spec, self.options, self.store, self.journal, self.staging = spec, options, store, journal, staging
        self.entries = _repair_journal(journal, store)
        self.cursor = next(k for k in range(len(self.entries) + 1) if k not in self.entries)
        self.ready: dict[int, EpisodeResult] = {}
        for episode_id in staging.ids():
            result = staging.take(episode_id) if episode_id >= self.cursor else None
            if result is None:
                staging.drop(episode_id)
            else:
                self.ready[episode_id] = result
        self.running: set[int] = set()
        self.new_episodes, self.cpu = 0, []

    def keeps(self, result: EpisodeResult) -> bool:
        return result.data is not None and (result.success or self.spec.keep_failures)

    def commit_ready(self) -> int:
        """Commit the ready results next in draw order; returns how many joined the dataset."""
        added = 0
        while self.cursor in self.ready and self.store.num_episodes < self.options.episodes:
            result = self.ready.pop(self.cursor)
            kept = self.keeps(result)
            if kept:
                self.store.append(episode_metadata(result), result.data)
                added += 1
            entry = _entry(result, kept)
            self.journal.append(entry)
            self.entries[self.cursor] = entry
            self.staging.drop(self.cursor)
            self.cursor += 1
        self.new_episodes += added
        return added

    def next_draw(self) -> int | None:
        """The next draw to run, if the dataset may need it: the first draw from the cursor
        on that is neither finished nor running, while the episodes committed, plus those
        finished draws that will be kept, plus the running ones, are fewer than the target."""
        expected = self.store.num_episodes
        for episode_id in range(self.cursor, self.options.attempt_limit):
            if expected >= self.options.episodes:
                return None
            if episode_id in self.ready:
                expected += self.keeps(self.ready[episode_id])
            elif episode_id in self.running:
                expected += 1
            else:
                return episode_id
        return None

    def receive(self, result: EpisodeResult) -> None:
        self.running.discard(result.task.episode_id)
        self.ready[result.task.episode_id] = result
        self.cpu.append(result.times.get("cpu"))
        if result.task.episode_id != self.cursor:
            self.staging.put(result)
        if not result.success:
            log.info("draw %d: %s: %s", result.task.episode_id, result.status.value, result.message)


def _drive(run: _Run, engine, bar) -> None:
    """Submit, receive and commit until the target or the draw limit is reached."""
    while True:
        bar.update(run.commit_ready())
        draws = len(run.entries)
        ok = sum(e["status"] == EpisodeStatus.SUCCESS.value for e in run.entries.values())
        bar.set_postfix(draws=draws, failed=draws - ok, success=f"{ok / draws:.0%}" if draws else "-")
        if run.store.num_episodes >= run.options.episodes:
            return
        while engine.in_flight < run.options.workers and (episode_id := run.next_draw()) is not None:
            engine.submit(draw_task(run.spec, episode_id))
            run.running.add(episode_id)
        if engine.in_flight == 0:
            return
        for result in engine.wait():
            run.receive(result)


def generate(
    spec: DatasetSpec, options: RunOptions, out: Path, log_level: int = logging.WARNING, work: Callable = execute
) -> GenerationReport:
    """Make the dataset ``spec`` in ``out`` until it holds ``options.episodes`` episodes
    (see module docstring); ``log_level`` is the episodes' processes' log level, ``work``
    what each episode's process runs (:func:`~contactplan.datagen.episode.execute`).

    Raises:
        InputError: before anything is written — an ``out`` that holds
            something else (another dataset, or files that are not one), an engine that
            cannot start (an unreachable Ray address).
    """
    from tqdm import tqdm

    out = Path(out)
    manifest = Manifest(spec.format, spec)
    continuing = check_target(out, manifest)
    episode_options = EpisodeOptions(spec, log_level)
    engine = make_engine(options.engine, options.workers, episode_options, options.retries, options.address, work)
    started = time.perf_counter()
    try:
        out.mkdir(parents=True, exist_ok=True)
        if not continuing:
            remove_partials(out / FOLDER)
            write_manifest(out, manifest)
        lock = DirectoryLock(out)
        try:
            store = _open_dataset(out, manifest)
            run = _Run(spec, options, store, Journal(out), Staging(out))
            with tqdm(total=options.episodes, initial=min(store.num_episodes, options.episodes), unit="ep", desc="episodes",
                      disable=not options.progress, dynamic_ncols=True) as bar:
                _drive(run, engine, bar)
        finally:
            lock.release()
    finally:
        engine.close()
    return _report(run, out, spec, options, time.perf_counter() - started)


def _report(run: _Run, out: Path, spec: DatasetSpec, options: RunOptions, wall_s: float) -> GenerationReport:
    entries = list(run.entries.values())
    failures: dict[str, int] = {}
    for entry in entries:
        if entry["status"] != EpisodeStatus.SUCCESS.value:
            failures[entry["status"]] = failures.get(entry["status"], 0) + 1
    successes = len(entries) - sum(failures.values())
    ends = run.store.num_episodes
    cpu = [c for c in run.cpu if c is not None]
    report = GenerationReport(
        out=str(out), dataset_format=spec.format, episodes=ends, steps=run.store.num_steps, target=options.episodes,
        draws=len(entries), new_episodes=run.new_episodes, failures=failures,
        success_rate=successes / len(entries) if entries else 0.0, wall_time_s=wall_s,
        episodes_per_hour=3600.0 * run.new_episodes / wall_s if wall_s > 0 else 0.0,
        cpu_s_per_draw=statistics.median(cpu) if cpu else None, complete=ends >= options.episodes,
    )
    if not report.complete:
        log.warning("the dataset holds %d of %d episodes after %d draws (limit %d)", ends, options.episodes, len(entries), options.attempt_limit)
    return report

