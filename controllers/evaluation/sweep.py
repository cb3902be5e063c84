"""Run a sweep: the missing episodes on a backend, each stored as it finishes; then the report.

:func:`run_sweep` is the library form of ``zonoenv bench``. It is resumable:
episodes already stored under the output folder are not run again (error
records neither, unless ``retry_errors``), and the tables, summary and plots
are rebuilt from the stored episodes after every run.

A rerun into a folder with another sweep of the same seed and env options
(other scenarios, policies or K) *merges*: it runs what its own sweep lacks,
and the tables, summary and plots cover every valid episode stored in the
folder, this sweep's first (in its order), then the others' (scenarios and
policies in the order of their folders). Nothing stored is dropped; a
trajectory figure whose episode is no longer stored is deleted. A rerun with
another seed or other env options is refused (:mod:`~controllers.evaluation.store`).
While a sweep runs, it holds the folder's lock (:mod:`~controllers.evaluation.lock`).
"""

from __future__ import annotations

import os
import platform
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import IO, Any

from controllers.evaluation.backends import make_backend
from controllers.evaluation.config import SweepConfig
from controllers.evaluation.episodes import layout_seed
from controllers.evaluation.lock import folder_lock
from controllers.evaluation.report import GroupSummary, markdown, summarize, summary_json
from controllers.evaluation.store import EpisodeStore, check_folder, write_inside
from controllers.evaluation.tables import write_tables
from controllers.progress import Progress


@dataclass
class SweepResult:
    """What a sweep did.

    Attributes:
        records: the records the report covers: the sweep's, then those of earlier runs
            merged from the folder (:func:`stored_records`).
        groups: the summary per scenario and policy.
        computed: episodes run by this call.
        errors: failed episodes among ``records``.
        wall_s: [s] this call's wall time (running and reporting).
        run_s: [s] the part spent running episodes.
        paths: the files written (tables, summary, plots).
    """

    records: list[dict[str, Any]]
    groups: list[GroupSummary]
    computed: int
    errors: int
    wall_s: float
    run_s: float
    paths: list[Path] = field(default_factory=list)


def run_episodes(
    config: SweepConfig, out: str | os.PathLike[str], *, progress: bool | None = None
) -> tuple[int, float]:
    """Run the sweep's missing episodes and store them; returns ``(computed, seconds)``.

    Raises:
        BenchError: bad settings, ``out`` holds a sweep of other settings, or ``out``
            is not a bench folder (:func:`~controllers.evaluation.store.check_folder`).
        KeyboardInterrupt: after stopping the workers; finished episodes are stored.
    """
    check_folder(Path(out))
    with folder_lock(out):
        store = EpisodeStore(out)
        store.check_manifest(config.manifest())
        store.remove_stale_temporaries(min_age_s=0.0)  # the lock is ours: no one else writes
        specs = config.specs()
        todo = store.missing(specs, retry_errors=config.retry_errors)
        backend = make_backend(config.backend, config.workers, config.address)
        bar = Progress(len(specs), desc="bench", unit="episodes", enabled=progress)
        bar.set(len(specs) - len(todo), postfix="(stored)" if len(todo) < len(specs) else None)
        start = time.perf_counter()
        errors = 0
        try:
            for spec, record in backend.run(todo):
                store.write(record, spec)
                errors += record.get("status") != "ok"
                bar.update(1, postfix=f"{spec.scenario}/{spec.policy} errors={errors}")
        finally:
            backend.close(kill=True)
            bar.close()
        return len(todo), time.perf_counter() - start


def stored_records(
    config: SweepConfig, out: str | os.PathLike[str]
) -> tuple[list[dict[str, Any]], tuple[str, ...], tuple[str, ...], int]:
    """The records a report covers: this sweep's, then the other valid ones in the folder.

    Returns:
        ``(records, scenarios, policies, merged)``: records ordered by scenario,
        policy and index; the scenarios and policies (the sweep's, then the
        others'); how many records came from other sweeps.
    """
    store = EpisodeStore(out)
    specs = config.specs()
    own = store.load(specs)
    extra = list(store.stored(config.seed, skip=[store.path(s) for s in specs]))
    scenarios = dict.fromkeys(config.scenarios)
    policies = dict.fromkeys(config.policies)
    for r in extra:
        scenarios.setdefault(r["scenario"])
        policies.setdefault(r["policy"])
    rank_s = {s: k for k, s in enumerate(scenarios)}
    rank_p = {p: k for k, p in enumerate(policies)}
    records = sorted(
        own + extra, key=lambda r: (rank_s[r["scenario"]], rank_p[r["policy"]], r["index"])
    )
    return records, tuple(scenarios), tuple(policies), len(extra)


def report(
    config: SweepConfig,
    out: str | os.PathLike[str],
    *,
    meta: dict[str, Any] | None = None,
    plots: bool = True,
    stream: IO[str] | None = None,
) -> tuple[list[dict[str, Any]], list[GroupSummary], list[Path]]:
    """Rebuild the tables, ``summary.md``/``summary.json`` and the plots from stored episodes."""
    out = Path(out)
    records, scenarios, policies, merged = stored_records(config, out)
    groups = [  # a pair that no run of the folder had is left out (the sweep's own stay)
        g
        for g in summarize(records, scenarios, policies)
        if g.episodes + g.errors or (g.scenario in config.scenarios and g.policy in config.policies)
    ]
    meta = dict(meta or {})
    if merged:
        meta["merged"] = (
            f"{merged} episode(s) stored in this folder by earlier runs with other scenarios, "
            "policies or K are included"
        )
    paths = write_tables(records, out)
    text = markdown(groups, records, meta)
    write_inside(out, out / "summary.md", text)
    write_inside(out, out / "summary.json", summary_json(groups, meta))
    paths += [out / "summary.md", out / "summary.json"]
    if plots:
        from controllers.evaluation.plots import remove_stale_figures, write_plots

        figures = write_plots(records, scenarios, policies, out)
        remove_stale_figures(out, figures)
        paths += figures
    if stream is not None:
        stream.write(text)
        stream.flush()
    return records, groups, paths


def run_sweep(
    config: SweepConfig,
    out: str | os.PathLike[str],
    *,
    progress: bool | None = None,
    plots: bool = True,
    command: str | None = None,
    stream: IO[str] | None = None,
) -> SweepResult:
    """Validate ``config``, run its missing episodes, and write the report under ``out``.

    Args:
        config: the sweep.
        out: output folder (made if missing; see :mod:`controllers.evaluation.store`).
        progress: show the progress bar (None: follow ``ZONOENV_PROGRESS``).
        plots: write the figures.
        command: the command line, for the summary's header.
        stream: where to print the summary (None: nowhere).

    Raises:
        BenchError: bad settings (naming the option and value), or ``out`` is not a
            bench folder (:func:`~controllers.evaluation.store.check_folder`).
        KeyboardInterrupt: after stopping the workers; finished episodes are stored.
    """
    t0 = time.perf_counter()
    config.validate()
    check_folder(Path(out))
    with folder_lock(out):
        computed, run_s = run_episodes(config, out, progress=progress)
        meta = _meta(config, command, computed, run_s)
        records, groups, paths = report(config, out, meta=meta, plots=plots, stream=stream)
    errors = sum(r.get("status") != "ok" for r in records)
    return SweepResult(records, groups, computed, errors, time.perf_counter() - t0, run_s, paths)


def _meta(config: SweepConfig, command: str | None, computed: int, run_s: float) -> dict[str, Any]:
    import zonoenv

    workers = config.workers or os.cpu_count()
    seeded = [s for s in config.scenarios if layout_seed(s, 0) is not None]
    meta: dict[str, Any] = {}
    if command:
        meta["command"] = f"`{command}`"
    meta.update(
        {
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "episodes": f"{config.episodes} per scenario and policy, seed {config.seed}",
            "episode variation": (
                f"start noise std {list(config.start_noise)} (m, m, rad), start-time jitter "
                f"+-{config.start_time_jitter} s"
                + (
                    ", a new layout per episode for " + ", ".join(f"`{s}`" for s in seeded)
                    if seeded
                    else ""
                )
            ),
            "collisions": config.collisions,
            "this run": (
                f"{computed} episode(s) in {run_s:.1f} s on {config.backend} x {workers} "
                f"({platform.machine()}, {os.cpu_count()} CPUs, Python {sys.version.split()[0]}, "
                f"zonoenv {zonoenv.__version__})"
            ),
        }
    )
    return meta


__all__ = ["SweepResult", "report", "run_episodes", "run_sweep", "stored_records"]
