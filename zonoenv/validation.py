"""Checks of the environment's options and actions, with errors that name the field.

Used by :class:`zonoenv.environment.ZonoEnv`: option values raise
:class:`~zonoenv.errors.OptionError` (a ``ValueError``) naming the option; actions
raise :class:`~zonoenv.errors.ActionError` naming the agent, the field and the value.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoenv import limits
from zonoenv.errors import ActionError, OptionError, SeedError

FIELD = ("v", "omega")  # action components
UNIT = ("m/s", "rad/s")


def check_action_value(agent: str, value: Any) -> None:
    """Raise ActionError unless ``value`` is a numeric array/list/tuple of shape (2,)."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "fiu":
            raise ActionError(f"{agent}: action must be numeric, got dtype {value.dtype}")
        if value.shape != (2,):
            raise ActionError(f"{agent}: action must have shape (2,) (v, omega), got {value.shape}")
        return
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ActionError(
                f"{agent}: action must have 2 entries (v, omega), got {len(value)}: {value!r}"
            )
        for k, x in enumerate(value):
            if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
                raise ActionError(f"{agent}: action[{k}] ({FIELD[k]}) must be a number, got {x!r}")
        return
    raise ActionError(
        f"{agent}: action must be an array or a list (v, omega), got {type(value).__name__} "
        f"{value!r}"
    )


def check_bounds(
    agents: list[str],
    u: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    check_lo: NDArray[np.float64],
    check_hi: NDArray[np.float64],
    clip: bool,
) -> NDArray[np.bool_] | None:
    """Check ``(m, 2)`` actions of ``agents`` against their bounds; return the clipped mask.

    ``lo``/``hi`` are the bounds, ``check_lo``/``check_hi`` the same widened by float32
    rounding (values within it count as the bound). Raises ActionError for a NaN or
    inf, or a value outside the bounds unless ``clip``; returns ``None`` when nothing
    is outside, else the ``(m,)`` mask of rows the caller must clip. Changes nothing.
    """
    finite = np.isfinite(u)
    if not finite.all():
        bad, col = (int(q[0]) for q in np.nonzero(~finite))
        raise ActionError(
            f"{agents[bad]}: action[{col}] ({FIELD[col]}) must be finite, got {u[bad, col]!r}"
        )
    outside = (u < check_lo) | (u > check_hi)
    if not outside.any():
        return None
    if not clip:
        bad, col = (int(q[0]) for q in np.nonzero(outside))
        raise ActionError(
            f"{agents[bad]}: action[{col}] ({FIELD[col]}) = {u[bad, col]!r} is outside "
            f"[{lo[bad, col]!r}, {hi[bad, col]!r}] {UNIT[col]} "
            "(make the env with clip_actions=True to clip)"
        )
    return outside.any(axis=1)


def check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise OptionError(f"ZonoEnv: {name} must be True or False, got {value!r}")
    return bool(value)


def check_int(name: str, value: Any, least: int, allow_none: bool = False) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        what = f"an integer >= {least}" + (" or None" if allow_none else "")
        raise OptionError(f"ZonoEnv: {name} must be {what}, got {value!r}")
    return int(value)


def check_float(name: str, value: Any, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise OptionError(f"ZonoEnv: {name} must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise OptionError(f"ZonoEnv: {name} must be finite, got {value!r}")
    if positive and not out > 0:
        raise OptionError(f"ZonoEnv: {name} must be positive, got {value!r}")
    if nonneg and not out >= 0:
        raise OptionError(f"ZonoEnv: {name} must be >= 0, got {value!r}")
    return out


def check_count(name: str, value: Any, least: int, limit_name: str) -> int:
    """An integer option ``>= least`` and within the :mod:`zonoenv.limits` ``limit_name``."""
    out = check_int(name, value, least)
    limits.check_option("ZonoEnv", name, out, limit_name)
    return out


def check_render_mode(value: Any, modes: list[str]) -> str | None:
    """``value`` if it is None or one of ``modes``; else raise OptionError."""
    if value is not None and value not in modes:
        raise OptionError(f"ZonoEnv: render_mode must be None or one of {modes}, got {value!r}")
    return value


def check_jitter(value: Any, max_time: float) -> float:
    """``start_time_jitter`` [s] as a float in ``[0, max_time]`` (uniform draws of a
    larger one could overflow at 1e308)."""
    out = check_float("start_time_jitter", value, nonneg=True)
    if out > max_time:
        raise OptionError(
            f"ZonoEnv: start_time_jitter must be <= the scenario's max_time "
            f"{max_time:g} s, got {value!r}"
        )
    return out


def check_seed(owner: str, seed: Any) -> int | None:
    """``seed`` as a plain int (None stays None); raise SeedError for anything else.

    Python and numpy integers >= 0 are seeds (numpy integers are integers); a bool,
    a float (even 3.0), a negative integer or anything else is not.
    """
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise SeedError(f"{owner}: seed must be None or an integer >= 0, got {seed!r}")
    if seed < 0:
        raise SeedError(f"{owner}: seed must be None or an integer >= 0, got {seed!r}")
    return int(seed)


def check_noise(value: Any) -> NDArray[np.float64]:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (3,)).copy()
    except (TypeError, ValueError):
        raise OptionError(
            f"ZonoEnv: start_noise must be a number or [std_x, std_y, std_theta], got {value!r}"
        ) from None
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise OptionError(f"ZonoEnv: start_noise must be finite and >= 0, got {value!r}")
    return arr


__all__ = [
    "FIELD",
    "UNIT",
    "check_action_value",
    "check_bool",
    "check_bounds",
    "check_count",
    "check_float",
    "check_int",
    "check_jitter",
    "check_noise",
    "check_render_mode",
    "check_seed",
]
