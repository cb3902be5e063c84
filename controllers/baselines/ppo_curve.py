"""The PPO run's learning curves (training episodes and held-out evaluations), as CSV and PNG.

Written by ``examples/train_ppo.py`` beside the checkpoint, read by
``benchmarks/ppo_learning_curve.py``. Every file is written with
:func:`zonoenv.fileio.atomic_write`, so a run killed mid-write leaves the
previous file whole.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from zonoenv.fileio import atomic_write

HELDOUT_COLUMNS = (
    "timestep",
    "wall_s",
    "train_family_robot_success",
    "held_out_family_robot_success",
    "train_family_success",
    "held_out_family_success",
)
"""Columns of ``<exp>_heldout.csv``: one row per evaluation (robot-steps, seconds, rates)."""


def learning_curve(rows: np.ndarray, window: int, points: int = 500) -> np.ndarray:
    """Moving averages over robot episodes, at most ``points`` rows.

    Args:
        rows: ``(E, 3)`` per finished robot episode: timestep, return, success.
        window: episodes per average.
        points: most rows kept (evenly spaced).

    Returns:
        ``(k, 3)``: timestep, mean return, success rate of the ``window`` episodes
        ending there.
    """
    if not len(rows):
        return np.zeros((0, 3))
    w = max(1, min(window, len(rows)))
    kernel = np.ones(w) / w
    curve = np.stack(
        [
            rows[w - 1 :, 0],
            np.convolve(rows[:, 1], kernel, mode="valid"),
            np.convolve(rows[:, 2], kernel, mode="valid"),
        ],
        axis=1,
    )
    keep = np.unique(np.linspace(0, len(curve) - 1, min(points, len(curve))).round().astype(int))
    return curve[keep]


def write_train_csv(curve: np.ndarray, path: Path) -> None:
    """``(k, 3)`` training curve as CSV (timestep, mean_return, success_rate)."""
    buf = io.StringIO()
    np.savetxt(
        buf,
        curve.reshape(-1, 3),
        delimiter=",",
        header="timestep,mean_return,success_rate",
        fmt=["%d", "%.4f", "%.4f"],
    )
    atomic_write(path, buf.getvalue().encode())


def write_heldout_csv(rows: Sequence[Sequence[float]], path: Path) -> None:
    """Held-out evaluations as CSV, columns :data:`HELDOUT_COLUMNS`."""
    buf = io.StringIO()
    arr = np.asarray(rows, dtype=np.float64).reshape(-1, len(HELDOUT_COLUMNS))
    fmt = ["%d", "%.1f"] + ["%.4f"] * (len(HELDOUT_COLUMNS) - 2)
    np.savetxt(buf, arr, delimiter=",", header=",".join(HELDOUT_COLUMNS), fmt=fmt)
    atomic_write(path, buf.getvalue().encode())


def read_heldout_csv(path: Path) -> np.ndarray:
    """``(k, 6)`` rows of a held-out CSV (see :data:`HELDOUT_COLUMNS`)."""
    return np.loadtxt(path, delimiter=",", ndmin=2).reshape(-1, len(HELDOUT_COLUMNS))


def plot_curves(
    curve: np.ndarray, heldout: np.ndarray, path: Path, window: int, title: str
) -> None:
    """Success rate over robot-steps: training episodes and the held-out evaluations (PNG).

    Args:
        curve: ``(k, 3)`` training curve (:func:`learning_curve`).
        heldout: ``(e, 6)`` held-out rows (:data:`HELDOUT_COLUMNS`).
        path: the PNG.
        window: episodes per training average (for the legend).
        title: figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    if len(curve):
        ax.plot(curve[:, 0], curve[:, 2], color="0.6", lw=1, label=f"training (last {window})")
    h = heldout.reshape(-1, len(HELDOUT_COLUMNS))
    if len(h):
        ax.plot(h[:, 0], h[:, 2], "o-", color="C0", label="held-out seeds, training families")
        ax.plot(h[:, 0], h[:, 3], "s-", color="C3", label="held-out families")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("training robot-steps")
    ax.set_ylabel("robot success rate (reached goal)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write(path, buf.getvalue())


__all__ = [
    "HELDOUT_COLUMNS",
    "learning_curve",
    "plot_curves",
    "read_heldout_csv",
    "write_heldout_csv",
    "write_train_csv",
]
