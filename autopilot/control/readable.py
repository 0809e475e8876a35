"""Readable numpy forms of the control step's hot-path operations: the references the fast
plain-float code is tested against (randomised equality tests in `tests/control/test_readable.py`).

The control step runs 250–1000 times a second, where numpy's per-call overhead on 4- and
8-vectors dominates; production code therefore works on lists of floats. Each function here states
the same arithmetic the way the equations read, and `ReadableFeedbackFeedforward` composes them
into a whole scheme-1 step. Nothing in production calls this module.
"""
from __future__ import annotations

import numpy as np

from autopilot.control.feedback_feedforward import FeedbackFeedforward
from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from quadrotor.airframe import VehicleParams
from quadrotor.frames import wrap_pi
from autopilot.lpv.model import IPSI, N_X, scheduling_vector
from autopilot.lpv.parameterisation import params_from_rho
from quadrotor.state import VehicleState


def prefilter_advance(xu: np.ndarray, w: np.ndarray, a: float, omega_max_rad_s: float) -> np.ndarray:
    """xu[k+1] = clip(a xu[k] + (1 - a) w[k], 0, omega_max) (Apkarian prefilter, ZOH;
    `autopilot.control.prefilter.DiscretePrefilter.advance`)."""
    return np.clip(a * np.asarray(xu, float) + (1.0 - a) * np.asarray(w, float), 0.0, omega_max_rad_s)


def motor_prefilter_advance(xu: np.ndarray, w: np.ndarray, a: float, omega_max_rad_s: float
                            ) -> tuple[np.ndarray, np.ndarray]:
    """The motor as prefilter: c[k] = clip(w[k], 0, omega_max), xu[k+1] = a xu[k] + (1 - a) c[k];
    returns (xu[k+1], c[k]) (`DiscretePrefilter.advance` with `clip_input`)."""
    c = np.clip(np.asarray(w, float), 0.0, omega_max_rad_s)
    return a * np.asarray(xu, float) + (1.0 - a) * c, c


def integral_update(xi: np.ndarray, e_state: np.ndarray, positions: tuple[int, ...], dt_s: float,
                    xi_max: np.ndarray, frozen: bool) -> np.ndarray:
    """xi[k+1] = clip(xi[k] + dt C_I e[k], -xi_max, xi_max), or xi[k] when frozen; a non-finite
    entry keeps its old value (`autopilot.control.integral.IntegralAction.update`)."""
    xi = np.asarray(xi, float)
    if frozen:
        return xi.copy()
    new = np.clip(xi + dt_s * np.asarray(e_state, float)[list(positions)], -xi_max, xi_max)
    return np.where(np.isnan(new), xi, new)


def rigid_acceleration(x: np.ndarray, omega_rad_s: np.ndarray, vehicle: VehicleParams) -> np.ndarray:
    """[z'', phi'', theta'', psi''] of the rigid body in the design-state layout
    (`autopilot.control.rigid_model_step.RigidModelStep.acceleration`):

        w = E(eta) eta',  w' = I⁻¹ (tau - w x (I w + h)),  eta'' = E⁻¹ (w' - E'(eta, eta') eta')
    """
    v = vehicle
    x = np.asarray(x, float)
    o = np.asarray(omega_rad_s, float)
    eta_d = x[[2, 4, 6]]
    ph, th = x[3], x[5]
    sf, cf, st, ct = np.sin(ph), np.cos(ph), np.sin(th), np.cos(th)
    e = np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])
    phd, thd, _ = eta_d
    # d/dt of E (through phi, theta)
    e_dot = np.array([[0.0, 0.0, -ct * thd],
                      [0.0, -sf * phd, cf * ct * phd - sf * st * thd],
                      [0.0, -cf * phd, -sf * ct * phd - cf * st * thd]])
    w = e @ eta_d
    inertia = np.diag([v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2])
    wrench = v.mixer @ (o * o)  # [T, tx, ty, tz]
    h = np.array([0.0, 0.0, v.j_tp_n_m_s2 * (o[1] + o[3] - o[0] - o[2])])
    w_dot = np.linalg.solve(inertia, wrench[1:] - np.cross(w, inertia @ w + h))
    eta_dd = np.linalg.solve(e, w_dot - e_dot @ eta_d)
    zdd = cf * ct * wrench[0] / v.mass_kg - v.gravity_m_s2
    return np.concatenate([[zdd], eta_dd])


def integrate_rigid_period(x: np.ndarray, xu: np.ndarray, w: np.ndarray, decay: float, dt_s: float,
                           vehicle: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """One period of the rigid-body model with the prefilter solved exactly for w held, x by RK4
    (`RigidModelStep.advance`)."""
    half = np.sqrt(decay)
    uh, u1 = w + half * (xu - w), w + decay * (xu - w)

    def f(s, u):
        acc = rigid_acceleration(s, u, vehicle)
        out = np.empty(8)
        out[0::2], out[1::2] = acc, s[0::2]
        return out

    h = dt_s
    k1 = f(x, xu)
    k2 = f(x + 0.5 * h * k1, uh)
    k3 = f(x + 0.5 * h * k2, uh)
    k4 = f(x + h * k3, u1)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), u1


def motor_lag_command(xu_next: np.ndarray, u_ref_next: np.ndarray, u_ref_now: np.ndarray, lead: float,
                      omega_max_rad_s: float) -> np.ndarray:
    """c[k] = clip(xu[k+1] + beta/(1-beta) (u_ref[k+1] - u_ref[k]), 0, omega_max)
    (`autopilot.control.motor_lag.MotorLagCompensator.command`)."""
    return np.clip(np.asarray(xu_next, float) + lead * (np.asarray(u_ref_next, float) - np.asarray(u_ref_now, float)),
                   0.0, omega_max_rad_s)


def clip_to_box(rho: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, bool]:
    """rho clipped into [lower, upper]; non-finite entries take the box centre; whether it was
    outside (`autopilot.lpv.polytope.Polytope.clip`)."""
    rho = np.asarray(rho, dtype=float)
    finite = np.isfinite(rho)
    safe = np.where(finite, rho, 0.5 * (lower + upper))
    clipped = np.minimum(np.maximum(safe, lower), upper)
    return clipped, bool((not finite.all()) or np.any(clipped != safe))


def aug_error(x: np.ndarray, xu: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray,
              xi: np.ndarray = np.zeros(0)) -> np.ndarray:
    """e_aug = [x - x_ref; xu - u_ref; xi], the yaw error wrapped to [-pi, pi)
    (`autopilot.control.lpv_controller.LpvController.aug_error`)."""
    e = np.concatenate([np.asarray(x, float) - x_ref, np.asarray(xu, float) - u_ref, np.asarray(xi, float)])
    e[IPSI] = wrap_pi(e[IPSI])
    return e


def integrate_period(a8: np.ndarray, b8: np.ndarray, c8: np.ndarray, x: np.ndarray, xu: np.ndarray,
                     w: np.ndarray, decay: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One period of x' = A x + B xu(t) + c with the prefilter solved exactly for w held
    (`autopilot.control.design_model_step.DesignModelStep.advance`).

    xu(t) = w + (xu - w) e^{-p t} (3.42–3.46, zero-order hold); x by RK4 with that xu(t).
    `decay` = e^{-p dt}. Linear in (x, xu, w, c), so two systems integrated with the same A, B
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


class ReadableFeedbackFeedforward(FeedbackFeedforward):
    """Scheme 1 (thesis 4.12) with every hot-path operation in its numpy form:

        w_ref[k] = (u_ref[k+1] - a u_ref[k]) / (1 - a)
        rho[k]   = scheduling_vector(x[k], xu[k]),  p[k] its box parameters, clipped into the box
        e[k]     = [x - x_ref; xu - u_ref; xi[k]]
        w[k]     = sat(w_ref[k] + K(p) e[k]),  K(p) = sum_i pi_i(p) K_i
        xi[k+1]  = xi[k] + dt e_c[k] unless held or the last command saturated (clamped)
        filter:  xu[k+1] = clip(a xu[k] + (1 - a) w[k]),  command = motor-lag lead on the feed-forward
        motor:   c[k] = clip(w[k]) is the command,  xu[k+1] = a xu[k] + (1 - a) c[k]

    The reference generator, the feed-forward inverse and the measurement are the production ones
    (they have no second form)."""

    def reset(self, state: VehicleState, setpoint: AttitudeAltitudeSetpoint) -> None:
        super().reset(state, setpoint)
        self._xi = np.zeros(len(self.integral.channels))
        self._sat = False

    def step(self, state: VehicleState, setpoint: AttitudeAltitudeSetpoint) -> ControlOutput:
        x = self._measure(state).copy()
        target = self._target_now(state, setpoint)
        gen = self.generator
        gen.step(target)
        x_ref_next = np.array(gen.design_state_values())
        acc_next = np.array(gen.a)
        u_next = np.array(self.inverse(x_ref_next.tolist(), acc_next.tolist(), [0.0] * 4, self._or_ref))
        self._or_ref = float(u_next[1] + u_next[3] - u_next[0] - u_next[2])
        a = self.prefilter.a
        w_ref = (u_next - a * self.u_ref) / (1.0 - a)
        xu = self.prefilter.xu.copy()
        rho = scheduling_vector(x, xu)
        poly = self.polytope
        p = params_from_rho(poly.box.parameterisation, rho)
        p_c, outside = clip_to_box(p, poly.lower, poly.upper)
        gain = np.tensordot(poly.weights(p_c), self.schedule.vertex_gains, axes=1)
        e = aug_error(x, xu, self.x_ref, self.u_ref, self._xi)
        w = w_ref + gain @ e
        integ = self.integral
        frozen = self._hold_integrators or self._sat
        xi_max = np.array([integ.limits.for_channel(c) for c in integ.channels])
        self._xi = integral_update(self._xi, e[:N_X], integ.positions, self.dt_s, xi_max, frozen)
        if not np.all(np.isfinite(w)):
            w = w_ref.copy()
        w = np.clip(w, -self._w_abs_max, self._w_abs_max)
        hi = self.prefilter.omega_max_rad_s
        if self.motor_prefilter:
            xu_next, cmd = motor_prefilter_advance(xu, w, a, hi)
        else:
            xu_next = prefilter_advance(xu, w, a, hi)
            cmd = motor_lag_command(xu_next, u_next, self.u_ref, self.motor_lag.lead, self.motor_lag.omega_max_rad_s)
        self.prefilter.xu[:] = xu_next
        self._sat = bool(np.any((cmd <= 0.0) | (cmd >= hi)) or np.any((xu_next <= 0.0) | (xu_next >= hi)))
        out = ControlOutput(rotor_omega_cmd_rad_s=cmd, prefilter_input_rad_s=w, rho=rho, rho_outside_box=outside,
                            x_ref=np.concatenate([self.x_ref, self.u_ref]), integrator_state=tuple(self._xi),
                            integrators_frozen=bool(frozen and integ.channels))
        self.w_ref[:] = w_ref
        self.x_ref, self.acc_ref, self.u_ref = x_ref_next, acc_next, u_next
        self.steps += 1
        return out


__all__ = ["ReadableFeedbackFeedforward", "aug_error", "clip_to_box", "integral_update", "integrate_period",
           "integrate_rigid_period", "motor_lag_command", "motor_prefilter_advance", "prefilter_advance",
           "rigid_acceleration"]
