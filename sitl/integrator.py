"""Fixed-step classic Runge-Kutta (RK4), separate from the vector fields.

    k1 = f(t, x), k2 = f(t + h/2, x + h/2 k1), k3 = f(t + h/2, x + h/2 k2), k4 = f(t + h, x + h k3)
    x+ = x + h/6 (k1 + 2 k2 + 2 k3 + k4)

The input `u` is held constant over the step (zero-order hold). States are Python lists of
floats: for a 17-state model this is several times faster than small numpy arrays.
"""
from __future__ import annotations

from typing import Callable, Sequence

VectorField = Callable[[float, list, Sequence[float], object], list]


def rk4_step(f: VectorField, t: float, x: list[float], u: Sequence[float], params, dt: float) -> list[float]:
    """One RK4 step of `x' = f(t, x, u, params)` with explicit step `dt` [s]; returns x(t + dt)."""
    h2 = 0.5 * dt
    k1 = f(t, x, u, params)
    k2 = f(t + h2, [a + h2 * b for a, b in zip(x, k1)], u, params)
    k3 = f(t + h2, [a + h2 * b for a, b in zip(x, k2)], u, params)
    k4 = f(t + dt, [a + dt * b for a, b in zip(x, k3)], u, params)
    h6 = dt / 6.0
    return [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
