"""The Apkarian prefilter (thesis 3.42–3.46) discretised exactly for the loop rate.

Continuous: xu' = -p xu + p w, u = xu (unit DC gain, docs/lpv_design.md §1). With w held over a
period dt (zero-order hold), xu[k+1] = a xu[k] + (1 - a) w[k], a = exp(-p dt). Its exact inverse,
the input that takes xu from xu[k] to a wanted xu[k+1] in one period, is
w = (xu[k+1] - a xu[k]) / (1 - a).

Two modes (`autopilot.lpv.options.PrefilterMode`):
* filter (the thesis', p = 100 rad/s): the state is clipped to [0, OMEGA_MAX] and xu[k+1] is the
  rotor command of the coming period;
* motor (p = 1/motor_tau_s, `clip_input=True`): the prefilter is the motor itself. The input is
  what the motor is told, so it is clipped to [0, OMEGA_MAX] first, c[k] = clip(w[k]), and c[k]
  is the rotor command (`last_command`); the state xu[k+1] = a xu[k] + (1 - a) c[k] is the
  controller's model of the rotor speeds (a = exp(-dt/tau), the motor's own response to a held
  command).
"""
from __future__ import annotations

import math

import numpy as np


class DiscretePrefilter:
    """xu[k+1] = a xu[k] + (1 - a) w[k] (module docstring): the state clipped to [0, omega_max]
    (filter mode) or the input clipped first (motor mode, `clip_input`)."""

    def __init__(self, pole_rad_s: float, dt_s: float, omega_max_rad_s: float, *, clip_input: bool = False):
        if not (pole_rad_s > 0 and dt_s > 0):
            raise ValueError("prefilter pole and period must be positive")
        self.a = math.exp(-pole_rad_s * dt_s)
        self.one_minus_a = 1.0 - self.a
        self.omega_max_rad_s = float(omega_max_rad_s)
        self.clip_input = bool(clip_input)
        self.xu = np.zeros(4)
        self.last_command = [0.0] * 4  # motor mode: the clipped input of the last period

    def reset(self, xu: np.ndarray) -> None:
        self.xu[:] = np.clip(xu, 0.0, self.omega_max_rad_s)
        self.last_command = self.xu.tolist()

    def input_for(self, xu_next: np.ndarray, xu_now: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The w that moves the prefilter from `xu_now` to `xu_next` in one period, into `out`."""
        a, b = self.a, self.one_minus_a
        out[:] = [(n - a * c) / b for n, c in zip(np.asarray(xu_next, float).tolist(), np.asarray(xu_now, float).tolist())]
        return out

    def advance(self, w) -> list[float]:
        """One period with input w (4 floats); the new state xu[k+1] as a list (filter mode: clipped,
        it is the rotor command; motor mode: the input clipped first, `last_command`). Plain
        floats: numpy's per-call overhead dominates on 4-vectors; the readable numpy form is
        `autopilot.control.readable.prefilter_advance`."""
        a, b, hi = self.a, self.one_minus_a, self.omega_max_rad_s
        xu = []
        if self.clip_input:
            cmd = [0.0 if v < 0.0 else hi if v > hi else v for v in w]  # NaN passes, as in np.clip
            self.last_command = cmd
            for c, v in zip(self.xu.tolist(), cmd):
                xu.append(c * a + b * v)
        else:
            for c, v in zip(self.xu.tolist(), w):
                c = c * a + b * v
                xu.append(0.0 if c < 0.0 else hi if c > hi else c)  # NaN passes, as in np.clip
        self.xu[:] = xu
        return xu
