"""The scheduling box: bounds on rho from the state and input bounds (thesis 3.51, docs/lpv_design.md §1)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.lpv.model import N_RHO, RHO_NAMES


@dataclass(frozen=True)
class SchedulingBox:
    """Bounds of the design: |angle| <= max_angle, |Euler rate| <= max_rate, rotor speeds in range.

    The rho bounds follow: cos(phi) cos(theta) in [cos(max_angle)², 1].
    """

    name: str
    max_angle_rad: float
    max_rate_rad_s: float
    omega_min_rad_s: float
    omega_max_rad_s: float

    def __post_init__(self) -> None:
        if not (0.0 < self.max_angle_rad < math.pi / 2):
            raise ValueError(f"box {self.name!r}: max_angle_rad must be in (0, pi/2), got {self.max_angle_rad}")
        if not self.max_rate_rad_s > 0.0:
            raise ValueError(f"box {self.name!r}: max_rate_rad_s must be > 0, got {self.max_rate_rad_s}")
        if not (0.0 <= self.omega_min_rad_s < self.omega_max_rad_s):
            raise ValueError(f"box {self.name!r}: need 0 <= omega_min < omega_max")

    @staticmethod
    def thesis() -> "SchedulingBox":
        """Thesis box (3.51, indices corrected): angles ±pi/3, rates ±0.5 rad/s, rotors [100, 500]."""
        return SchedulingBox("thesis", math.pi / 3, 0.5, 100.0, 500.0)

    @staticmethod
    def wide() -> "SchedulingBox":
        """Wider box covering the thesis' scenarios 2–3: angles ±65°, rates ±2 rad/s, rotors [50, 500]."""
        return SchedulingBox("wide", math.radians(65.0), 2.0, 50.0, 500.0)

    @staticmethod
    def by_name(name: str) -> "SchedulingBox":
        presets = {"thesis": SchedulingBox.thesis, "wide": SchedulingBox.wide}
        try:
            return presets[name]()
        except KeyError:
            raise ValueError(f"unknown box {name!r}; choose one of {sorted(presets)}") from None

    @property
    def rho_lower(self) -> np.ndarray:
        c = math.cos(self.max_angle_rad) ** 2
        r = self.max_rate_rad_s
        return np.array([self.omega_min_rad_s] * 4 + [c, -r, -r, -r])

    @property
    def rho_upper(self) -> np.ndarray:
        r = self.max_rate_rad_s
        return np.array([self.omega_max_rad_s] * 4 + [1.0, r, r, r])

    def describe(self) -> str:
        lo, hi = self.rho_lower, self.rho_upper
        parts = [f"{n} in [{lo[i]:.3g}, {hi[i]:.3g}]" for i, n in enumerate(RHO_NAMES[:N_RHO])]
        return f"box {self.name!r}: " + ", ".join(parts)
