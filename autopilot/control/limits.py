"""Limits of the reference generator: what the trajectory planner may ask of the vehicle."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ReferenceLimits:
    """Bounds and bandwidths of the reference generator (thesis 4.1.1 trajectory planner).

    All limits are magnitudes (symmetric). Angles and their derivatives are ZYX Euler angles.

    Attributes
    ----------
    max_tilt_rad : |phi|, |theta| of the reference (the scheduling box holds pi/3 for the thesis box)
    max_rate_rad_s : |Euler-angle rate| of the reference
    max_accel_rad_s2 : |Euler-angle acceleration|
    max_jerk_rad_s3 : |Euler-angle jerk|
    max_climb_rate_m_s : |z'| (altitude up)
    max_vert_accel_m_s2 : |z''|
    max_vert_jerk_m_s3 : |z'''|
    attitude_bandwidth_rad_s : pole of the critically damped 4th-order attitude prefilter, (s + w)^4
    altitude_bandwidth_rad_s : the same for altitude
    """

    max_tilt_rad: float = math.radians(65.0)
    max_rate_rad_s: float = 3.0
    max_accel_rad_s2: float = 40.0
    max_jerk_rad_s3: float = 600.0
    max_climb_rate_m_s: float = 4.0
    max_vert_accel_m_s2: float = 8.0
    max_vert_jerk_m_s3: float = 100.0
    attitude_bandwidth_rad_s: float = 12.0
    altitude_bandwidth_rad_s: float = 10.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"ReferenceLimits.{f.name} must be a positive finite number, got {value!r}")
        if self.max_tilt_rad >= math.pi / 2:
            raise ValueError(f"ReferenceLimits.max_tilt_rad must be < pi/2, got {self.max_tilt_rad!r}")

    def replace(self, **overrides: float) -> "ReferenceLimits":
        return dataclasses.replace(self, **overrides)
