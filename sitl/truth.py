"""Ground truth of the plant and its conversion to the controller's `VehicleState`."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadrotor.state import VehicleState


@dataclass(frozen=True, slots=True)
class PlantTruth:
    """The true vehicle state at `time_us` (NED world, FRD body, SI units).

    Attributes
    ----------
    time_us : simulated time [µs]
    pos_ned_m, vel_ned_m_s, accel_ned_m_s2 : kinematics of the centre of mass in NED
    q_ned_frd : attitude (w, x, y, z), FRD relative to NED
    omega_frd_rad_s : body rates p, q, r
    specific_force_frd_m_s2 : what an ideal accelerometer reads, R^T (a_ned - g e3)
    rotor_omega_rad_s : rotor speeds O1..O4
    """

    time_us: int
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    accel_ned_m_s2: np.ndarray
    q_ned_frd: np.ndarray
    omega_frd_rad_s: np.ndarray
    specific_force_frd_m_s2: np.ndarray
    rotor_omega_rad_s: np.ndarray

    @property
    def altitude_m(self) -> float:
        """h = -d (docs/conventions.md §1)."""
        return -float(self.pos_ned_m[2])


def vehicle_state_from_truth(truth: PlantTruth) -> VehicleState:
    """The controller's view of a perfect full-state measurement (copies, so the log stays intact)."""
    return VehicleState(
        time_us=truth.time_us,
        q_ned_frd=truth.q_ned_frd.copy(),
        omega_frd_rad_s=truth.omega_frd_rad_s.copy(),
        pos_ned_m=truth.pos_ned_m.copy(),
        vel_ned_m_s=truth.vel_ned_m_s.copy(),
    )
