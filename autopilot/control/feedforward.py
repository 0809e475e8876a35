"""Feed-forward rotor speeds by inverting the design model (thesis 4.1.1, eq. 3.23c–f corrected).

Given a design state x and wanted accelerations (z'', phi'', theta'', psi''), solve the design
model (DESIGN §3–§4, Euler rates in place of p, q, r)

    T  = m (z'' + g) / (cos phi cos theta)
    tx = Ixx phi''   - (Iyy - Izz) theta' psi' + J_TP Or theta'
    ty = Iyy theta'' - (Izz - Ixx) phi' psi'   - J_TP Or phi'
    tz = Izz psi''   - (Ixx - Iyy) phi' theta'
    [O1², O2², O3², O4²] = Mixer⁻¹ [T, tx, ty, tz]

for the rotor speeds. The gyroscopic term depends on Or = O2 + O4 - O1 - O3, i.e. on the answer;
a fixed-point iteration converges in a few passes because J_TP Or theta' is small against the
rotor torques (contraction factor ~ J_TP |theta'| / (b l O) << 1). The result is exact up to the
iteration tolerance whenever it lies inside [0, OMEGA_MAX]; otherwise it is clipped there.
"""
from __future__ import annotations

import math

import numpy as np

from quadrotor.vehicle import VehicleParams

MIN_CPHI_CTHETA = 0.05


class DesignModelInverse:
    """Rotor speeds that make the design model produce given accelerations (module docstring).

    Parameters
    ----------
    vehicle : the controller's model of the vehicle
    iterations : fixed-point passes on the gyroscopic term
    """

    def __init__(self, vehicle: VehicleParams, iterations: int = 2):
        v = vehicle
        self.vehicle = v
        self.iterations = int(iterations)
        self._m, self._g = v.mass_kg, v.gravity_m_s2
        self._ixx, self._iyy, self._izz, self._jtp = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2, v.j_tp_n_m_s2
        self._minv = [[float(e) for e in row] for row in v.mixer_inv]
        self._omax = v.omega_max_rad_s
        self._osq_max = v.omega_max_rad_s ** 2
        self.saturated = False

    def __call__(self, x: np.ndarray, accel: np.ndarray, out: np.ndarray, or_guess: float = 0.0) -> np.ndarray:
        """Solve for the rotor speeds into `out` (4,) and return it.

        Parameters
        ----------
        x : (8,) design state [z', z, phi', phi, theta', theta, psi', psi]; only angles and rates are used
        accel : (4,) wanted [z'', phi'', theta'', psi'']
        out : (4,) output buffer [rad/s]
        or_guess : starting guess of Or (e.g. the last solution's) [rad/s]
        """
        _, _, phd, ph, thd, th, psd, _ = x.tolist()
        zdd, phdd, thdd, psdd = accel.tolist() if isinstance(accel, np.ndarray) else accel
        cc = math.cos(ph) * math.cos(th)
        if cc < MIN_CPHI_CTHETA:
            cc = MIN_CPHI_CTHETA
        thrust = self._m * (zdd + self._g) / cc
        ixx, iyy, izz, jtp = self._ixx, self._iyy, self._izz, self._jtp
        tx0 = ixx * phdd - (iyy - izz) * thd * psd
        ty0 = iyy * thdd - (izz - ixx) * phd * psd
        tz = izz * psdd - (ixx - iyy) * phd * thd
        minv = self._minv
        o_r = or_guess
        osq_max = self._osq_max
        sat = False
        o = [0.0, 0.0, 0.0, 0.0]
        for _ in range(self.iterations):
            tx = tx0 + jtp * o_r * thd
            ty = ty0 - jtp * o_r * phd
            sat = False
            for i in range(4):
                row = minv[i]
                sq = row[0] * thrust + row[1] * tx + row[2] * ty + row[3] * tz
                if sq < 0.0:
                    sq, sat = 0.0, True
                elif sq > osq_max:
                    sq, sat = osq_max, True
                o[i] = math.sqrt(sq)
            o_r = o[1] + o[3] - o[0] - o[2]
        self.saturated = sat
        out[0], out[1], out[2], out[3] = o
        return out
