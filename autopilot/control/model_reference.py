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

import math

import numpy as np

from autopilot.control.design_model_step import DesignModelStep
from autopilot.control.feedforward import DesignModelInverse
from autopilot.control.lpv_controller import LpvController, reference_model_acceleration, reference_model_pd_gains
from autopilot.lpv.model import N_AUG, N_X

MIN_OMEGA_SCHED_RAD_S = 1.0  # keeps B4(rho) invertible when a rotor command is 0


class ModelReference(LpvController):
    """Scheme 2 (module docstring). `reference_model_state` is x̂_aug (12,)."""

    scheme = 2
    name = "model reference"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._kp, self._kd = reference_model_pd_gains(self.limits)
        self.reference_model_state = np.zeros(N_AUG)
        self._drift = [0.0] * 4
        self._v = [0.0] * 4
        self._rho_s = [0.0] * 8
        self.reference_step = DesignModelStep(self.vehicle, self.dt_s, self.prefilter.a)
        # rigid-body correction: the rotor speeds the truth model needs minus the design model's
        self._design_inverse = DesignModelInverse(self.vehicle) if self.inverse.model != "design" else None
        self.correction = np.zeros(4)
        self._u_rigid = [0.0] * 4
        self._u_design = [0.0] * 4

    def _reset_scheme(self, x: np.ndarray) -> None:
        self.reference_model_state[:N_X] = x
        self.reference_model_state[N_X:] = self.prefilter.xu
        self.correction[:] = 0.0

    def _law(self, x: np.ndarray, rho: np.ndarray, rho_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = self.reference_model_state
        zl = z.tolist()
        a_des = reference_model_acceleration(self.x_ref.tolist(), self.acc_ref.tolist(), zl, self._kp, self._kd)
        # the reference model scheduled on the measured rho (finite, rotors > 0, cc > 0)
        rs = self._rho_s
        for i, r in enumerate(rho.tolist()):
            rs[i] = r if math.isfinite(r) else 0.0
        for i in range(4):
            if rs[i] < MIN_OMEGA_SCHED_RAD_S:
                rs[i] = MIN_OMEGA_SCHED_RAD_S
        if rs[4] < 0.05:
            rs[4] = 0.05
        ref = self.reference_step
        ref.schedule(rs)
        drift = ref.drift(zl, self._drift)
        v = ref.input_for([a - d for a, d in zip(a_des, drift)], self._v)
        if not math.isfinite(sum(v)):
            v = self.u_ref.tolist()
        hi = self.vehicle.omega_max_rad_s
        v = [0.0 if c < 0.0 else hi if c > hi else c for c in v]  # NaN passes, as in np.clip
        xh, wanted = zl[:N_X], zl[N_X:]
        if self._design_inverse is not None:
            # what the rigid body needs to fly x̂'' = a_des, beyond what the design model needs
            u_rigid = self.inverse(xh, a_des, self._u_rigid, 0.0)
            u_design = self._design_inverse(xh, a_des, self._u_design, 0.0)
            corr = [a - b for a, b in zip(u_rigid, u_design)]
            self.correction[:] = corr
            wanted = [a + b for a, b in zip(wanted, corr)]
        else:
            corr = self.correction.tolist()
        e = self.aug_error(x.tolist(), self.prefilter.xu.tolist(), xh, wanted)
        fb = self.schedule.feedback(rho_c, e).tolist()
        w = np.array([a + b + c for a, b, c in zip(v, fb, corr)])
        x_ref_aug = np.array(xh + wanted)
        ref.advance(z, v)
        return w, x_ref_aug
