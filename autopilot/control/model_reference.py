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
open loop; then any difference between the measured and the reference model's own rho makes the
(marginally stable) reference model drift from r(t), which is the periodic error the thesis
reports. Here the planner closes a computed-torque loop on the reference model's own state:

    a_des = x_ref'' + k_d (x_ref' - x̂') + k_p (x_ref - x̂)     (per channel)
    û = f⁻¹(x̂, a_des),   V = (û - a x̂u) / (1 - a)             (one-period prefilter inverse)

The reference model is integrated with RK4 over the period, rho held (zero-order hold).
"""
from __future__ import annotations

import numpy as np

from autopilot.control.loop import LpvLoop
from autopilot.control.reference import wrap_pi
from autopilot.lpv.model import B_AUG, N_AUG, N_X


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
        self._u_hat = np.zeros(4)
        self._v = np.zeros(4)
        self._or_hat = 0.0
        self._bv = np.zeros(N_AUG)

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
        u_hat = self.inverse(xh, a_des, self._u_hat, self._or_hat)
        self._or_hat = u_hat[1] + u_hat[3] - u_hat[0] - u_hat[2]
        v = self.prefilter.input_for(u_hat, xuh, self._v)
        e = self.aug_error(x, self.prefilter.xu, xh, xuh)
        w = v + self.schedule.feedback(rho_c, e)
        x_ref_aug = z.copy()
        self._advance_reference_model(rho, v)
        return w, x_ref_aug

    def _advance_reference_model(self, rho: np.ndarray, v: np.ndarray) -> None:
        """RK4 of x̂_aug' = A_aug(rho) x̂_aug + B_AUG V + c_aug over one period, rho held."""
        rho_f = np.where(np.isfinite(rho), rho, 0.0)
        a = self.model.a_aug(rho_f)
        bv = B_AUG @ v + self.model.c_aug
        z = self.reference_model_state
        h = self.dt_s
        k1 = a @ z + bv
        k2 = a @ (z + 0.5 * h * k1) + bv
        k3 = a @ (z + 0.5 * h * k2) + bv
        k4 = a @ (z + h * k3) + bv
        z += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
