"""The benchmark harness: policies against each other on the same episodes (``zonoenv bench``).

One sweep runs every policy on every scenario for K episodes and writes, under
its output folder: one JSON record per episode as it finishes (the sweep is
resumable and never runs an episode twice), ``episodes.csv`` (one row per
episode) and ``robots.csv`` (one row per robot) with ``columns.csv`` (the unit
of every column), ``summary.md`` (mean and 95 % interval per scenario and
policy, also printed), ``summary.json`` and the figures. A rerun into the same
folder with other scenarios, policies or K merges into it.

Modules, one job each:

* :mod:`~controllers.evaluation.config`: the settings, checked; the episode list.
* :mod:`~controllers.evaluation.episodes`: episode specs, seeds, scenario labels.
* :mod:`~controllers.evaluation.policies`: policy names and their lazy imports.
* :mod:`~controllers.evaluation.runner`: one episode in a worker.
* :mod:`~controllers.evaluation.metrics`: the metrics and their definitions.
* :mod:`~controllers.evaluation.scheduling`: the running order and affinity groups.
* :mod:`~controllers.evaluation.backends`: process pool and Ray.
* :mod:`~controllers.evaluation.store`: atomic, checked episode files, resume.
* :mod:`~controllers.evaluation.lock`: one sweep at a time per output folder.
* :mod:`~controllers.evaluation.units`: the unit and meaning of every column.
* :mod:`~controllers.evaluation.tables`, :mod:`~controllers.evaluation.stats`,
  :mod:`~controllers.evaluation.report`, :mod:`~controllers.evaluation.plots`:
  CSV/Parquet, 95 % intervals, Markdown, figures.
* :mod:`~controllers.evaluation.sweep`: all of it in order; :mod:`~controllers.evaluation.cli`.

From Python::

    from controllers.evaluation import SweepConfig, run_sweep
    result = run_sweep(SweepConfig(scenarios=("paper",), policies=("offline",), episodes=5), "out")
"""

from __future__ import annotations

from controllers.evaluation.config import SweepConfig
from controllers.evaluation.errors import BenchError
from controllers.evaluation.sweep import SweepResult, run_sweep

__all__ = ["BenchError", "SweepConfig", "SweepResult", "run_sweep"]
