"""Scheme 3: model reference with model matching and the simplified reference model
(thesis 4.6–4.9, 4.15–4.16).

Simplified reference model (4.15), cos(phi) cos(theta) taken from the measured attitude:

    z̄'' = -g + cos(phi) cos(theta) V1 / m,  phī'' = V2 / Ixx,  thetā'' = V3 / Iyy,  psī'' = V4 / Izz

Control law (4.6): u = K(rho) [x - G x̄] + M(rho) x̄ + Q V, with G, M, Q solving the matching
conditions C̄ = C G (4.7), G B̄ = B Q (4.8), G Ā(rho) = B M(rho) + A(rho) G (4.9).

Exact matching is impossible here (docs/control_schemes.md): in the prefiltered form the inputs
enter only the prefilter rows (B = [0; p I], p the prefilter pole) while V enters the acceleration rows, so
(4.8) has no solution; in the plain form B depends on rho (on the rotor speeds themselves), so
Q and M must depend on rho too and the matching holds only pointwise. We therefore take G = I
(4.7 with C = C̄ = I) and solve (4.8)–(4.9) pointwise on the nonlinear design model: the matching
input is the rotor-speed vector for which the design model, at the measured state, produces the
reference model's accelerations,

    u_mm = f⁻¹(x, x̄'')        (cancels the couplings and gyroscopic terms of 4.16 exactly)

and the prefilter lag is compensated with the planner's smooth feed-forward rate. Then

    w = u_mm + (u_ref[k+1] - u_ref[k]) / (1 - a) + K(p) [[x; xu] - [x̄; u_mm]; xi],

the integrators (the design's channels) integrating x - x̄.

The planner drives the reference model like in scheme 2: V realises
x̄'' = a_des = x_ref'' + k_d (x_ref' - x̄') + k_p (x_ref - x̄), integrated exactly (constant
acceleration over the period).
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.lpv_controller import LpvController, reference_model_acceleration, reference_model_pd_gains
from quadrotor.frames import wrap_pi
from autopilot.lpv.model import N_X


class ModelMatching(LpvController):
    """Scheme 3 (module docstring). `reference_model_state` is x̄ (8,), `reference_input` V (4,)
    [N, N m, N m, N m]."""

    scheme = 3
    name = "model reference + model matching"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._kp, self._kd = reference_model_pd_gains(self.limits)
        self.reference_model_state = np.zeros(N_X)
        self.reference_input = np.zeros(4)
        self._u_mm = [0.0] * 4
        self._or_mm = 0.0
        v = self.vehicle
        self._inertia = (v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2)

    def _reset_scheme(self, x: np.ndarray) -> None:
        self.reference_model_state[:] = x
        self._u_mm = self.u_ref.tolist()

    def _law(self, x: np.ndarray, rho: np.ndarray, p_c) -> tuple[np.ndarray, np.ndarray]:
        xb = self.reference_model_state.tolist()
        a_des = reference_model_acceleration(self.x_ref.tolist(), self.acc_ref.tolist(), xb, self._kp, self._kd)
        veh = self.vehicle
        cc = max(float(rho[4]), 0.05)
        self.reference_input[:] = (veh.mass_kg * (a_des[0] + veh.gravity_m_s2) / cc, self._inertia[0] * a_des[1],
                                   self._inertia[1] * a_des[2], self._inertia[2] * a_des[3])
        xl = x.tolist()
        u_mm = self.inverse(xl, a_des, self._u_mm, self._or_mm)
        self._or_mm = u_mm[1] + u_mm[3] - u_mm[0] - u_mm[2]
        e = self.aug_error(xl, self.prefilter.xu.tolist(), xb, u_mm)
        # lag = (u_ref[k+1] - u_ref[k]) / (1 - a) = w_ref - u_ref
        fb = self.schedule.feedback(p_c, e).tolist()
        w = np.array([u + (wr - ur) * 1.0 + f
                      for u, wr, ur, f in zip(u_mm, self.w_ref.tolist(), self.u_ref.tolist(), fb)])
        x_ref_aug = np.array(xb + u_mm)
        # advance the simplified reference model (constant acceleration over the period)
        h = self.dt_s
        for c in range(4):
            xb[2 * c + 1] += xb[2 * c] * h + 0.5 * a_des[c] * h * h
            xb[2 * c] += a_des[c] * h
        if xb[7] > math.pi or xb[7] < -math.pi:
            xb[7] = wrap_pi(xb[7])
        self.reference_model_state[:] = xb
        return w, x_ref_aug
