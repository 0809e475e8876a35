"""Feed-forward rotor speeds by inverting a model of the vehicle (thesis 4.1.1 "trajectory planner").

Given a design state x = [z', z, phi', phi, theta', theta, psi', psi] and wanted accelerations
(z'', phi'', theta'', psi''), find the rotor speeds that produce them. Two models:

* `DesignModelInverse` — the thesis' design model (3.23c–f corrected, docs/conventions.md §3), which takes
  the body rates p, q, r to be the Euler rates:

      tx = Ixx phi''   - (Iyy - Izz) theta' psi' + J_TP Or theta'
      ty = Iyy theta'' - (Izz - Ixx) phi' psi'   - J_TP Or phi'
      tz = Izz psi''   - (Ixx - Iyy) phi' theta'

* `RigidBodyInverse` — the exact rigid-body inversion (Newton–Euler, docs/conventions.md §3): body rates and
  their derivatives from the Euler kinematics, w = E(eta) eta', w' = E(eta) eta'' + E'(eta, eta') eta'
  (ZYX, E = T⁻¹), then

      tau = I w' + w x (I w + h),   h = (0, 0, J_TP Or)

  i.e. tx = Ixx p' - (Iyy - Izz) q r + J_TP Or q, ty = Iyy q' - (Izz - Ixx) p r - J_TP Or p,
  tz = Izz r' - (Ixx - Iyy) p q. At large roll and pitch a yaw acceleration needs body-x/y
  torques and the omega x I omega terms, which the design model does not produce; this inverse
  does (it is the truth plant's model, so it removes the yaw residual of the design-model
  feed-forward on the rigid-body plant).

Both share the thrust T = m (z'' + g) / (cos phi cos theta) and the mixer:
[O1², O2², O3², O4²] = Mixer⁻¹ [T, tx, ty, tz]. The gyroscopic term depends on
Or = O2 + O4 - O1 - O3, i.e. on the answer; a fixed-point iteration converges in a few passes
because J_TP Or w is small against the rotor torques (contraction factor ~ J_TP |w| / (b l O) << 1).
The result is exact up to the iteration tolerance whenever it lies inside [0, OMEGA_MAX];
otherwise it is clipped there (`saturated`).
"""
from __future__ import annotations

import math

import numpy as np

from quadrotor.airframe import VehicleParams

MIN_CPHI_CTHETA = 0.05
FEEDFORWARD_MODELS = ("rigid", "design")


class UnknownFeedforwardModel(ValueError):
    """The feed-forward model is not one of FEEDFORWARD_MODELS."""


class DesignModelInverse:
    """Rotor speeds that make the design model produce given accelerations (module docstring).

    Parameters
    ----------
    vehicle : the controller's model of the vehicle
    iterations : fixed-point passes on the gyroscopic term
    """

    model = "design"

    def __init__(self, vehicle: VehicleParams, iterations: int = 2):
        v = vehicle
        self.vehicle = v
        self.iterations = int(iterations)
        self._m, self._g = v.mass_kg, v.gravity_m_s2
        self._ixx, self._iyy, self._izz, self._jtp = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2, v.j_tp_n_m_s2
        self._minv = [[float(e) for e in row] for row in v.mixer_inv]
        self._osq_max = v.omega_max_rad_s ** 2
        self.saturated = False

    def _rates(self, x: list[float], acc: tuple[float, float, float]) -> tuple[float, ...]:
        """(p, q, r, p', q', r') the model uses: the Euler rates and accelerations themselves."""
        return x[2], x[4], x[6], acc[0], acc[1], acc[2]

    def __call__(self, x: np.ndarray, accel: np.ndarray, out: np.ndarray, or_guess: float = 0.0) -> np.ndarray:
        """Solve for the rotor speeds into `out` (4,) and return it.

        Parameters
        ----------
        x : (8,) design state [z', z, phi', phi, theta', theta, psi', psi] (array or list of
            floats); only angles and rates are used
        accel : (4,) wanted [z'', phi'', theta'', psi''] (array or list)
        out : (4,) output buffer [rad/s] (array or list)
        or_guess : starting guess of Or (e.g. the last solution's) [rad/s]
        """
        xs = x.tolist() if isinstance(x, np.ndarray) else x
        zdd, phdd, thdd, psdd = accel.tolist() if isinstance(accel, np.ndarray) else accel
        ph, th = xs[3], xs[5]
        cc = math.cos(ph) * math.cos(th)
        if cc < MIN_CPHI_CTHETA:
            cc = MIN_CPHI_CTHETA
        thrust = self._m * (zdd + self._g) / cc
        p, q, r, pd, qd, rd = self._rates(xs, (phdd, thdd, psdd))
        ixx, iyy, izz, jtp = self._ixx, self._iyy, self._izz, self._jtp
        tx0 = ixx * pd - (iyy - izz) * q * r
        ty0 = iyy * qd - (izz - ixx) * p * r
        tz = izz * rd - (ixx - iyy) * p * q
        minv = self._minv
        o_r = or_guess
        osq_max = self._osq_max
        sat = False
        o = [0.0, 0.0, 0.0, 0.0]
        for _ in range(self.iterations):
            tx = tx0 + jtp * o_r * q
            ty = ty0 - jtp * o_r * p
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


class RigidBodyInverse(DesignModelInverse):
    """Rotor speeds that make the rigid body (Newton–Euler) produce given Euler-angle
    accelerations: exact ZYX kinematics in place of p, q, r = Euler rates (module docstring)."""

    model = "rigid"

    def _rates(self, x: list[float], acc: tuple[float, float, float]) -> tuple[float, ...]:
        phd, ph, thd, th, psd = x[2], x[3], x[4], x[5], x[6]
        phdd, thdd, psdd = acc
        sf, cf = math.sin(ph), math.cos(ph)
        st, ct = math.sin(th), math.cos(th)
        p = phd - st * psd
        q = cf * thd + sf * ct * psd
        r = -sf * thd + cf * ct * psd
        pd = phdd - st * psdd - ct * thd * psd
        qd = cf * thdd - sf * phd * thd + sf * ct * psdd + cf * ct * phd * psd - sf * st * thd * psd
        rd = -sf * thdd - cf * phd * thd + cf * ct * psdd - sf * ct * phd * psd - cf * st * thd * psd
        return p, q, r, pd, qd, rd


def model_inverse(vehicle: VehicleParams, model: str = "rigid") -> DesignModelInverse:
    """The feed-forward inverse by name: "rigid" (exact Newton–Euler) or "design" (thesis model)."""
    if model == "rigid":
        return RigidBodyInverse(vehicle)
    if model == "design":
        return DesignModelInverse(vehicle)
    raise UnknownFeedforwardModel(f"feed-forward model must be one of {FEEDFORWARD_MODELS}, got {model!r}")
