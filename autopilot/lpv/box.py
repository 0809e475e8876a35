"""The scheduling box: bounds on the parameters of rho (thesis 3.51, docs/lpv_design.md §1).

A box is drawn in the coordinates of a parameterisation (`autopilot.lpv.parameterisation`):

| preset | parameters | angles | Euler rates | rotor coordinates | cc mean |
| --- | --- | --- | --- | --- | --- |
| `thesis` | rotor | ±60° | ±0.5 rad/s | O_i in [100, 500] | — |
| `wide` | rotor | ±65° | ±2 rad/s | O_i in [50, 500] | — |
| `flight` | thrust gain | ±65° | ±2 rad/s | mean [100, 500], d_roll, d_pitch ±10, d_yaw ±40 | [60, 360] |

The angle bound enters as cos(phi) cos(theta) in [cos²(max angle), 1]. `flight` holds every rho
flown in the thesis' scenarios 1–3 with the mass, inertia and thrust-coefficient mismatches of
docs/lpv_design.md §1.5 (measured ranges there).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.lpv.parameterisation import PARAM_NAMES, Parameterisation, n_params


class BoxError(ValueError):
    """A box whose bounds do not describe a box of its parameterisation."""


@dataclass(frozen=True)
class SchedulingBox:
    """lower <= p <= upper in the parameters of `parameterisation` (module docstring)."""

    name: str
    parameterisation: Parameterisation
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameterisation", Parameterisation(self.parameterisation))
        object.__setattr__(self, "lower", tuple(float(v) for v in self.lower))
        object.__setattr__(self, "upper", tuple(float(v) for v in self.upper))
        n = n_params(self.parameterisation)
        if len(self.lower) != n or len(self.upper) != n:
            raise BoxError(f"box {self.name!r}: {self.parameterisation.value} needs {n} bounds each")
        for name, lo, hi in zip(self.names, self.lower, self.upper):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise BoxError(f"box {self.name!r}: {name} needs finite lower < upper, got [{lo}, {hi}]")

    @staticmethod
    def rotor(name: str, max_angle_rad: float, max_rate_rad_s: float, omega_min_rad_s: float,
              omega_max_rad_s: float) -> "SchedulingBox":
        """Rotor parameters: O_i in [omega_min, omega_max], |angle| <= max_angle, |rate| <= max_rate."""
        _check_angle_rate(name, max_angle_rad, max_rate_rad_s)
        if not 0.0 <= omega_min_rad_s < omega_max_rad_s:
            raise BoxError(f"box {name!r}: need 0 <= omega_min < omega_max")
        c, r = math.cos(max_angle_rad) ** 2, max_rate_rad_s
        return SchedulingBox(name, Parameterisation.ROTOR, (omega_min_rad_s,) * 4 + (c, -r, -r, -r),
                             (omega_max_rad_s,) * 4 + (1.0, r, r, r))

    @staticmethod
    def thrust_gain(name: str, max_angle_rad: float, max_rate_rad_s: float, mean_rad_s: tuple[float, float],
                    d_rad_s: tuple[float, float, float], cc_mean_rad_s: tuple[float, float]) -> "SchedulingBox":
        """Thrust-gain parameters: cc mean, mean in their ranges, |d_roll|, |d_pitch|, |d_yaw| <= d."""
        _check_angle_rate(name, max_angle_rad, max_rate_rad_s)
        c, r = math.cos(max_angle_rad) ** 2, max_rate_rad_s
        dr, dp, dy = d_rad_s
        return SchedulingBox(name, Parameterisation.THRUST_GAIN,
                             (cc_mean_rad_s[0], mean_rad_s[0], -dr, -dp, -dy, c, -r, -r, -r),
                             (cc_mean_rad_s[1], mean_rad_s[1], dr, dp, dy, 1.0, r, r, r))

    @staticmethod
    def thesis() -> "SchedulingBox":
        """Thesis box (3.51, indices corrected): angles ±pi/3, rates ±0.5 rad/s, rotors [100, 500]."""
        return SchedulingBox.rotor("thesis", math.pi / 3, 0.5, 100.0, 500.0)

    @staticmethod
    def wide() -> "SchedulingBox":
        """Wider rotor box: angles ±65°, rates ±2 rad/s, rotors [50, 500]."""
        return SchedulingBox.rotor("wide", math.radians(65.0), 2.0, 50.0, 500.0)

    @staticmethod
    def flight() -> "SchedulingBox":
        """The default: thrust-gain box holding every flown rho (module docstring)."""
        return SchedulingBox.thrust_gain("flight", math.radians(65.0), 2.0, (100.0, 500.0), (10.0, 10.0, 40.0),
                                         (60.0, 360.0))

    @staticmethod
    def by_name(name: str) -> "SchedulingBox":
        try:
            return PRESETS[name]()
        except KeyError:
            raise BoxError(f"unknown box {name!r}; choose one of {sorted(PRESETS)}") from None

    @property
    def names(self) -> tuple[str, ...]:
        return PARAM_NAMES[self.parameterisation]

    @property
    def lower_array(self) -> np.ndarray:
        return np.array(self.lower)

    @property
    def upper_array(self) -> np.ndarray:
        return np.array(self.upper)

    def as_dict(self) -> dict:
        return {"name": self.name, "parameterisation": self.parameterisation.value, "lower": list(self.lower),
                "upper": list(self.upper)}

    def describe(self) -> str:
        parts = [f"{n} in [{lo:.3g}, {hi:.3g}]" for n, lo, hi in zip(self.names, self.lower, self.upper)]
        return f"box {self.name!r}: " + ", ".join(parts)


def _check_angle_rate(name: str, max_angle_rad: float, max_rate_rad_s: float) -> None:
    if not (0.0 < max_angle_rad < math.pi / 2):
        raise BoxError(f"box {name!r}: max_angle_rad must be in (0, pi/2), got {max_angle_rad}")
    if not max_rate_rad_s > 0.0:
        raise BoxError(f"box {name!r}: max_rate_rad_s must be > 0, got {max_rate_rad_s}")


PRESETS = {"thesis": SchedulingBox.thesis, "wide": SchedulingBox.wide, "flight": SchedulingBox.flight}
PRESET_NAMES: tuple[str, ...] = ("thesis", "wide", "flight")  # LPV_BOX index -> preset
