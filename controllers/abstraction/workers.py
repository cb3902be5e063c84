"""Where the offline stage's local syntheses run: here, in local worker processes, on Ray.

Every local controller of an offline stage is one reach-avoid problem (the posts on
its window, the target and avoid masks) and a pure function of it. The planner
(:meth:`~controllers.abstraction.planner.OfflinePlanner.plan_all`) keeps every
decision (routes, re-routes, the caches, the chaining of each robot's stages) in
its own process and sends only these problems out, so a stage solved anywhere is
bit for bit the stage solved here, and the controller cache is written by the
planner's process alone, under the same keys.

Choosing (:class:`Workers`, or the ``ZONOENV_WORKERS`` variable, read when an
option is left at None):

* ``Workers()`` / ``auto`` (the default): one worker process per core this process
  may run on (``os.sched_getaffinity``), each with one thread;
* ``Workers(1)`` / ``1``: everything in this process, no workers;
* ``Workers(n)`` / ``n``: ``n`` worker processes;
* ``Workers(backend=Backend.RAY)`` / ``ray``: Ray tasks of one CPU each (the
  ``dist`` extra) on the running Ray, or a local Ray started with every core;
  ``ray:ADDRESS`` (``ray:auto``, ``ray:ray://head:10001``) joins a cluster, whose
  workers need zonoenv installed.

Local workers are fresh interpreters (``python -m controllers.abstraction.worker_main``)
that talk over pipes: nothing of the caller's process is forked or re-imported (a
script without an ``if __name__ == "__main__"`` guard works), and a worker ends
with the end of its pipe, so none outlives the process that started it. They
start on the first synthesis that needs them and stay for the process's life
(idle workers use no CPU); :func:`shutdown` ends them sooner.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import os
import pickle
import queue
import subprocess
import sys
import threading
from concurrent.futures import Future
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.posts import UnicyclePosts
from controllers.abstraction.synthesis import ReachAvoidResult, solve_reach_avoid
from controllers.abstraction.synthesis_kernels import kernel_shares
from controllers.abstraction.worker_main import read_frame, write_frame
from controllers.errors import ControllerError
from controllers.threads import THREAD_ENV

ENV_VAR = "ZONOENV_WORKERS"


class Backend(Enum):
    """Where the workers are."""

    LOCAL = "local"
    """Worker processes on this machine."""
    RAY = "ray"
    """Ray tasks, on this machine or a cluster."""


@dataclass(frozen=True)
class Workers:
    """Where the local syntheses of an offline stage run.

    Attributes:
        count: local: worker processes (1: none, everything in this process); Ray: the
            tasks in flight at most. None: every core this process may use (local), or
            every CPU of the cluster (Ray).
        backend: :class:`Backend`.
        address: Ray only: a running cluster's address (``auto``,
            ``ray://head:10001``); None: the Ray this process runs, or a new local one.

    Raises:
        ControllerError: a count that is not a positive integer, a backend that is not
            a :class:`Backend`, or an address without Ray.
    """

    count: int | None = None
    backend: Backend = Backend.LOCAL
    address: str | None = None

    def __post_init__(self) -> None:
        c = self.count
        if c is not None and (isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 1):
            raise ControllerError(f"Workers: count must be an integer >= 1 or None, got {c!r}")
        if not isinstance(self.backend, Backend):
            raise ControllerError(
                f"Workers: backend must be a Backend ({', '.join(b.name for b in Backend)}), "
                f"got {self.backend!r}"
            )
        if self.address is not None and (
            self.backend is not Backend.RAY or not isinstance(self.address, str) or not self.address
        ):
            raise ControllerError(
                f"Workers: address is a Ray cluster's and needs backend=Backend.RAY, got "
                f"address={self.address!r} with {self.backend}"
            )
        if c is not None:
            object.__setattr__(self, "count", int(c))

    @classmethod
    def parse(cls, text: str, source: str = ENV_VAR) -> Workers:
        """``auto``, ``N``, ``ray`` or ``ray:ADDRESS`` (see the module docstring).

        Raises:
            ControllerError: naming ``source`` and the text.
        """
        value = text.strip()
        if value in ("", "auto"):
            return cls()
        if value == "ray":
            return cls(backend=Backend.RAY)
        if value.startswith("ray:") and len(value) > 4:
            return cls(backend=Backend.RAY, address=value[4:])
        if value.isdigit() and int(value) >= 1:
            return cls(int(value))
        raise ControllerError(
            f"{source}: must be auto, a number of worker processes >= 1, ray or "
            f"ray:ADDRESS, got {text!r}"
        )

    @classmethod
    def of(cls, value: Workers | int | str | None) -> Workers:
        """``value`` as :class:`Workers`; None reads ``ZONOENV_WORKERS`` (default ``auto``)."""
        if isinstance(value, Workers):
            return value
        if value is None:
            return cls.parse(os.environ.get(ENV_VAR, ""))
        if isinstance(value, str):
            return cls.parse(value, source="workers")
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ControllerError(
                f"workers must be a Workers, a number of processes >= 1, a string such as "
                f"'ray', or None, got {value!r}"
            )
        return cls(int(value))

    @property
    def serial(self) -> bool:
        """Whether everything runs in this process (one local worker, or one core)."""
        return self.backend is Backend.LOCAL and (self.count or local_cores()) == 1


def local_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return os.cpu_count() or 1


class SynthesisPool(Protocol):
    """Somewhere to solve local reach-avoid problems, ``size`` at a time."""

    size: int

    def submit(
        self, posts: UnicyclePosts, target: NDArray[np.bool_], avoid: NDArray[np.bool_]
    ) -> Future[ReachAvoidResult]:
        """Start ``solve_reach_avoid(posts, target, avoid)``; its future."""
        ...


def solve(
    posts: UnicyclePosts, target: NDArray[np.bool_], avoid: NDArray[np.bool_]
) -> ReachAvoidResult:
    """:func:`~controllers.abstraction.synthesis.solve_reach_avoid`: what a Ray task runs."""
    return solve_reach_avoid(posts, target, avoid)


class LocalPool:
    """``size`` worker processes on this machine, fed by one thread each from one queue.

    Args:
        size: the number of workers (started on the first :meth:`submit`).
    """

    def __init__(self, size: int):
        self.size = int(size)
        self._queue: queue.SimpleQueue[tuple[Future, tuple] | None] = queue.SimpleQueue()
        self._threads: list[threading.Thread] = []
        self._procs: list[subprocess.Popen | None] = [None] * self.size
        self._lock = threading.Lock()
        self._closed = False
        self._compiled = threading.Barrier(self.size)
        self.solved = 0  # problems solved by the workers so far

    def submit(
        self, posts: UnicyclePosts, target: NDArray[np.bool_], avoid: NDArray[np.bool_]
    ) -> Future[ReachAvoidResult]:
        """Queue one problem for the next free worker."""
        with self._lock:
            if self._closed:
                raise ControllerError("LocalPool: the pool is shut down")
            if not self._threads:
                for slot in range(self.size):
                    t = threading.Thread(
                        target=self._serve, args=(slot,), name=f"synthesis-{slot}", daemon=True
                    )
                    t.start()
                    self._threads.append(t)
        future: Future[ReachAvoidResult] = Future()
        self._queue.put((future, (posts, target, avoid)))
        return future

    def _start(self, slot: int) -> subprocess.Popen:
        proc = self._procs[slot]
        if proc is None or proc.poll() is not None:
            proc = self._procs[slot] = subprocess.Popen(
                [sys.executable, "-m", "controllers.abstraction.worker_main"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                env=_worker_environment(),
                close_fds=True,
            )
        return proc

    def _compile(self, slot: int) -> None:
        """Have worker ``slot`` compile its share of the synthesis kernels
        (:func:`~controllers.abstraction.synthesis_kernels.kernel_shares`) and wait until
        every worker has: each then loads the others' from numba's disk cache rather
        than compiling all of them again (on a cold start, every worker compiled every
        kernel at once). A worker that fails here breaks the wait; the others go on and
        compile what they lack on first use, as before."""
        share = kernel_shares(self.size)[slot]
        try:
            proc = self._start(slot)
            write_frame(proc.stdin, ("compile", share))
            data = read_frame(proc.stdout)
            ok = data is not None and pickle.loads(data)[1] is True
        except Exception:  # a broken pipe (the worker died), or its answer unreadable
            ok = False
        if not ok:
            self._compiled.abort()
            return
        with contextlib.suppress(threading.BrokenBarrierError):
            self._compiled.wait()

    def _serve(self, slot: int) -> None:
        """Feed worker ``slot`` one problem at a time until :meth:`close` (after its
        share of the first compilation, :meth:`_compile`)."""
        self._compile(slot)
        while True:
            item = self._queue.get()
            if item is None:
                return
            future, job = item
            if not future.set_running_or_notify_cancel():
                continue
            try:
                proc = self._start(slot)
                write_frame(proc.stdin, (0, *job))
                data = read_frame(proc.stdout)
            except OSError:  # a broken pipe: the worker died before reading it all
                data = None
            if data is None:
                code = proc.wait()
                self._procs[slot] = None
                future.set_exception(
                    ControllerError(
                        f"synthesis worker process {proc.pid} died (exit status {code}) while "
                        "solving a local problem (out of memory? see ZONOENV_MEMORY_LIMIT)"
                    )
                )
                continue
            _, ok, payload = pickle.loads(data)
            if ok:
                with self._lock:
                    self.solved += 1
                future.set_result(payload)
            else:
                name, message = payload
                future.set_exception(ControllerError(f"synthesis worker: {name}: {message}"))

    def close(self) -> None:
        """End the workers (they finish the problem at hand first) and their threads."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        for _ in self._threads:
            self._queue.put(None)
        for t in self._threads:
            t.join(timeout=60)
        for proc in self._procs:
            if proc is not None:
                for stream in (proc.stdin, proc.stdout):
                    if stream is not None:
                        stream.close()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:  # pragma: no cover - a stuck worker
                    proc.kill()
                    proc.wait()


class RayPool:
    """Ray tasks of one CPU each.

    Args:
        count: tasks in flight at most (default: the cluster's CPUs).
        address: a running cluster's address; None: the Ray this process runs, or a
            new local one with every core (stopped at exit).

    Raises:
        ControllerError: Ray is not installed.
    """

    def __init__(self, count: int | None, address: str | None):
        try:
            import ray
        except ImportError as err:
            raise ControllerError(
                "Workers(backend=Backend.RAY) needs Ray: pip install 'zonoenv[dist]'"
            ) from err
        if not ray.is_initialized():
            runtime_env = {"env_vars": {**THREAD_ENV, **_zonoenv_variables()}}
            kwargs: dict[str, Any] = {"logging_level": logging.WARNING, "runtime_env": runtime_env}
            if address is None:
                kwargs.update(num_cpus=count or local_cores(), include_dashboard=False)
            ray.init(address=address, **kwargs)
        self.size = count or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._task = ray.remote(num_cpus=1, max_retries=1)(solve)
        self.submitted = 0  # tasks started so far

    def submit(
        self, posts: UnicyclePosts, target: NDArray[np.bool_], avoid: NDArray[np.bool_]
    ) -> Future[ReachAvoidResult]:
        """Start one task; its result as a concurrent future."""
        self.submitted += 1
        return self._task.remote(posts, target, avoid).future()

    def alive(self) -> bool:
        """Whether the Ray this pool submits to still runs."""
        import ray

        return ray.is_initialized()

    def close(self) -> None:
        """Nothing to end: Ray's workers are Ray's."""


_POOLS: dict[Workers, LocalPool | RayPool] = {}
_POOLS_LOCK = threading.Lock()


def pool_for(workers: Workers) -> SynthesisPool | None:
    """The shared pool of ``workers`` (made on first use), or None to solve in this process.

    One local pool is kept per process: asking for another size ends the old one.
    """
    if workers.serial:
        return None
    with _POOLS_LOCK:
        pool = _POOLS.get(workers)
        if isinstance(pool, RayPool) and not pool.alive():
            pool = None  # Ray was shut down since: join (or start) it again
        if pool is None:
            if workers.backend is Backend.RAY:
                pool = RayPool(workers.count, workers.address)
            else:
                for key in [k for k in _POOLS if k.backend is Backend.LOCAL]:
                    _POOLS.pop(key).close()
                pool = LocalPool(workers.count or local_cores())
            _POOLS[workers] = pool
        return pool


def shutdown() -> None:
    """End every local worker process of this process (a later synthesis starts new ones)."""
    with _POOLS_LOCK:
        pools = list(_POOLS.values())
        _POOLS.clear()
    for pool in pools:
        pool.close()


atexit.register(shutdown)


def _zonoenv_variables() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k.startswith("ZONOENV_")}
    env[ENV_VAR] = "1"  # a worker never starts workers of its own
    env["ZONOENV_PROGRESS"] = "0"
    return env


def _worker_environment() -> dict[str, str]:
    """This process's environment, one thread, and ``controllers`` first on the path."""
    root = str(Path(__file__).resolve().parents[2])
    path = os.environ.get("PYTHONPATH")
    env = {**os.environ, **THREAD_ENV, "NUMBA_NUM_THREADS": "1", **_zonoenv_variables()}
    env["PYTHONPATH"] = root if not path else os.pathsep.join([root, path])
    return env


__all__ = [
    "ENV_VAR",
    "Backend",
    "LocalPool",
    "RayPool",
    "SynthesisPool",
    "Workers",
    "local_cores",
    "pool_for",
    "shutdown",
]
