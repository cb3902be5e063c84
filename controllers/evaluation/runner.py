"""One benchmark episode in a worker: build the env, roll the policy, measure.

:func:`run_task` is what a worker process (or Ray task) runs. It never raises
for a failing episode: the record then has ``status = "error"`` and the
traceback, and the sweep goes on.

Within a worker, one policy object is kept per ``(policy, scenario)`` and
reused across its episodes (``reset`` is called before each), so the
abstraction controllers keep their offline stage. An object is made for one
layout (scenario fingerprint) and never carried over to another: a ``random``
scenario's episodes each get a new one, and the old one is dropped, so no
state of one layout leaks into another's episodes and memory stays bounded.
Envs are kept the same way, per scenario and env options. At most
:data:`MAX_CACHED` of each are kept. An episode that fails drops its policy
object, so a broken state is never carried into the next one.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sys
import threading
import time
import traceback
from collections import OrderedDict
from datetime import datetime, timezone
from typing import Any

import numpy as np

from controllers.base import rollout as episode_steps
from controllers.evaluation.episodes import EpisodeSpec, resolve_scenario
from controllers.evaluation.metrics import (
    Contact,
    EpisodeTrace,
    episode_metrics,
    number,
    policy_stats,
    robot_metrics,
    timing_metrics,
)
from controllers.evaluation.policies import make_policy
from controllers.evaluation.store import RECORD_VERSION
from controllers.threads import THREAD_ENV

MAX_CACHED = 8


_POLICIES: OrderedDict[tuple, tuple[str, Any]] = OrderedDict()
_ENVS: OrderedDict[tuple, tuple[str, Any]] = OrderedDict()


def limit_threads() -> None:
    """One thread per worker: the BLAS/OpenMP variables, and torch if it is loaded."""
    os.environ.update(THREAD_ENV)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)
        with contextlib.suppress(RuntimeError):  # already set, or parallel work has started
            torch.set_num_interop_threads(1)


def worker_environment() -> dict[str, str]:
    """The environment variables a worker gets from the driver: the thread limits
    and every ``ZONOENV_*`` variable (the controller cache folder, progress)."""
    env = {k: v for k, v in os.environ.items() if k.startswith("ZONOENV_")}
    env["ZONOENV_PROGRESS"] = "0"  # workers draw no progress bars of their own
    # an episode's offline stage synthesises in its own worker, not in a pool of its own
    # beside the bench's W workers (unless the driver's environment asks for one)
    env.setdefault("ZONOENV_WORKERS", "1")
    return {**env, **THREAD_ENV}


def init_worker(environment: dict[str, str] | None = None, parent: int | None = None) -> None:
    """Process-pool initializer: the driver's :func:`worker_environment`, one thread, and
    the worker's death with its driver ``parent`` (a PID; see :func:`die_with_parent`)."""
    if environment:
        os.environ.update(environment)
    if parent is not None:
        die_with_parent(parent)
    limit_threads()


WATCHDOG_PERIOD_S = 0.5
"""[s] how often a worker's watchdog looks whether its driver is still there."""

_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def die_with_parent(parent: int) -> None:
    """End this process when the process ``parent`` (its driver) ends, even by SIGKILL.

    On Linux the kernel sends SIGKILL to the worker when its parent dies
    (``prctl(PR_SET_PDEATHSIG)``); on every system a daemon thread also looks
    every :data:`WATCHDOG_PERIOD_S` whether the worker's parent is still
    ``parent`` (an orphan is re-parented) and exits the process at once if
    not. A parent that died before this call is caught by the first look.
    (Linux sends the signal when the parent *thread* that started the worker
    ends; the process pool starts its workers from the thread that submits
    episodes, which outlives them.)
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_PERIOD_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="zonoenv-bench-watchdog", daemon=True).start()


def _cached(cache: OrderedDict, key: Any, version: str, make: Any) -> Any:
    """The object cached under ``key`` if it was made for ``version``, else a new one.

    One object per key: an object of another version (another layout) is
    dropped, never reused, and at most :data:`MAX_CACHED` keys are kept.
    """
    held = cache.get(key)
    if held is not None and held[0] == version:
        cache.move_to_end(key)
        return held[1]
    cache.pop(key, None)
    value = make()
    cache[key] = (version, value)
    while len(cache) > MAX_CACHED:
        cache.popitem(last=False)
    return value


def _make_policy(name: str) -> Any:
    policy = make_policy(name)
    limit_threads()  # the policy may have imported torch
    return policy


def _env_for(spec: EpisodeSpec) -> Any:
    import zonoenv

    scenario = resolve_scenario(spec.scenario, spec.seed)
    return _cached(
        _ENVS,
        (spec.scenario, spec.env_options),
        scenario.fingerprint(),
        lambda: zonoenv.parallel_env(scenario, **spec.options()),
    )


def rollout(env: Any, policy: Any, seed: int) -> tuple[EpisodeTrace, float]:
    """Run the episode of ``seed`` to its end (:func:`controllers.base.rollout`) and trace it.

    Returns:
        The trace and the wall time of ``policy.reset`` [s].
    """
    names = list(env.possible_agents)
    index = {a: i for i, a in enumerate(names)}
    n = len(names)
    poses: list[np.ndarray] = []
    actions: list[np.ndarray] = []
    act_seconds: list[float] = []
    contacts: list[Contact] = []
    reached_step = np.full(n, -1, dtype=np.int64)
    failed_step = np.full(n, -1, dtype=np.int64)  # LTLf tasks: the automaton's dead state
    truncated = False
    reset_s = 0.0
    for step in episode_steps(env, policy, seed):
        poses.append(np.array(env.poses, dtype=np.float64))
        if step.number == 0:
            reset_s = step.seconds
            continue
        act_seconds.append(step.seconds)
        row = np.full((n, 2), np.nan)
        for a in step.live:
            if step.seen_infos[a].get("active", True):
                row[index[a]] = np.asarray(step.actions[a], dtype=np.float64)
        actions.append(row)
        for a in step.live:
            i = index[a]
            for c in step.infos[a].get("collisions", ()):
                contacts.append(Contact(step.number, i, str(c["other"]), float(c["time"])))
            if step.terminations[a] and step.infos[a].get("reached", False) and reached_step[i] < 0:
                reached_step[i] = step.number
            if step.infos[a].get("task_failed", False) and failed_step[i] < 0:
                failed_step[i] = step.number
            if step.truncations[a] and not step.terminations[a]:
                truncated = True
    trace = EpisodeTrace(
        names=names,
        tau=float(env.tau),
        radii=np.array([r.radius for r in env.scenario.robots], dtype=np.float64),
        start_times=np.asarray(env.start_times, dtype=np.float64),
        poses=np.asarray(poses),
        actions=np.asarray(actions).reshape(-1, n, 2),
        reached_step=reached_step,
        failed_step=failed_step if env.scenario.has_tasks else np.zeros(0, dtype=np.int64),
        contacts=contacts,
        truncated=truncated,
        act_seconds=np.asarray(act_seconds),
    )
    return trace, reset_s


def _base_record(spec: EpisodeSpec) -> dict[str, Any]:
    return {
        "version": RECORD_VERSION,
        "scenario": spec.scenario,
        "policy": spec.policy,
        "index": spec.index,
        "seed": spec.seed,
    }


def run_episode(spec: EpisodeSpec) -> dict[str, Any]:
    """Run one episode and return its record (raises if the episode fails)."""
    t_start = time.perf_counter()
    env = _env_for(spec)
    # one object per policy and scenario, for one layout: never carried to another layout
    policy = _cached(
        _POLICIES,
        (spec.policy, spec.scenario),
        env.scenario.fingerprint(),
        lambda: _make_policy(spec.policy),
    )
    trace, reset_s = rollout(env, policy, spec.seed)
    robots = robot_metrics(trace, spec.stall_steps, spec.stall_tol)
    episode = episode_metrics(trace, robots)
    stats, robot_stats = policy_stats(policy, trace.names)
    episode.update(stats)
    # deadlocks: the policy's own deadlock events if it logs them, else stalled robots
    episode["deadlocks"] = stats.get("ev_deadlock", episode["stalled"])
    for row, extra in zip(robots, robot_stats, strict=True):
        row.update(extra)
    record = _base_record(spec)
    record.update(
        status="ok",
        error=None,
        scenario_name=env.scenario.name,
        fingerprint=env.scenario.fingerprint(),
        episode=episode,
        robots=robots,
        timing=timing_metrics(trace.act_seconds, reset_s, time.perf_counter() - t_start),
        trajectory=_trajectory(trace) if spec.keep_trajectory else None,
    )
    return record


def _trajectory(trace: EpisodeTrace) -> dict[str, Any]:
    """Positions of every step, rounded to 0.1 mm, and the contact points."""
    return {
        "xy": np.round(trace.poses[:, :, :2], 4).tolist(),
        "contacts": [
            [
                c.robot,
                c.other,
                number(round(c.time, 6)),
                *np.round(trace.poses[c.step, c.robot, :2], 4),
            ]
            for c in trace.contacts
        ],
    }


def run_task(spec: EpisodeSpec) -> dict[str, Any]:
    """:func:`run_episode`, with a failure recorded instead of raised."""
    t_start = time.perf_counter()
    try:
        record = run_episode(spec)
    except Exception as err:
        _POLICIES.pop((spec.policy, spec.scenario), None)
        record = error_record(spec, err, traceback.format_exc())
        record["timing"] = {"episode_s": number(time.perf_counter() - t_start)}
    record["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    record["finished_at"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return record


def error_record(spec: EpisodeSpec, err: BaseException | str, trace_text: str) -> dict[str, Any]:
    """The record of an episode that failed with ``err``."""
    record = _base_record(spec)
    message = f"{type(err).__name__}: {err}" if isinstance(err, BaseException) else str(err)
    record.update(status="error", error=message.strip().splitlines()[0][:500] if message else "")
    record["traceback"] = trace_text
    return record


__all__ = [
    "MAX_CACHED",
    "RECORD_VERSION",
    "THREAD_ENV",
    "die_with_parent",
    "error_record",
    "init_worker",
    "limit_threads",
    "rollout",
    "run_episode",
    "run_task",
    "worker_environment",
]
