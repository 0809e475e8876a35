"""The world around the vehicle: ground, linear drag and wind (steady + seeded gusts).

Pure values: the wind is a deterministic function of time, so the vector field stays
`f(t, x, u, params)` and RK4 sees a smooth input. Gusts are a sum of sinusoids per NED axis
with seeded frequencies and phases (a cheap stand-in for a Dryden spectrum):

    w_ned(t) = w_steady + sum_k a_k sin(2 pi f_k t + phi_k)

with `f_k` drawn log-uniformly in [0.05, 2] Hz and the amplitudes scaled so that the
standard deviation of each axis equals `gust_std_m_s`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

GUST_COMPONENTS = 4


@dataclass(frozen=True)
class Wind:
    """Steady wind plus seeded sinusoidal gusts, NED [m/s].

    Parameters
    ----------
    steady_ned_m_s : constant wind velocity (air velocity w.r.t. ground) in NED
    gust_std_m_s : standard deviation of the gust on each axis (0 disables gusts)
    seed : seed of the gust frequencies and phases
    """

    steady_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_m_s: float = 0.0
    seed: int = 0
    # (axis, amplitude, angular frequency, phase) for every gust component
    components: tuple[tuple[int, float, float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.steady_ned_m_s) != 3 or not all(math.isfinite(v) for v in self.steady_ned_m_s):
            raise ValueError(f"Wind.steady_ned_m_s must be three finite numbers, got {self.steady_ned_m_s!r}")
        if not (math.isfinite(self.gust_std_m_s) and self.gust_std_m_s >= 0.0):
            raise ValueError(f"Wind.gust_std_m_s must be >= 0, got {self.gust_std_m_s!r}")
        object.__setattr__(self, "steady_ned_m_s", tuple(float(v) for v in self.steady_ned_m_s))
        comps: list[tuple[int, float, float, float]] = []
        if self.gust_std_m_s > 0.0:
            rng = np.random.default_rng(self.seed)
            # a sum of K sinusoids of amplitude a has variance K a^2 / 2
            amp = self.gust_std_m_s * math.sqrt(2.0 / GUST_COMPONENTS)
            for axis in range(3):
                freqs_hz = np.exp(rng.uniform(math.log(0.05), math.log(2.0), GUST_COMPONENTS))
                phases = rng.uniform(0.0, 2.0 * math.pi, GUST_COMPONENTS)
                for f_hz, ph in zip(freqs_hz, phases):
                    comps.append((axis, amp, 2.0 * math.pi * float(f_hz), float(ph)))
        object.__setattr__(self, "components", tuple(comps))

    @property
    def is_calm(self) -> bool:
        return not self.components and self.steady_ned_m_s == (0.0, 0.0, 0.0)

    def velocity_ned_m_s(self, t_s: float) -> tuple[float, float, float]:
        """Wind velocity at time `t_s` [s] in NED [m/s]."""
        w = list(self.steady_ned_m_s)
        for axis, amp, om, ph in self.components:
            w[axis] += amp * math.sin(om * t_s + ph)
        return w[0], w[1], w[2]


@dataclass(frozen=True)
class Environment:
    """Everything outside the vehicle that the plant needs.

    Parameters
    ----------
    ground_down_m : NED down coordinate of flat ground (0 = home level); None: no ground
    drag_n_s_m : linear drag coefficient c, F = -c (v_ned - w_ned) [N s/m] (0 disables drag)
    wind : `Wind`
    ground_tau_s : time constant with which ground friction stops sliding and rotation
    """

    ground_down_m: float | None = 0.0
    drag_n_s_m: float = 0.0
    wind: Wind = Wind()
    ground_tau_s: float = 0.05

    def __post_init__(self) -> None:
        if self.ground_down_m is not None and not math.isfinite(self.ground_down_m):
            raise ValueError(f"Environment.ground_down_m must be finite or None, got {self.ground_down_m!r}")
        if not (math.isfinite(self.drag_n_s_m) and self.drag_n_s_m >= 0.0):
            raise ValueError(f"Environment.drag_n_s_m must be >= 0, got {self.drag_n_s_m!r}")
        if not (math.isfinite(self.ground_tau_s) and self.ground_tau_s > 0.0):
            raise ValueError(f"Environment.ground_tau_s must be > 0, got {self.ground_tau_s!r}")


CALM = Environment()
