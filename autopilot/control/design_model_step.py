"""One period of the augmented design model with rho frozen, in plain floats (scheme 2's
reference model, thesis 3.42–3.47).

    x' = A(rho) x + B(rho) xu(t) + c,   xu(t) = w + (xu - w) e^{-p t}   (w held, exact prefilter, p its pole)

Only a few entries of A_aug depend on rho (docs/lpv_design.md §1): the rate couplings and the gyroscopic
term of the three attitude-rate rows, and B(rho) = M(cc) diag(O1..O4) with the constant matrix

    M(cc) = [[cc b/m] * 4, [0, -b l/Ixx, 0, b l/Ixx], [b l/Iyy, 0, -b l/Iyy, 0], [d/Izz, -d/Izz, d/Izz, -d/Izz]]

`DesignModelStep.schedule(rho)` computes those entries in place (the same numbers as
`autopilot.lpv.model.LpvModel.a_aug`, which builds a fresh 12 x 12 matrix); `advance` integrates x
by RK4 with the prefilter solved exactly (`integrate_period`'s arithmetic), `input_for` solves
B4(rho) v = y for the rotor speeds v that give the acceleration rows y (M(cc)⁻¹ y / O).
No arrays are created per call.
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.lpv.model import DesignCoefficients
from quadrotor.airframe import VehicleParams


class DesignModelStep:
    """The design model's rho-dependent coefficients and its one-period integration (module docstring).

    Parameters
    ----------
    vehicle : the controller's vehicle parameters
    dt_s : period [s]
    prefilter_decay : e^{-p dt} of the Apkarian prefilter (the motor's with the motor as prefilter)
    """

    def __init__(self, vehicle: VehicleParams, dt_s: float, prefilter_decay: float):
        self.dt_s = float(dt_s)
        self.decay = float(prefilter_decay)
        self.half = math.sqrt(self.decay)
        self.coefficients = k = DesignCoefficients.from_vehicle(vehicle)
        self._bm, self._blx, self._bly, self._dz, self._g = k.b_m, k.bl_x, k.bl_y, k.d_z, k.g
        m0 = np.array([
            [self._bm] * 4,
            [0.0, -self._blx, 0.0, self._blx],
            [self._bly, 0.0, -self._bly, 0.0],
            [self._dz, -self._dz, self._dz, -self._dz],
        ])
        self._m0inv = np.linalg.inv(m0).tolist()
        # rho-dependent entries (set by `schedule`)
        self.o = [0.0] * 4
        self.cc = 1.0
        self.a_pt = self.a_pp = self.a_tp = self.a_ts = self.a_sp = self.a_st = 0.0

    def schedule(self, rho) -> None:
        """Set A(rho), B(rho) (rho = (O1..O4, cos phi cos theta, phi', theta', psi'), finite)."""
        o1, o2, o3, o4, cc = rho[0], rho[1], rho[2], rho[3], rho[4]
        self.o[0], self.o[1], self.o[2], self.o[3] = o1, o2, o3, o4
        self.cc = cc
        self.a_pt, self.a_pp, self.a_tp, self.a_ts, self.a_sp, self.a_st = self.coefficients.rate_couplings(rho)

    def drift(self, x, out: np.ndarray) -> np.ndarray:
        """A4(rho) x + c4: the acceleration rows without the input, into `out` (4,)."""
        phd, thd, psd = x[2], x[4], x[6]
        out[0] = -self._g
        out[1] = self.a_pt * thd + self.a_pp * psd
        out[2] = self.a_tp * phd + self.a_ts * psd
        out[3] = self.a_sp * phd + self.a_st * thd
        return out

    def input_for(self, y, out: np.ndarray) -> np.ndarray:
        """v with B4(rho) v = y (4,) into `out`: M(cc)⁻¹ y / O (O > 0, cc > 0 by the caller)."""
        y0 = y[0] / self.cc
        y1, y2, y3 = y[1], y[2], y[3]
        o = self.o
        for i in range(4):
            r = self._m0inv[i]
            out[i] = (r[0] * y0 + r[1] * y1 + r[2] * y2 + r[3] * y3) / o[i]
        return out

    def _acc(self, phd: float, thd: float, psd: float, u) -> tuple[float, float, float, float]:
        o1, o2, o3, o4 = self.o
        u1, u2, u3, u4 = u
        s1, s2, s3, s4 = o1 * u1, o2 * u2, o3 * u3, o4 * u4
        return (
            self.cc * self._bm * (s1 + s2 + s3 + s4) - self._g,
            self.a_pt * thd + self.a_pp * psd + self._blx * (s4 - s2),
            self.a_tp * phd + self.a_ts * psd + self._bly * (s1 - s3),
            self.a_sp * phd + self.a_st * thd + self._dz * (s1 - s2 + s3 - s4),
        )

    def advance(self, z: np.ndarray, w) -> None:
        """z = [x; xu] (12,) one period ahead in place, input w (4,) held (RK4 on x, exact xu)."""
        zl = z.tolist()
        x, xu = zl[:8], zl[8:]
        w0, w1, w2, w3 = w[0], w[1], w[2], w[3]
        hd, dc = self.half, self.decay
        uh = [w0 + hd * (xu[0] - w0), w1 + hd * (xu[1] - w1), w2 + hd * (xu[2] - w2), w3 + hd * (xu[3] - w3)]
        u1 = [w0 + dc * (xu[0] - w0), w1 + dc * (xu[1] - w1), w2 + dc * (xu[2] - w2), w3 + dc * (xu[3] - w3)]
        h = self.dt_s
        rates = (x[0], x[2], x[4], x[6])
        # stage 1
        a1 = self._acc(x[2], x[4], x[6], xu)
        v1 = rates
        # stage 2
        hh = 0.5 * h
        v2 = [v + hh * a for v, a in zip(v1, a1)]
        a2 = self._acc(v2[1], v2[2], v2[3], uh)
        v3 = [v + hh * a for v, a in zip(v1, a2)]
        a3 = self._acc(v3[1], v3[2], v3[3], uh)
        v4 = [v + h * a for v, a in zip(v1, a3)]
        a4 = self._acc(v4[1], v4[2], v4[3], u1)
        h6 = h / 6.0
        zn = []
        for i in range(4):
            zn.append(x[2 * i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]))
            zn.append(x[2 * i + 1] + h6 * (v1[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]))
        z[:] = zn + u1
