"""One period of the rigid-body model in the design-state layout, in plain floats (scheme 2's
reference model on the rigid-body plant, docs/control_schemes.md "Scheme 2").

State [x; xu]: x = [z', z, phi', phi, theta', theta, psi', psi] (altitude up, ZYX Euler angles and
their rates), xu the prefilter state (the rotor speeds the model flies on). Newton–Euler
(docs/conventions.md §3), the same equations as the plant's truth model but in Euler coordinates:

    w = E(eta) eta',  [p, q, r] = [phi' - s_theta psi',  c_phi theta' + s_phi c_theta psi',
                                   -s_phi theta' + c_phi c_theta psi']
    I w' = tau - w x (I w + h),  tau = [b l (O4² - O2²), b l (O1² - O3²), d (O1² + O3² - O2² - O4²)],
                                 h = (0, 0, J_TP Or),  Or = O2 + O4 - O1 - O3
    eta'' = E⁻¹ (w' - E' eta')          (the inverse of `RigidBodyInverse._rates`)
    z''   = -g + cos(phi) cos(theta) b sum O_i² / m

With w held over the period, xu(t) = w + (xu - w) e^{-p t} exactly (the prefilter), and x by one
RK4 step of the equations above with that xu(t) (`advance`). The readable numpy form is
`autopilot.control.readable.rigid_acceleration` / `integrate_rigid_period`.
"""
from __future__ import annotations

import math

from quadrotor.airframe import VehicleParams


class RigidModelStep:
    """The rigid-body model's accelerations and its one-period integration (module docstring).

    Parameters
    ----------
    vehicle : the controller's vehicle parameters
    dt_s : period [s]
    prefilter_decay : e^{-p dt} of the prefilter (the motor's with the motor as prefilter)
    """

    def __init__(self, vehicle: VehicleParams, dt_s: float, prefilter_decay: float):
        v = vehicle
        self.dt_s = float(dt_s)
        self.decay = float(prefilter_decay)
        self.half = math.sqrt(self.decay)
        self._g, self._b_m = v.gravity_m_s2, v.thrust_coeff_n_s2 / v.mass_kg
        self._bl, self._d = v.thrust_coeff_n_s2 * v.arm_length_m, v.drag_coeff_n_m_s2
        self._ixx, self._iyy, self._izz, self._jtp = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2, v.j_tp_n_m_s2

    def acceleration(self, x, o) -> tuple[float, float, float, float]:
        """(z'', phi'', theta'', psi'') of state x (8, design layout) on rotor speeds o (4)."""
        phd, ph, thd, th, psd = x[2], x[3], x[4], x[5], x[6]
        o1, o2, o3, o4 = o[0], o[1], o[2], o[3]
        s1, s2, s3, s4 = o1 * o1, o2 * o2, o3 * o3, o4 * o4
        sf, cf = math.sin(ph), math.cos(ph)
        st, ct = math.sin(th), math.cos(th)
        p = phd - st * psd
        q = cf * thd + sf * ct * psd
        r = -sf * thd + cf * ct * psd
        ixx, iyy, izz = self._ixx, self._iyy, self._izz
        lx, ly, lz = ixx * p, iyy * q, izz * r + self._jtp * (o2 + o4 - o1 - o3)
        pd = (self._bl * (s4 - s2) - (q * lz - r * ly)) / ixx
        qd = (self._bl * (s1 - s3) - (r * lx - p * lz)) / iyy
        rd = (self._d * (s1 + s3 - s2 - s4) - (p * ly - q * lx)) / izz
        # w' = E eta'' + (E' eta'): remove the second term, then invert E
        cq = qd - (-sf * phd * thd + cf * ct * phd * psd - sf * st * thd * psd)
        cr = rd - (-cf * phd * thd - sf * ct * phd * psd - cf * st * thd * psd)
        thdd = cf * cq - sf * cr
        psdd = (sf * cq + cf * cr) / ct
        phdd = pd + ct * thd * psd + st * psdd
        zdd = cf * ct * self._b_m * (s1 + s2 + s3 + s4) - self._g
        return zdd, phdd, thdd, psdd

    def _derivative(self, x, o) -> list[float]:
        zdd, phdd, thdd, psdd = self.acceleration(x, o)
        return [zdd, x[0], phdd, x[2], thdd, x[4], psdd, x[6]]

    def advance(self, z, w) -> None:
        """z = [x; xu] (12, a numpy array) one period ahead in place, input w (4) held (RK4 on x,
        the prefilter exactly)."""
        zl = z.tolist()
        x, xu = zl[:8], zl[8:]
        hd, dc = self.half, self.decay
        uh = [wi + hd * (ui - wi) for wi, ui in zip(w, xu)]
        u1 = [wi + dc * (ui - wi) for wi, ui in zip(w, xu)]
        h = self.dt_s
        k1 = self._derivative(x, xu)
        k2 = self._derivative([a + 0.5 * h * b for a, b in zip(x, k1)], uh)
        k3 = self._derivative([a + 0.5 * h * b for a, b in zip(x, k2)], uh)
        k4 = self._derivative([a + h * b for a, b in zip(x, k3)], u1)
        h6 = h / 6.0
        z[:] = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)] + u1
