"""Scheme 2: model reference control, the reference model identical to the design model
(thesis 4.3–4.6 with G = I, Q = I, M = 0, and 4.13–4.14).

The reference model is the augmented design model run inside the controller and scheduled on the
plant's measured rho (4.14: "the reference model uses the actual pitch and roll angles"):

    x̂_aug' = A_aug(rho) x̂_aug + B_AUG V + c_aug,          x̂_aug = [x̂; x̂u]

driven by the reference input V. The plant is steered onto it by

    w = V + K(rho) (x_aug - x̂_aug).

For a plant equal to the design model with the same rho, the error e = x_aug - x̂_aug obeys
exactly e' = (A_aug(rho) + B_AUG K(rho)) e (4.14: the affine term c and everything that depends
on the reference cancel), whatever V does: the error model is exact, not a linearisation.

V is the trajectory planner's output (thesis Fig. 4.3). The thesis drives the reference model
open loop; then any difference between the measured rho and the reference model's own makes the
(marginally stable) reference model drift from r(t), which is the periodic error the thesis
reports. Here the planner closes a computed-torque loop on the reference model, inverting the
reference model exactly as it is scheduled (on the measured rho):

    a_des = x_ref'' + k_d (x_ref' - x̂') + k_p (x_ref - x̂)     (per channel)
    V = B4(rho)⁻¹ (a_des - A4(rho) x̂ - c4)               (acceleration rows of A, B, c)

so that x̂'' -> a_des behind the reference model's own prefilter (10 ms), and x̂ follows x_ref with
the critically damped PD dynamics, while the plant follows x̂ through the exact error model.
B4(rho) = mixer x diag(O) contains the rotor speeds of rho; inverting the prefilter exactly
(deadbeat V) would close a loop x̂u[k+1] ~ s / xu[k] with gain -1 through the plant's rotor speeds
(a period-2 oscillation, seen in simulation); through the prefilter the gain is 2a - 1 = 0.34. The reference model is integrated over the period with
rho held (zero-order hold): the prefilter exactly, x by RK4 (`integrate_period`).
"""
from __future__ import annotations

import numpy as np

from autopilot.control.loop import LpvLoop
from autopilot.control.reference import wrap_pi
from autopilot.lpv.model import IPHI_DOT, IPSI_DOT, ITHETA_DOT, IZ_DOT, N_AUG, N_X

_ACC = np.array([IZ_DOT, IPHI_DOT, ITHETA_DOT, IPSI_DOT])
MIN_OMEGA_SCHED_RAD_S = 1.0  # keeps B4(rho) invertible when a rotor command is 0


class ModelReference(LpvLoop):
    """Scheme 2 (module docstring). `reference_model_state` is x̂_aug (12,)."""

    scheme = 2
    name = "model reference"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        lim = self.limits
        w = np.array([lim.altitude_bandwidth_rad_s] + [lim.attitude_bandwidth_rad_s] * 3)
        self._kp = w * w
        self._kd = 2.0 * w
        self.reference_model_state = np.zeros(N_AUG)
        self._a_des = np.zeros(4)

    def _reset_scheme(self, x: np.ndarray) -> None:
        self.reference_model_state[:N_X] = x
        self.reference_model_state[N_X:] = self.prefilter.xu

    def _law(self, x: np.ndarray, rho: np.ndarray, rho_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = self.reference_model_state
        xh, xuh = z[:N_X], z[N_X:]
        xr, ar = self.x_ref, self.acc_ref
        a_des = self._a_des
        for c in range(4):
            dp = xr[2 * c + 1] - xh[2 * c + 1]
            if c == 3:
                dp = wrap_pi(dp)
            a_des[c] = ar[c] + self._kd[c] * (xr[2 * c] - xh[2 * c]) + self._kp[c] * dp
        rho_f = np.where(np.isfinite(rho), rho, 0.0)
        np.maximum(rho_f[:4], MIN_OMEGA_SCHED_RAD_S, out=rho_f[:4])
        rho_f[4] = max(rho_f[4], 0.05)
        a = self.model.a_aug(rho_f)
        drift = a[_ACC, :N_X] @ xh + self.model.c_aug[_ACC]
        try:
            v = np.linalg.solve(a[_ACC, N_X:], a_des - drift)
        except np.linalg.LinAlgError:
            v = self.u_ref.copy()
        np.clip(v, 0.0, self.vehicle.omega_max_rad_s, out=v)
        e = self.aug_error(x, self.prefilter.xu, xh, xuh)
        w = v + self.schedule.feedback(rho_c, e)
        x_ref_aug = z.copy()
        self._advance_reference_model(a, v)
        return w, x_ref_aug

    def _advance_reference_model(self, a: np.ndarray, v: np.ndarray) -> None:
        z = self.reference_model_state
        x_next, xu_next = integrate_period(a[:N_X, :N_X], a[:N_X, N_X:], self.model.c, z[:N_X], z[N_X:], v,
                                           self.prefilter.a, self.dt_s)
        z[:N_X] = x_next
        z[N_X:] = xu_next


def integrate_period(a8: np.ndarray, b8: np.ndarray, c8: np.ndarray, x: np.ndarray, xu: np.ndarray,
                     w: np.ndarray, decay: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One period of x' = A x + B xu(t) + c with the prefilter solved exactly for w held.

    xu(t) = w + (xu - w) e^{-100 t} (3.42–3.46, zero-order hold); x by RK4 with that xu(t).
    `decay` = e^{-100 dt}. Linear in (x, xu, w, c), so two systems integrated with the same A, B
    have a difference that obeys the same linear recursion exactly (the scheme-2 error model).
    """
    half = np.sqrt(decay)
    d0 = xu - w
    u0 = xu
    uh = w + half * d0
    u1 = w + decay * d0
    bu0, buh, bu1 = b8 @ u0 + c8, b8 @ uh + c8, b8 @ u1 + c8
    h = dt_s
    k1 = a8 @ x + bu0
    k2 = a8 @ (x + 0.5 * h * k1) + buh
    k3 = a8 @ (x + 0.5 * h * k2) + buh
    k4 = a8 @ (x + h * k3) + bu1
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), u1
