"""Where episodes run: a local pool (default) or Ray tasks.

Both engines run :func:`contactplan.datagen.episode.run_episode` for each submitted task,
that is, every attempt of an episode in a fresh child interpreter; they differ only in
where that happens, so the same task gives the same result on either.

* :class:`LocalEngine` — a ``concurrent.futures`` thread pool of ``workers`` threads on
  this machine, each waiting on its episode's child process. Nothing to start.
* :class:`RayEngine` — one Ray task per episode (one CPU each) on a local Ray started
  for the run (``num_cpus = workers``), or on the cluster at ``address``. Ray retries a
  task whose worker was lost (``max_retries``), which covers a node going away.
"""

from __future__ import annotations

import logging
import socket
from typing import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait

from contactplan.datagen.episode import EpisodeOptions, EpisodeResult, EpisodeStatus, execute, run_episode
from contactplan.datagen.tasks import EpisodeTask
from contactplan.errors import InputError

log = logging.getLogger(__name__)


class LocalEngine:
    """Episodes in child processes of this one, ``workers`` at a time."""

    name = "local"

    def __init__(self, workers: int, options: EpisodeOptions, retries: int = 1, work: Callable = execute) -> None:
        self.options, self.retries, self.work = options, retries, work
        self.pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="episode")
        self.pending: dict[Future, EpisodeTask] = {}

    @property
    def in_flight(self) -> int:
        return len(self.pending)

    def submit(self, task: EpisodeTask) -> None:
        self.pending[self.pool.submit(run_episode, task, self.options, self.retries, self.work)] = task

    def wait(self) -> list[EpisodeResult]:
        """Block until at least one episode is done; their results."""
        done, _ = wait(list(self.pending), return_when=FIRST_COMPLETED)
        results = []
        for future in done:
            task = self.pending.pop(future)
            try:
                results.append(future.result())
            except Exception as exc:  # a bug in the runner must not end the run
                results.append(EpisodeResult(task, EpisodeStatus.INTERNAL_ERROR, repr(exc)))
        return results

    def close(self) -> None:
        for future in self.pending:
            future.cancel()
        self.pool.shutdown(wait=True, cancel_futures=True)


def check_address(address: str, timeout_s: float = 5.0) -> None:
    """Raise InputError if nothing listens at a ``host:port`` Ray address."""
    if address in ("auto", "local") or "://" in address:
        return
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout_s):
            pass
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot reach the Ray cluster at {address!r}: {exc}") from None


class RayEngine:
    """Episodes as Ray tasks (see module docstring)."""

    name = "ray"

    def __init__(
        self, workers: int, options: EpisodeOptions, retries: int = 1, address: str | None = None, work: Callable = execute
    ) -> None:
        try:
            import ray
        except ImportError:
            raise InputError("--engine ray needs Ray: pip install 'contactplan[ray]'.") from None
        self.ray, self.options, self.retries, self.work = ray, options, retries, work
        self.started = not ray.is_initialized()
        if self.started:
            if address is not None:
                check_address(address)
            kwargs = {"address": address} if address else {"num_cpus": workers, "include_dashboard": False}
            try:
                ray.init(log_to_driver=False, configure_logging=False, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise InputError(f"cannot start or reach Ray{f' at {address!r}' if address else ''}: {exc}") from None
        self.remote = ray.remote(num_cpus=1, max_retries=2)(run_episode)
        self.pending: dict = {}

    @property
    def in_flight(self) -> int:
        return len(self.pending)

    def submit(self, task: EpisodeTask) -> None:
        self.pending[self.remote.remote(task, self.options, self.retries, self.work)] = task

    def wait(self) -> list[EpisodeResult]:
        """Block until at least one episode is done; their results (a task Ray could not
        finish, its worker lost every time, is a ``CRASHED`` episode)."""
        done, _ = self.ray.wait(list(self.pending), num_returns=1)
        results = []
        for ref in done:
            task = self.pending.pop(ref)
            try:
                results.append(self.ray.get(ref))
            except Exception as exc:
                results.append(EpisodeResult(task, EpisodeStatus.CRASHED, f"Ray could not run the episode: {exc!r}"))
        return results

    def close(self) -> None:
        for ref in self.pending:
            self.ray.cancel(ref, force=True)
        self.pending = {}
        if self.started:
            self.ray.shutdown()


def make_engine(name: str, workers: int, options: EpisodeOptions, retries: int, address: str | None, work: Callable = execute):
    """The engine ``name`` ("local" or "ray") running ``work`` for each attempt (see
    :func:`~contactplan.datagen.episode.run_episode`); InputError if it cannot start."""
    if name == "ray":
        return RayEngine(workers, options, retries, address, work)
    return LocalEngine(workers, options, retries, work)
