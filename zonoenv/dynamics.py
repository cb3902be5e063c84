"""The unicycle, the one model shared by the environment and the controllers.

State ``(x, y, theta)`` in ``[m, m, rad]``, input ``(v, omega)`` in
``[m/s, rad/s]``::

    dx/dt = v cos(theta),  dy/dt = v sin(theta),  dtheta/dt = omega

Inputs are held constant over a step, and the flow is the exact closed form,
written in its well-conditioned way::

    c(t) = c + v t sinc(omega t / 2) (cos, sin)(theta + omega t / 2),
    theta(t) = theta + omega t,          sinc(x) = sin(x) / x, sinc(0) = 1

which equals ``(v / omega) (sin theta(t) - sin theta, cos theta - cos theta(t))``
but without that form's cancellation for small ``omega`` (an error growing like
``1e-16 |v / omega|`` m), and covers straight motion (``omega = 0``) with no
special case. Every function here is that one formula: :func:`flow` and
:func:`displacement` on ``(..., 3)`` states and ``(..., 2)`` inputs that
broadcast, :func:`flow_arrays` on separate arrays and :func:`flow_complex` on
complex positions ``x + i y``, :func:`flow_one` on floats (the controllers'
per-robot path); ``zonoenv.sim.kernels.advance`` compiles the same formula for the
environment's step. They agree to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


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
    half = omega * (0.5 * t)
    d = (v * t) * _sinc(half)
    mid = theta + half
    dx, dy, dth = np.broadcast_arrays(d * np.cos(mid), d * np.sin(mid), omega * t)
    return dx.copy(), dy.copy(), dth.copy()


def _sinc(x: NDArray[np.float64]) -> NDArray[np.float64]:
    x = np.asarray(x, dtype=np.float64)
    return np.divide(np.sin(x), x, out=np.ones_like(x), where=x != 0.0)


def flow_arrays(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    th: NDArray[np.float64],
    v: NDArray[np.float64],
    w: NDArray[np.float64],
    t: NDArray[np.float64] | float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`flow` on separate arrays.

    Args:
        x, y, th: ``(m,)`` start poses [m, m, rad].
        v, w: ``(m,)`` inputs [m/s, rad/s].
        t: elapsed time(s) [s], scalar or ``(m,)``.

    Returns:
        ``(x1, y1, th1)``, each ``(m,)``; ``th1`` is not wrapped.
    """
    half = w * (0.5 * t)
    d = (v * t) * _sinc(half)
    mid = th + half
    return x + d * np.cos(mid), y + d * np.sin(mid), th + w * t


def flow_complex(
    z: NDArray[np.complex128],
    theta: NDArray[np.float64],
    v: NDArray[np.float64],
    w: NDArray[np.float64],
    t: NDArray[np.float64] | float,
) -> tuple[NDArray[np.complex128], NDArray[np.float64], NDArray[np.complex128]]:
    """:func:`flow` with complex positions ``z = x + i y``.

    Args:
        z: ``(m,)`` positions [m].
        theta: ``(m,)`` headings [rad].
        v, w: ``(m,)`` inputs [m/s, rad/s].
        t: elapsed time(s) [s], scalar or ``(m,)``.

    Returns:
        ``(z1, theta1, exp(i theta1))``; ``theta1`` is not wrapped.
    """
    half = w * (0.5 * t)
    th1 = theta + w * t
    dz = np.exp(1j * (theta + half)) * ((v * t) * _sinc(half))
    return z + dz, th1, np.exp(1j * th1)


def flow_one(
    x: float, y: float, theta: float, v: float, omega: float, t: float
) -> tuple[float, float, float]:
    """:func:`flow` for one state, in scalar arithmetic (for per-robot hot paths).

    The same closed form; results agree with the vectorised versions to rounding
    (libm and numpy may differ in the last bit).
    """
    half = 0.5 * omega * t
    d = v * t * (math.sin(half) / half if half != 0.0 else 1.0)
    mid = theta + half
    return x + d * math.cos(mid), y + d * math.sin(mid), theta + omega * t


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
