"""The design state of the LPV model from the controller's `VehicleState` (DESIGN §2, §4)."""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.interface import VehicleState
from quadrotor import frames

N_X = 8


def design_state_from_vehicle_state(state: VehicleState) -> np.ndarray:
    """x = [z', z, phi', phi, theta', theta, psi', psi] (thesis 3.29), z = altitude up.

    Euler rates from body rates, [phi', theta', psi'] = T(phi, theta) [p, q, r] (standard ZYX,
    replacing the seed's garbled 3.6); z = -d_ned, z' = -v_d.

    Parameters
    ----------
    state : the vehicle's state (NED/FRD, quaternion w-x-y-z)

    Returns
    -------
    (8,) design state. Non-finite inputs give non-finite entries (the controller sanitises).
    """
    q = np.asarray(state.q_ned_frd, dtype=float)
    n = float(np.sqrt(q @ q))
    if not (math.isfinite(n) and n > 1e-9):
        return np.full(N_X, math.nan)
    phi, theta, psi = frames.euler_zyx_from_quat(q / n)
    p, qq, r = (float(v) for v in state.omega_frd_rad_s)
    rates = frames.euler_rates_from_body_rates(phi, theta, p, qq, r)
    return np.array(
        [
            -float(state.vel_ned_m_s[2]),
            -float(state.pos_ned_m[2]),
            rates[0],
            phi,
            rates[1],
            theta,
            rates[2],
            psi,
        ]
    )
