"""The unicycle, the one model shared by the environment and the controllers.

State ``(x, y, theta)`` in ``[m, m, rad]``, input ``(v, omega)`` in
``[m/s, rad/s]``::

    dx/dt = v cos(theta),  dy/dt = v sin(theta),  dtheta/dt = omega

Inputs are held constant over a step, and the flow is the exact closed form
(a straight line where ``|omega| < OMEGA_EPS``). Every function is vectorised:
states have shape ``(..., 3)``, inputs ``(..., 2)``, and broadcast against each
other.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

OMEGA_EPS = 1e-12  # [rad/s] below this |omega| the flow is a straight line


def flow(state: ArrayLike, u: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """Exact unicycle flow: the state reached after time ``t`` under input ``u``.

    Args:
        state: ``(..., 3)`` start states ``(x, y, theta)``.
        u: ``(..., 2)`` inputs ``(v, omega)``, held constant.
        t: elapsed time ``[s]``, scalar or broadcastable to the batch shape.

    Returns:
        ``(..., 3)`` states; theta is *not* wrapped (see :func:`wrap_angle`).
    """
    state = np.asarray(state, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    x, y, th = state[..., 0], state[..., 1], state[..., 2]
    v, w = u[..., 0], u[..., 1]
    dx, dy, dth = displacement(th, v, w, t)
    return np.stack(np.broadcast_arrays(x + dx, y + dy, th + dth), axis=-1)


def displacement(
    theta: ArrayLike, v: ArrayLike, omega: ArrayLike, t: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Displacement ``(dx, dy, dtheta)`` of the exact flow from orientation ``theta``.

    The displacement does not depend on the position, which is what lets the
    abstraction compute one flow per (orientation, input) for a whole grid.

    Args:
        theta: orientation(s) ``[rad]``.
        v: linear velocity ``[m/s]``.
        omega: angular velocity ``[rad/s]``.
        t: elapsed time ``[s]``.

    Returns:
        Three arrays of the broadcast shape of the arguments.
    """
    theta = np.asarray(theta, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    omega = np.asarray(omega, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    straight = np.abs(omega) < OMEGA_EPS
    dth = omega * t
    th1 = theta + dth
    with np.errstate(divide="ignore", invalid="ignore"):
        safe_w = np.where(straight, 1.0, omega)
        dx_arc = v / safe_w * (np.sin(th1) - np.sin(theta))
        dy_arc = -v / safe_w * (np.cos(th1) - np.cos(theta))
    dx = np.where(straight, v * t * np.cos(theta), dx_arc)
    dy = np.where(straight, v * t * np.sin(theta), dy_arc)
    return dx, dy, np.broadcast_to(dth, dx.shape).copy()


def flow_one(
    x: float, y: float, theta: float, v: float, omega: float, t: float
) -> tuple[float, float, float]:
    """:func:`flow` for one state, in scalar arithmetic (for per-robot hot paths).

    The same closed form as :func:`displacement`; results agree with the
    vectorised version to rounding (libm and numpy may differ in the last bit).
    """
    th1 = theta + omega * t
    if abs(omega) < OMEGA_EPS:
        return x + v * t * math.cos(theta), y + v * t * math.sin(theta), th1
    r = v / omega
    return x + r * (math.sin(th1) - math.sin(theta)), y - r * (math.cos(th1) - math.cos(theta)), th1


def sample_motion(state: ArrayLike, u: ArrayLike, tau: float, n: int) -> NDArray[np.float64]:
    """States at ``n + 1`` equally spaced times ``0, tau/n, ..., tau`` along a step.

    Args:
        state: ``(..., 3)`` start states.
        u: ``(..., 2)`` inputs.
        tau: step length ``[s]``.
        n: number of sub-intervals (``>= 1``).

    Returns:
        ``(n + 1, ..., 3)`` states.
    """
    if n < 1:
        raise ValueError(f"sample_motion: n must be >= 1, got {n}")
    ts = np.linspace(0.0, tau, n + 1).reshape((n + 1,) + (1,) * (np.ndim(state) - 1))
    return flow(np.asarray(state)[None], np.asarray(u)[None], ts)


def arc_sagitta(v: ArrayLike, omega: ArrayLike, tau: float) -> NDArray[np.float64]:
    """Largest distance ``[m]`` between a step's arc and its chord.

    For an arc of radius ``rho = |v / omega|`` and angle ``phi = |omega| tau``
    the sagitta is ``rho (1 - cos(phi / 2))``, bounded by ``|v omega| tau^2 / 8``.
    The bound is returned (it is exact to second order and always above).
    """
    return np.abs(np.asarray(v, dtype=np.float64) * np.asarray(omega, dtype=np.float64)) * (
        tau * tau / 8.0
    )


def wrap_one(theta: float) -> float:
    """:func:`wrap_angle` for one angle."""
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angle(theta: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to ``[-pi, pi)``."""
    theta = np.asarray(theta, dtype=np.float64)
    return (theta + np.pi) % (2.0 * np.pi) - np.pi
