"""Single reach-avoid problems in the PROBLEM.toml format of ``zonoenv synth``.

::

    [grid]
    lower = [0.0, 0.0, -3.141592653589793]   # x, y, theta
    upper = [1.0, 1.0, 3.141592653589793]
    eta = [0.05, 0.05, 0.05]
    periodic = [false, false, false]
    [inputs]
    lower = [0.0, -1.5]   # v, omega
    upper = [1.0, 1.5]
    eta = [0.1, 0.1]
    [dynamics]
    model = "unicycle"
    tau = 0.3
    [spec]
    obstacles = [[0.4, 0.6, 0.3, 0.7]]    # boxes xmin, xmax, ymin, ymax
    target = [0.8, 0.95, 0.8, 0.95]

Rounding (the SCOTS convention of ``tests/data/reference``): a cell is avoided if
its centre lies in an obstacle box grown by ``eta/2 + 1e-10`` in x and y
(closed; OUTER rounding), and it is a target if its extent, centre ``+- eta/2``
in x and y, lies inside the target box (INNER rounding). Theta is free in both.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.controller import StaticController
from controllers.abstraction.grid import UniformGrid, input_grid
from controllers.abstraction.limits import ENV_VAR as LIMIT_VAR
from controllers.abstraction.limits import (
    MAX_POST_SPAN,
    format_bytes,
    memory_limit,
    synthesis_bytes,
)
from controllers.abstraction.posts import UnicyclePosts, unicycle_posts
from controllers.abstraction.synthesis import solve_reach_avoid
from controllers.errors import ProblemError
from controllers.progress import Progress
from zonoenv.errors import FileTooLargeError
from zonoenv.fileio import read_bounded

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

_KEYS = {  # ordered, so that the first bad key reported is always the same
    "grid": ("lower", "upper", "eta", "periodic"),
    "inputs": ("lower", "upper", "eta"),
    "dynamics": ("model", "tau"),
    "spec": ("obstacles", "target"),
}
_OPTIONAL = {("grid", "periodic"), ("spec", "obstacles")}
INNER_TOL = 1e-12  # [m] slack of the inner rounding test (a cell flush with the box counts)


@dataclass(frozen=True)
class Problem:
    """One reach-avoid problem for the unicycle on a uniform grid.

    Attributes:
        grid: the (x, y, theta) state grid.
        inputs: the (v, omega) input grid.
        tau: sampling time [s].
        obstacles: ``(k, 4)`` boxes ``(xmin, xmax, ymin, ymax)`` [m].
        target: ``(4,)`` box ``(xmin, xmax, ymin, ymax)`` [m].
    """

    grid: UniformGrid
    inputs: UniformGrid
    tau: float
    obstacles: tuple[tuple[float, float, float, float], ...]
    target: tuple[float, float, float, float]

    def posts(self, growth: float = 1.0) -> UnicyclePosts:
        """The abstraction's posts for this problem."""
        return unicycle_posts(self.grid, self.inputs, self.tau, growth=growth)

    def masks(self) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """``(target, avoid)`` masks ``(n_x, n_y, n_theta)`` with the rounding rules above."""
        nx, ny, nt = self.grid.shape
        xs, ys = self.grid.axis(0), self.grid.axis(1)
        ex, ey = self.grid.step[0] / 2, self.grid.step[1] / 2
        avoid_xy = np.zeros((nx, ny), dtype=bool)
        for x0, x1, y0, y1 in self.obstacles:
            mx = (xs >= x0 - ex - 1e-10) & (xs <= x1 + ex + 1e-10)
            my = (ys >= y0 - ey - 1e-10) & (ys <= y1 + ey + 1e-10)
            avoid_xy |= mx[:, None] & my[None, :]
        x0, x1, y0, y1 = self.target
        tx = (xs - ex >= x0 - INNER_TOL) & (xs + ex <= x1 + INNER_TOL)
        ty = (ys - ey >= y0 - INNER_TOL) & (ys + ey <= y1 + INNER_TOL)
        target_xy = tx[:, None] & ty[None, :]
        shape = (nx, ny, nt)
        return (
            np.broadcast_to(target_xy[:, :, None], shape).copy(),
            np.broadcast_to(avoid_xy[:, :, None], shape).copy(),
        )

    def to_dict(self) -> dict:
        """JSON-able canonical form (what the controller file's hash covers)."""
        return {
            "grid": self.grid.to_dict(),
            "inputs": self.inputs.to_dict(),
            "dynamics": {"model": "unicycle", "tau": self.tau},
            "spec": {"obstacles": [list(o) for o in self.obstacles], "target": list(self.target)},
        }

    def digest(self) -> str:
        """SHA-256 of the canonical form."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


def _err(key: str, value: object, reason: str, source: str | None) -> ProblemError:
    return ProblemError(key, value, reason, source)


def _vec(data: dict, table: str, key: str, n: int, source: str | None) -> tuple[float, ...]:
    value = data[key]
    path = f"{table}.{key}"
    if not isinstance(value, list) or len(value) != n:
        raise _err(path, value, f"must be a list of {n} numbers", source)
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise _err(path, value, "must contain finite numbers only", source)
        out.append(float(v))
    return tuple(out)


def _box(value: object, path: str, source: str | None) -> tuple[float, float, float, float]:
    if not isinstance(value, list) or len(value) != 4:
        raise _err(path, value, "must be a box [xmin, xmax, ymin, ymax]", source)
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
        raise _err(path, value, "must contain numbers only", source)
    box = tuple(float(v) for v in value)
    if not all(np.isfinite(box)) or not (box[0] < box[1] and box[2] < box[3]):
        raise _err(path, value, "must be finite with xmin < xmax and ymin < ymax", source)
    return box  # type: ignore[return-value]


def problem_from_dict(data: dict, source: str | None = None) -> Problem:
    """Build a :class:`Problem` from the nested dict of a PROBLEM.toml, naming any bad key."""
    if not isinstance(data, dict):
        raise _err("<top>", data, "must be a table", source)
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise _err(
            unknown[0], data[unknown[0]], f"unknown table (allowed: {sorted(_KEYS)})", source
        )
    for table, keys in _KEYS.items():
        if table not in data:
            raise _err(table, None, "missing required table", source)
        if not isinstance(data[table], dict):
            raise _err(table, data[table], "must be a table", source)
        extra = sorted(set(data[table]) - set(keys))
        if extra:
            raise _err(f"{table}.{extra[0]}", data[table][extra[0]], "unknown key", source)
        for key in keys:
            if key not in data[table] and (table, key) not in _OPTIONAL:
                raise _err(f"{table}.{key}", None, "missing required key", source)
    g, _i, d, s = data["grid"], data["inputs"], data["dynamics"], data["spec"]
    periodic = g.get("periodic", [False, False, False])
    if not (
        isinstance(periodic, list)
        and len(periodic) == 3
        and all(isinstance(p, bool) for p in periodic)
    ):
        raise _err("grid.periodic", periodic, "must be a list of 3 booleans", source)
    if periodic[0] or periodic[1]:
        raise _err("grid.periodic", periodic, "x and y cannot be periodic", source)
    if d["model"] != "unicycle":
        raise _err("dynamics.model", d["model"], 'only "unicycle" is supported', source)
    tau = d["tau"]
    if (
        isinstance(tau, bool)
        or not isinstance(tau, (int, float))
        or not (np.isfinite(tau) and tau > 0)
    ):
        raise _err("dynamics.tau", tau, "must be a positive number", source)
    vectors = {}
    for table, n in (("grid", 3), ("inputs", 2)):
        raw = data[table]
        lower = _vec(raw, table, "lower", n, source)
        upper = _vec(raw, table, "upper", n, source)
        eta = _vec(raw, table, "eta", n, source)
        if not all(e > 0 for e in eta):
            raise _err(f"{table}.eta", list(eta), "must be positive", source)
        if not all(a < b for a, b in zip(lower, upper, strict=True)):
            raise _err(f"{table}.upper", list(upper), f"must exceed lower {list(lower)}", source)
        vectors[table] = (lower, upper, eta)
    try:
        grid = UniformGrid(*vectors["grid"], tuple(periodic))
        inputs = input_grid(*vectors["inputs"])
    except ValueError as err:
        raise _err("grid", g, str(err), source) from None
    obstacles_raw = s.get("obstacles", [])
    if not isinstance(obstacles_raw, list):
        raise _err("spec.obstacles", obstacles_raw, "must be a list of boxes", source)
    obstacles = tuple(_box(o, f"spec.obstacles[{k}]", source) for k, o in enumerate(obstacles_raw))
    target = _box(s["target"], "spec.target", source)
    return Problem(grid=grid, inputs=inputs, tau=float(tau), obstacles=obstacles, target=target)


MAX_PROBLEM_BYTES = 2**20  # [B] a PROBLEM.toml larger than this is refused


def load_problem(path: str | os.PathLike[str]) -> Problem:
    """Read a PROBLEM.toml file.

    Raises:
        ProblemError: unreadable file, bad TOML, or a bad key (named in the message).
    """
    source = os.fspath(path)
    try:
        text = read_bounded(path, MAX_PROBLEM_BYTES).decode("utf-8")
    except FileTooLargeError as err:
        raise _err("<file>", source, err.reason, source) from None
    except OSError as err:
        raise _err("<file>", source, f"cannot be read ({err.strerror or err})", source) from None
    except UnicodeDecodeError as err:
        raise _err("<file>", source, f"is not UTF-8 text (byte {err.start})", source) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise _err("<file>", source, f"is not valid TOML ({err})", source) from None
    return problem_from_dict(data, source)


def check_resources(problem: Problem, limit: int | None = None) -> int:
    """Refuse a problem whose synthesis would need more memory than the limit.

    The estimate (:func:`~controllers.abstraction.limits.synthesis_bytes`) comes from
    the grid's and the input grid's sizes only, so nothing large exists yet.

    Args:
        problem: the problem.
        limit: bytes allowed (default ``ZONOENV_MEMORY_LIMIT``, else 3/4 of the RAM).

    Returns:
        The estimate in bytes.

    Raises:
        ProblemError: naming ``grid.eta`` (or ``inputs.eta`` when the inputs dominate),
            the estimate and the limit.
    """
    nx, ny, nt = problem.grid.shape
    n_u = problem.inputs.size
    estimate = synthesis_bytes((nx, ny, nt), n_u)
    cap = memory_limit(limit)
    if estimate > cap:
        key, value = "grid.eta", list(problem.grid.eta)
        if synthesis_bytes((nx, ny, nt), 1) <= cap:  # the inputs alone make it so
            key, value = "inputs.eta", list(problem.inputs.eta)
        raise ProblemError(
            key,
            value,
            f"the synthesis would need about {format_bytes(estimate)} of memory for "
            f"{nx} x {ny} x {nt} cells and {n_u} inputs, over the limit of "
            f"{format_bytes(cap)} (set {LIMIT_VAR} to change it)",
        )
    return estimate


def check_post_span(posts: UnicyclePosts) -> None:
    """Refuse posts wider than the solver handles (more than 63 cells in x).

    Raises:
        ProblemError: naming ``grid.eta`` with the span and the least x step that works.
    """
    span = int(max(np.abs(posts.lo[..., 0]).max(), np.abs(posts.hi[..., 0]).max()))
    if span > MAX_POST_SPAN:
        eta = list(posts.grid.eta)
        least = eta[0] * span / MAX_POST_SPAN
        raise ProblemError(
            "grid.eta",
            eta,
            f"one step (tau {posts.tau} s at the largest speed) moves up to {span} cells in x, "
            f"the solver handles at most {MAX_POST_SPAN}; use an x step of at least about "
            f"{least:.3g} m (or a shorter tau)",
        )


def synthesize(
    problem: Problem, *, progress: bool | None = None, growth: float = 1.0
) -> StaticController:
    """Abstraction and reach-avoid synthesis of one problem.

    Args:
        problem: the problem.
        progress: show a progress line per fixed-point level (None: follow
            ``ZONOENV_PROGRESS``).
        growth: growth-bound factor (keep 1.0; see :class:`UnicyclePosts`).

    Returns:
        The controller; ``meta`` records the problem and the solve statistics.

    Raises:
        ProblemError: the synthesis would exceed the memory limit
            (:func:`check_resources`), or its posts are too wide (:func:`check_post_span`);
            both before anything large is allocated.
    """
    check_resources(problem)
    posts = problem.posts(growth=growth)
    check_post_span(posts)
    target, avoid = problem.masks()
    bar = Progress(None, desc="synthesis", unit="levels", enabled=progress)

    def report(level: int, won: int, total: int) -> None:
        bar.set(level, postfix=f"{won}/{total} cells won")

    result = solve_reach_avoid(posts, target, avoid, progress=report)
    bar.close()
    meta = {
        "problem": problem.to_dict(),
        "levels": result.levels,
        "seconds": round(result.seconds, 4),
        "n_winning": int((result.value_tyx >= 0).sum()),
    }
    return StaticController(posts=posts, value_tyx=result.value_tyx, meta=meta)
