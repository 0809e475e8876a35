"""The Apkarian prefilter (thesis 3.42–3.46) discretised exactly for the loop rate.

Continuous: xu' = -p xu + p w, u = xu (p = 100 rad/s, unit DC gain, docs/lpv_design.md §1). With w held over
a period dt (zero-order hold), xu[k+1] = a xu[k] + (1 - a) w[k], a = exp(-p dt). Its exact
inverse, the input that takes xu from xu[k] to a wanted xu[k+1] in one period, is
w = (xu[k+1] - a xu[k]) / (1 - a).
"""
from __future__ import annotations

import math

import numpy as np


class DiscretePrefilter:
    """xu[k+1] = a xu[k] + (1 - a) w[k] with the state clipped to [0, omega_max] (anti-windup)."""

    def __init__(self, pole_rad_s: float, dt_s: float, omega_max_rad_s: float):
        if not (pole_rad_s > 0 and dt_s > 0):
            raise ValueError("prefilter pole and period must be positive")
        self.a = math.exp(-pole_rad_s * dt_s)
        self.one_minus_a = 1.0 - self.a
        self.omega_max_rad_s = float(omega_max_rad_s)
        self.xu = np.zeros(4)

    def reset(self, xu: np.ndarray) -> None:
        self.xu[:] = np.clip(xu, 0.0, self.omega_max_rad_s)

    def input_for(self, xu_next: np.ndarray, xu_now: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The w that moves the prefilter from `xu_now` to `xu_next` in one period, into `out`."""
        a, b = self.a, self.one_minus_a
        out[:] = [(n - a * c) / b for n, c in zip(np.asarray(xu_next, float).tolist(), np.asarray(xu_now, float).tolist())]
        return out

    def advance(self, w) -> list[float]:
        """One period with input w (4 floats); the new state xu[k+1], clipped, as a list (it is the
        rotor command). Plain floats: numpy's per-call overhead dominates on 4-vectors; the
        readable numpy form is `autopilot.control.readable.prefilter_advance`."""
        a, b, hi = self.a, self.one_minus_a, self.omega_max_rad_s
        xu = []
        for c, v in zip(self.xu.tolist(), w):
            c = c * a + b * v
            xu.append(0.0 if c < 0.0 else hi if c > hi else c)  # NaN passes, as in np.clip
        self.xu[:] = xu
        return xu
