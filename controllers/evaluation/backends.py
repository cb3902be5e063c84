"""Where episodes run: a local process pool, or Ray tasks (local or on a cluster).

Both backends take the episodes to run and yield ``(spec, record)`` as each
finishes, in completion order; the caller stores them. They keep at most a
few episodes in flight (``W`` for the pool, ``2 W`` for Ray), so an interrupted
sweep loses only those; they run them in :mod:`~controllers.evaluation.scheduling`'s
order (the process pool also keeps each worker to its affinity group); and
they never raise for a failing episode:

* an episode that raises is recorded by :func:`~controllers.evaluation.runner.run_task`;
* a worker process that dies (killed, out of memory, a crash in native code)
  is replaced, and its episode is run once more in the new worker; if it
  kills that one too, it is recorded as an error (``worker process died``)
  and the sweep goes on;
* a Ray task that fails at the system level (its worker died twice: Ray
  retries once) is recorded as an error with Ray's message.

Every worker runs with one BLAS/OpenMP thread and one torch thread, so ``W``
workers use ``W`` cores. Ray is imported only by :class:`RayBackend`.

Pool workers are started with ``spawn`` as the driver's own children, and
die with it: a parent-death signal on Linux and a watchdog thread everywhere
(:func:`~controllers.evaluation.runner.die_with_parent`); the multiprocessing
resource tracker ends when the last of them is gone. So a driver killed with
SIGKILL leaves no process behind (a local Ray's processes are Ray's own).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import traceback
from collections import deque
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from controllers.evaluation.episodes import EpisodeSpec
from controllers.evaluation.errors import BenchError
from controllers.evaluation.runner import (
    THREAD_ENV,
    error_record,
    init_worker,
    run_task,
    worker_environment,
)
from controllers.evaluation.scheduling import AffinityQueue, execution_order

BACKENDS = ("process", "ray")

_WORKER_DIED = (
    "worker process died while running this episode, twice "
    "(killed, out of memory, or a crash in native code)"
)


def _mp_context() -> multiprocessing.context.BaseContext:
    """``spawn``: workers that share no state with the driver and are its own children.

    Not ``forkserver``: its server, and the workers it forks, are not children
    of the driver, so a driver killed with SIGKILL would leave them running.
    Spawned workers are the driver's children; each sets a parent-death signal
    and a watchdog (:func:`~controllers.evaluation.runner.init_worker`), and
    the resource tracker exits once every process holding its pipe is gone.
    """
    return multiprocessing.get_context("spawn")


@dataclass
class _Worker:
    """One worker process (a one-process executor, so that we choose what it runs)."""

    executor: ProcessPoolExecutor
    group: tuple | None = None
    spec: EpisodeSpec | None = None
    future: Future | None = None


class ProcessBackend:
    """Episodes on ``workers`` local processes, dealt out by affinity group.

    Each worker is its own one-process executor, so the backend decides which
    worker runs which episode (:class:`~controllers.evaluation.scheduling.AffinityQueue`)
    and knows which episode was running when a worker died.

    Args:
        workers: number of worker processes (``>= 1``).
    """

    name = "process"

    def __init__(self, workers: int):
        if workers < 1:
            raise BenchError(f"--workers must be >= 1, got {workers!r}")
        self.workers = workers
        self._pool: list[_Worker] = []

    def _executor(self) -> ProcessPoolExecutor:
        os.environ.update(THREAD_ENV)  # inherited by the workers before they import numpy
        return ProcessPoolExecutor(
            max_workers=1,
            mp_context=_mp_context(),
            initializer=init_worker,
            initargs=(worker_environment(), os.getpid()),
        )

    def run(self, specs: Sequence[EpisodeSpec]) -> Iterator[tuple[EpisodeSpec, dict[str, Any]]]:
        """Run ``specs``; yield ``(spec, record)`` as each finishes."""
        queue = AffinityQueue(specs)
        crashed: set[tuple] = set()  # episodes that killed a worker once
        self._pool = [_Worker(self._executor()) for _ in range(min(self.workers, len(queue)))]
        while True:
            for w in self._pool:
                if w.future is None:
                    held = {o.group for o in self._pool if o.future is not None}
                    nxt = queue.take(w.group, held)
                    if nxt is not None:
                        w.spec, w.group = nxt
                        w.future = w.executor.submit(run_task, w.spec)
            busy = {w.future: (w, w.spec) for w in self._pool if w.future is not None}
            if not busy:
                break
            done, _ = wait(busy, return_when=FIRST_COMPLETED)
            for fut in done:
                w, spec = busy[fut]
                w.spec, w.future = None, None
                try:
                    record = fut.result()
                except BrokenProcessPool:  # the worker died running ``spec``
                    _shutdown(w.executor, kill=True)
                    w.executor, w.group = self._executor(), None
                    if spec.key not in crashed:  # once more, in a fresh worker
                        crashed.add(spec.key)
                        queue.push_front(spec)
                        continue
                    record = error_record(spec, _WORKER_DIED, "")
                except Exception as err:  # e.g. a spec or record that does not pickle
                    record = error_record(spec, err, traceback.format_exc())
                yield spec, record
        self.close(kill=False)

    def close(self, kill: bool = True) -> None:
        """Stop the workers; with ``kill``, terminate running ones at once (Ctrl-C)."""
        pool, self._pool = self._pool, []
        for w in pool:
            _shutdown(w.executor, kill)


def _shutdown(executor: ProcessPoolExecutor, kill: bool) -> None:
    """Shut ``executor`` down; with ``kill``, terminate its process instead of waiting."""
    processes = list((getattr(executor, "_processes", None) or {}).values()) if kill else []
    executor.shutdown(wait=not kill, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)


class RayBackend:
    """Episodes as Ray tasks, one CPU each.

    Args:
        workers: local Ray: the CPUs it is started with (``ray.init(num_cpus=W)``);
            cluster: the tasks run at once (default: the cluster's CPUs).
        address: a running cluster's address (``ray://host:10001``, ``auto``);
            None starts a local Ray for the sweep and stops it afterwards.
    """

    name = "ray"

    def __init__(self, workers: int | None, address: str | None = None):
        if workers is not None and workers < 1:
            raise BenchError(f"--workers must be >= 1, got {workers!r}")
        self.workers = workers
        self.address = address
        self._started = False
        self._in_flight: dict[Any, EpisodeSpec] = {}

    def _init(self) -> Any:
        try:
            import ray
        except ImportError as err:
            raise BenchError(
                "--backend ray needs Ray: pip install 'zonoenv[dist]' (or pip install ray)"
            ) from err
        if not ray.is_initialized():
            runtime_env = {"env_vars": worker_environment()}
            if self.address:
                ray.init(
                    address=self.address, runtime_env=runtime_env, logging_level=logging.WARNING
                )
            else:
                ray.init(
                    num_cpus=self.workers or os.cpu_count() or 1,
                    include_dashboard=False,
                    runtime_env=runtime_env,
                    logging_level=logging.WARNING,
                )
                self._started = True
        if self.workers is None:
            self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        return ray

    def run(self, specs: Sequence[EpisodeSpec]) -> Iterator[tuple[EpisodeSpec, dict[str, Any]]]:
        """Run ``specs``; yield ``(spec, record)`` as each finishes."""
        if not specs:
            return
        ray = self._init()
        task = ray.remote(num_cpus=1, max_retries=1)(run_task)
        queue = deque(execution_order(specs, by_layout=False))
        in_flight = self._in_flight
        limit = 2 * (self.workers or 1)
        while queue or in_flight:
            while queue and len(in_flight) < limit:
                spec = queue.popleft()
                in_flight[task.remote(spec)] = spec
            ready, _ = ray.wait(list(in_flight), num_returns=1)
            for ref in ready:
                spec = in_flight.pop(ref)
                try:
                    record = ray.get(ref)
                except ray.exceptions.RayError as err:
                    record = error_record(spec, f"Ray task failed: {type(err).__name__}", str(err))
                yield spec, record

    def close(self, kill: bool = True) -> None:
        """Cancel what is in flight; stop the local Ray if this backend started it."""
        import sys

        ray = sys.modules.get("ray")
        if ray is None:
            return
        for ref in list(self._in_flight):
            with contextlib.suppress(Exception):  # already finished, or the cluster is gone
                ray.cancel(ref, force=True)
        self._in_flight.clear()
        if self._started:
            ray.shutdown()
            self._started = False


def make_backend(name: str, workers: int | None, address: str | None = None) -> Any:
    """The backend called ``name`` (``process`` or ``ray``).

    Raises:
        BenchError: unknown name, bad worker count, or ``address`` without Ray.
    """
    if name == "process":
        if address:
            raise BenchError(f"--address {address!r} needs --backend ray, got --backend {name!r}")
        return ProcessBackend(workers or os.cpu_count() or 1)
    if name == "ray":
        return RayBackend(workers, address)
    raise BenchError(f"--backend must be one of {', '.join(BACKENDS)}, got {name!r}")


__all__ = ["BACKENDS", "ProcessBackend", "RayBackend", "make_backend"]
