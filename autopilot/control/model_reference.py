"""Scheme 2: model reference control (thesis 4.3–4.6 with G = I, Q = I, M = 0, and 4.13–4.14).

A reference model runs inside the controller and the plant is steered onto it by

    w = V + K(p) [x_aug - x̂_aug; xi],       x̂_aug = [x̂; x̂u],  xi' = (x - x̂)_c (integrators)

where V, the planner's input to the reference model, makes x̂ follow the generator's reference
through a computed-torque loop on the model itself:

    a_des = x_ref'' + k_d (x_ref' - x̂') + k_p (x_ref - x̂)     (per channel; k_p = w², k_d = 2 w)

The reference model is the model the feed-forward inverts (`feedforward=`):

* "design" (the thesis' choice, 4.14): the augmented design model scheduled on the plant's
  measured rho, x̂_aug' = A_aug(rho) x̂_aug + B_aug V + c_aug, and V = B4(rho)⁻¹ (a_des - A4(rho) x̂ - c4)
  (the acceleration rows). For a plant equal to the design model with the same rho the error
  e = x_aug - x̂_aug obeys exactly e' = (A_aug(rho) + B_aug K) e, whatever V does (c and the
  reference cancel): the error model is exact. B4(rho) = mixer x diag(O) contains the rotor
  speeds of rho; inverting the prefilter exactly (deadbeat V) would close a loop
  x̂u[k+1] ~ s / xu[k] with gain -1 through the plant's rotor speeds (a period-2 oscillation);
  through the prefilter the gain is 2a - 1. Integrated with rho held: `DesignModelStep`.
* "rigid" (default, the rigid-body plant): the rigid-body model (Newton–Euler in Euler
  coordinates, `RigidModelStep`) on its own state, x̂'' = f_rigid(x̂, x̂u), with the same
  prefilter, and V = f_rigid⁻¹(x̂, a_des) (`RigidBodyInverse` at the model's state: no loop through
  the plant's rotor speeds). The plant and its reference model then have the same dynamics, so
  x - x̂ is driven by the feedback and the initial error only; with the design model as reference
  the rigid body's extra terms (body rates vs Euler rates) kept a periodic 0.35–0.5° residual in
  x - x̂ that the feedback could not remove (psi settled only after 11–21 s).
  **Approximated**: the error model is the quasi-LPV one of scheme 1 (d = O(|e|²)).

In both, x̂'' reaches a_des behind the reference model's prefilter (10 ms, or the motor's 20 ms);
the PD loop absorbs the lag (x̂ - x_ref stays at ~0.01°). The reference model is integrated over
the period with V held (zero-order hold): the prefilter exactly, x by RK4.
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.design_model_step import DesignModelStep
from autopilot.control.lpv_controller import LpvController, reference_model_acceleration, reference_model_pd_gains
from autopilot.control.rigid_model_step import RigidModelStep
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
        self._or_v = 0.0
        self.rigid_reference = self.inverse.model == "rigid"
        if self.rigid_reference:
            self.reference_step = RigidModelStep(self.vehicle, self.dt_s, self.prefilter.a)
        else:
            self.reference_step = DesignModelStep(self.vehicle, self.dt_s, self.prefilter.a)

    def _reset_scheme(self, x: np.ndarray) -> None:
        self.reference_model_state[:N_X] = x
        self.reference_model_state[N_X:] = self.prefilter.xu
        self._or_v = 0.0

    def _design_input(self, zl: list[float], a_des: list[float], rho: np.ndarray) -> list[float]:
        """V of the design-model reference: B4(rho)⁻¹ (a_des - A4(rho) x̂ - c4), rho the measured
        one (finite, rotors > 0, cc > 0)."""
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
        return ref.input_for([a - d for a, d in zip(a_des, drift)], self._v)

    def _rigid_input(self, zl: list[float], a_des: list[float]) -> list[float]:
        """V of the rigid-body reference: f_rigid⁻¹(x̂, a_des)."""
        v = self.inverse(zl[:N_X], a_des, self._v, self._or_v)
        self._or_v = v[1] + v[3] - v[0] - v[2]
        return v

    def _law(self, x: np.ndarray, rho: np.ndarray, p_c) -> tuple[np.ndarray, np.ndarray]:
        z = self.reference_model_state
        zl = z.tolist()
        a_des = reference_model_acceleration(self.x_ref.tolist(), self.acc_ref.tolist(), zl, self._kp, self._kd)
        v = self._rigid_input(zl, a_des) if self.rigid_reference else self._design_input(zl, a_des, rho)
        if not math.isfinite(sum(v)):
            v = self.u_ref.tolist()
        hi = self.vehicle.omega_max_rad_s
        v = [0.0 if c < 0.0 else hi if c > hi else c for c in v]  # NaN passes, as in np.clip
        xh, wanted = zl[:N_X], zl[N_X:]
        e = self.aug_error(x.tolist(), self.prefilter.xu.tolist(), xh, wanted)
        fb = self.schedule.feedback(p_c, e).tolist()
        w = np.array([a + b for a, b in zip(v, fb)])
        x_ref_aug = np.array(xh + wanted)
        self.reference_step.advance(z, v)
        return w, x_ref_aug
