"""The vehicle state as the flight-control side sees it: the one state type that the plant (its
truth), the estimator (its estimate) and the controllers share (docs/conventions.md: NED world,
FRD body, w-x-y-z quaternions, SI units, µs timestamps)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class VehicleState:
    """The controller's view of the vehicle (PX4 conventions: NED world, FRD body).

    Attributes
    ----------
    time_us : vehicle time of the sample [µs]
    q_ned_frd : attitude quaternion (w, x, y, z), FRD body relative to NED
    omega_frd_rad_s : body angular rates p, q, r [rad/s]
    pos_ned_m : position in NED [m]
    vel_ned_m_s : velocity in NED [m/s]
    """

    time_us: int
    q_ned_frd: np.ndarray
    omega_frd_rad_s: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
