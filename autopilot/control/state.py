"""The design state of the LPV model from the controller's `VehicleState` (docs/conventions.md §1, docs/lpv_design.md §1)."""
from __future__ import annotations

import math

import numpy as np

from quadrotor.state import VehicleState
from quadrotor import frames

N_X = 8
_NAN_STATE = [math.nan] * N_X


def _floats(v) -> list[float]:
    """The entries of a small vector as Python floats (ndarray, list or tuple)."""
    if isinstance(v, np.ndarray):
        return [float(e) for e in v.tolist()] if v.dtype != float else v.tolist()
    return [float(e) for e in v]


def design_state_values(state: VehicleState) -> list[float]:
    """`design_state_from_vehicle_state` as a list of 8 floats (the control loop's fast path)."""
    w, x, y, z = _floats(state.q_ned_frd)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(n) and n > 1e-9):
        return list(_NAN_STATE)
    phi, theta, psi = frames.euler_zyx_from_quat_wxyz(w / n, x / n, y / n, z / n)
    p, qq, r = _floats(state.omega_frd_rad_s)
    phi_d, theta_d, psi_d = frames.euler_rates_from_body_rates_floats(phi, theta, p, qq, r)
    return [
        -float(state.vel_ned_m_s[2]),
        -float(state.pos_ned_m[2]),
        phi_d,
        phi,
        theta_d,
        theta,
        psi_d,
        psi,
    ]


def scheduling_values(x: list[float], xu: list[float]) -> list[float]:
    """rho = (O1, O2, O3, O4, cos(phi) cos(theta), phi', theta', psi') (thesis 3.28) from the
    design state `x` and the prefilter state `xu` (the commanded rotor speeds), as 8 floats: the
    control step's form of `autopilot.lpv.model.scheduling_vector`."""
    return [*xu, math.cos(x[3]) * math.cos(x[5]), x[2], x[4], x[6]]


def design_state_from_vehicle_state(state: VehicleState) -> np.ndarray:
    """x = [z', z, phi', phi, theta', theta, psi', psi] (thesis 3.29), z = altitude up.

    Euler rates from body rates, [phi', theta', psi'] = T(phi, theta) [p, q, r] (standard ZYX,
    replacing the thesis text's garbled 3.6; `quadrotor.frames.euler_rates_from_body_rates`);
    z = -d_ned, z' = -v_d.

    Parameters
    ----------
    state : the vehicle's state (NED/FRD, quaternion w-x-y-z)

    Returns
    -------
    (8,) design state. Non-finite inputs give non-finite entries (the controller sanitises).
    """
    return np.array(design_state_values(state))
