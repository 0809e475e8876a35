"""What the three LPV schemes share: input sanitising, the reference, the prefilter, rho and the
integral action.

`LpvController.step` runs, every control period k:

1. the design state x[k] from the `VehicleState` (non-finite input: the last good x is held and
   `invalid_input_count` counts it; a non-finite setpoint holds the last good setpoint);
2. the reference generator: x_ref[k], u_ref[k] are known; it advances to x_ref[k+1] and the
   feed-forward u_ref[k+1] = f⁻¹(x_ref[k+1], x_ref''[k+1]) (design-model inverse); the
   prefilter feed-forward is the exact one-period inverse
   w_ref[k] = (u_ref[k+1] - a u_ref[k]) / (1 - a), so that xu follows u_ref without lag;
3. rho[k] = scheduling_vector(x[k], xu[k]) (3.28), the design's parameters p[k] of it
   (`autopilot.lpv.parameterisation`) and their clipped copy inside the design box;
4. the scheme's law gives the prefilter input w[k] (subclasses: `_law`) from the error
   e[k] = [x - x_r; xu - u_r; xi[k]] (`aug_error`; x_r, u_r the scheme's reference);
5. the integrators advance, xi[k+1] = xi[k] + dt e_c[k], unless held (on the ground) or the last
   period's rotor command saturated (`autopilot.control.integral`);
6. the prefilter advances, xu[k+1] = a xu[k] + (1 - a) w[k]: the filter's state, clipped to
   [0, OMEGA_MAX], is the rotor command for the coming period (plus the rotor-lag lead of
   `motor_lag.py`); with the motor as prefilter the clipped input c[k] is the command and xu the
   model of the rotor speeds (`autopilot.control.prefilter`).

Angles are Euler angles; the yaw error is wrapped to [-pi, pi).
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.feedforward import model_inverse
from autopilot.control.integral import IntegralAction, IntegratorLimits
from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from quadrotor.state import VehicleState
from autopilot.control.limits import ReferenceLimits
from autopilot.control.motor_lag import MotorLagCompensator
from autopilot.control.prefilter import DiscretePrefilter
from autopilot.control.reference import N_CH, N_ORDERS, ReferenceGenerator, SetpointTarget, Trajectory
from quadrotor.frames import wrap_pi
from autopilot.control.state import design_state_from_vehicle_state, design_state_values, scheduling_values
from autopilot.lpv.model import IPSI, N_X
from autopilot.lpv.options import PrefilterMode
from autopilot.lpv.parameterisation import values_function
from quadrotor.airframe import VehicleParams

W_ABS_MAX_FACTOR = 4.0  # |w| is bounded by this times OMEGA_MAX (keeps a wild gain finite)


class LpvController:
    """Base of the three schemes (module docstring). Implements `AttitudeAltitudeController`.

    Parameters
    ----------
    schedule : gain schedule with `feedback(p, e_aug) -> (4,)` = K(p) e_aug (w = K x stabilises
        A_aug + B_aug K)
    polytope : the design box with `clip(p) -> (p_clipped, outside)` (`autopilot.lpv.polytope`)
    model : `LpvModel` of the design: its prefilter (pole, mode) and integrator channels are the
        controller's
    vehicle : the controller's vehicle parameters
    limits : reference generator limits
    loop_hz : control rate [Hz]
    trajectory : optional analytic reference r(t); when set, setpoints are ignored and t is
        measured from the `time_us` of `reset` (or `t0_us`)
    feedforward : model inverted for the feed-forward rotor speeds, "rigid" (exact Newton–Euler,
        default) or "design" (the thesis' design model, p, q, r taken as Euler rates)
    integrator_limits : clamps of the integrator states
    """

    scheme = 0
    name = "base"

    def __init__(
        self,
        schedule,
        polytope,
        model,
        vehicle: VehicleParams,
        limits: ReferenceLimits,
        loop_hz: float,
        trajectory: Trajectory | None = None,
        t0_us: int | None = None,
        feedforward: str = "rigid",
        integrator_limits: IntegratorLimits = IntegratorLimits(),
    ):
        if not (math.isfinite(loop_hz) and loop_hz > 0):
            raise ValueError(f"loop_hz must be positive, got {loop_hz!r}")
        self.schedule = schedule
        self.polytope = polytope
        self.model = model
        self.vehicle = vehicle
        self.limits = limits
        self.loop_hz = float(loop_hz)
        self.dt_s = 1.0 / self.loop_hz
        self.trajectory = trajectory
        self.t0_us = t0_us
        self.generator = ReferenceGenerator(limits, self.dt_s)
        self.setpoint_target = SetpointTarget(limits, self.dt_s)
        self.inverse = model_inverse(vehicle, feedforward)
        self.motor_prefilter = model.options.prefilter is PrefilterMode.MOTOR
        self.prefilter = DiscretePrefilter(model.prefilter_pole_rad_s, self.dt_s, vehicle.omega_max_rad_s,
                                           clip_input=self.motor_prefilter)
        # the motor as prefilter is its own lag model: nothing to compensate
        self.motor_lag = MotorLagCompensator(0.0 if self.motor_prefilter else vehicle.motor_tau_s, self.dt_s,
                                             vehicle.omega_max_rad_s)
        self._to_params = values_function(polytope.box.parameterisation)
        self.integral = IntegralAction(model.integrator_channels, self.dt_s, integrator_limits)
        self._hold_integrators = False
        self._saturated = False
        self._w_abs_max = W_ABS_MAX_FACTOR * vehicle.omega_max_rad_s
        # buffers
        self.x = np.zeros(N_X)
        self.x_ref = np.zeros(N_X)
        self.u_ref = np.zeros(4)
        self._x_ref_next = np.zeros(N_X)
        self._acc_ref_next = np.zeros(4)
        self._u_ref_next = np.zeros(4)
        self.acc_ref = np.zeros(4)
        self.w_ref = np.zeros(4)
        self._e_aug = np.zeros(model.n_aug)
        self._e_list: list[float] = [0.0] * model.n_aug
        self._target = np.zeros((N_CH, N_ORDERS))
        self._or_ref = 0.0
        self._setpoint = AttitudeAltitudeSetpoint()
        self.invalid_input_count = 0
        self.invalid_setpoint_count = 0
        self.last_input_valid = True
        self.steps = 0

    # -- protocol -------------------------------------------------------------------------------
    def reset(self, state: VehicleState, setpoint: AttitudeAltitudeSetpoint) -> None:
        x = design_state_from_vehicle_state(state)
        if not np.all(np.isfinite(x)):
            x = np.zeros(N_X)
            self.invalid_input_count += 1
        self.x[:] = x
        if self.trajectory is not None and self.t0_us is None:
            self.t0_us = int(state.time_us)
        self._setpoint = setpoint if _setpoint_finite(setpoint) else AttitudeAltitudeSetpoint(psi_rad=float(x[IPSI]))
        self.generator.reset(x[1::2], x[0::2])
        self.setpoint_target.reset(float(x[1]))
        self.generator.design_state(self.x_ref)
        self.generator.acceleration(self.acc_ref)
        self._or_ref = 0.0
        self.inverse(self.x_ref, self.acc_ref, self.u_ref, self._or_ref)
        self.prefilter.reset(self.u_ref)
        self.integral.reset()
        self._saturated = False
        self.steps = 0
        self._reset_scheme(x)

    def hold_integrators(self, hold: bool) -> None:
        """Hold (do not update) the integrator states while `hold` (the vehicle on the ground:
        the control step passes the commander's landed state before each `step`)."""
        self._hold_integrators = bool(hold)

    def step(self, state: VehicleState, setpoint: AttitudeAltitudeSetpoint) -> ControlOutput:
        x = self._measure(state)
        target = self._target_now(state, setpoint)
        # reference at k+1 and the prefilter feed-forward
        gen = self.generator
        gen.step(target)
        xr_next, acc_next = gen.design_state_values(), gen.a[:]
        self._x_ref_next[:] = xr_next
        self._acc_ref_next[:] = acc_next
        un = self.inverse(xr_next, acc_next, [0.0] * 4, self._or_ref)
        u_next = self._u_ref_next
        u_next[:] = un
        self._or_ref = un[1] + un[3] - un[0] - un[2]
        self.prefilter.input_for(u_next, self.u_ref, self.w_ref)
        # scheduling (plain floats: numpy's per-call overhead dominates on 4- and 8-vectors)
        rho_l = scheduling_values(x.tolist(), self.prefilter.xu.tolist())
        rho = np.array(rho_l)
        p_c, outside = self.polytope.clip(self._to_params(rho_l))
        w, x_ref_aug = self._law(x, rho, p_c)
        # integrators: xi[k+1] from the error the law used (held on the ground, frozen after a
        # saturated command)
        integ = self.integral
        if integ.channels:
            integ.update(self._e_list, self._hold_integrators, self._saturated)
        wl = w.tolist()
        if not math.isfinite(sum(wl)):
            wl = self.w_ref.tolist()
        lim = self._w_abs_max
        wl = [lim if v > lim else -lim if v < -lim else v for v in wl]
        xu_next = self.prefilter.advance(wl)
        if self.motor_prefilter:
            cmd = self.prefilter.last_command
        else:
            cmd = self.motor_lag.command(xu_next, un, self.u_ref.tolist())
        hi = self.vehicle.omega_max_rad_s
        self._saturated = any(c <= 0.0 or c >= hi for c in cmd) or any(c <= 0.0 or c >= hi for c in xu_next)
        out = ControlOutput(
            rotor_omega_cmd_rad_s=np.array(cmd),
            prefilter_input_rad_s=np.array(wl),
            rho=rho,
            rho_outside_box=outside,
            x_ref=x_ref_aug,
            integrator_state=tuple(integ.xi),
            integrators_frozen=integ.frozen,
        )
        # shift the reference
        self.x_ref, self._x_ref_next = self._x_ref_next, self.x_ref
        self.acc_ref, self._acc_ref_next = self._acc_ref_next, self.acc_ref
        self.u_ref, self._u_ref_next = self._u_ref_next, self.u_ref
        self.steps += 1
        return out

    # -- helpers --------------------------------------------------------------------------------
    def _measure(self, state: VehicleState) -> np.ndarray:
        try:
            x = design_state_values(state)
            ok = math.isfinite(sum(x))
        except (TypeError, ValueError, IndexError):
            ok = False
        self.last_input_valid = ok
        if ok:
            self.x[:] = x
        else:
            self.invalid_input_count += 1
        return self.x

    def _target_now(self, state: VehicleState, setpoint: AttitudeAltitudeSetpoint) -> np.ndarray:
        if self.trajectory is not None:
            t_s = (int(state.time_us) - int(self.t0_us or 0)) * 1e-6 if self.last_input_valid else self.steps * self.dt_s
            tgt = self.trajectory.derivatives(t_s)
            if np.isfinite(tgt).all():
                self._target[:] = tgt
            return self.generator.clamp_target(self._target)
        if _setpoint_finite(setpoint):
            self._setpoint = setpoint
        else:
            self.invalid_setpoint_count += 1
        self._target[:] = self.setpoint_target.update(self._setpoint)
        return self.generator.clamp_target(self._target)

    def aug_error(self, x: list[float], xu: list[float], x_ref: list[float], u_ref: list[float]) -> np.ndarray:
        """e_aug = [x - x_ref; xu - u_ref; xi] with the yaw error wrapped, from plain floats (a shared
        buffer; the readable numpy form is `autopilot.control.readable.aug_error`). The state part
        is kept for the integrators' update of this period."""
        e = [a - b for a, b in zip(x, x_ref)]
        e[IPSI] = wrap_pi(e[IPSI])
        e += [a - b for a, b in zip(xu, u_ref)]
        e += self.integral.xi
        self._e_list = e
        self._e_aug[:] = e
        return self._e_aug

    def _reset_scheme(self, x: np.ndarray) -> None:  # pragma: no cover - overridden
        pass

    def _law(self, x: np.ndarray, rho: np.ndarray, p_c) -> tuple[np.ndarray, np.ndarray]:
        """w[k] and the augmented reference; `rho` the measured scheduling vector, `p_c` the
        design's parameters of it clipped into the box (a list of floats, for K)."""
        raise NotImplementedError


def reference_model_pd_gains(limits: ReferenceLimits) -> tuple[list[float], list[float]]:
    """Critically damped PD gains (kp = w², kd = 2 w) per channel (z, phi, theta, psi) that keep
    the reference models of schemes 2 and 3 on the generator's reference, w the channel bandwidth."""
    w = [limits.altitude_bandwidth_rad_s] + [limits.attitude_bandwidth_rad_s] * 3
    return [wi * wi for wi in w], [2.0 * wi for wi in w]


def reference_model_acceleration(x_ref: list[float], acc_ref: list[float], x_model: list[float],
                                 kp: list[float], kd: list[float]) -> list[float]:
    """Desired accelerations [z'', phi'', theta'', psi''] that keep a reference model (design-state
    layout [z', z, phi', phi, ...]) on the generator's reference: a_ref + kd e_rate + kp e_pos,
    the yaw error wrapped to [-pi, pi)."""
    a_des = []
    for c in range(4):
        dp = x_ref[2 * c + 1] - x_model[2 * c + 1]
        if c == 3:
            dp = wrap_pi(dp)
        a_des.append(acc_ref[c] + kd[c] * (x_ref[2 * c] - x_model[2 * c]) + kp[c] * dp)
    return a_des


def _setpoint_finite(sp: AttitudeAltitudeSetpoint) -> bool:
    vals = [sp.phi_rad, sp.theta_rad, sp.psi_rad, sp.climb_rate_m_s]
    if sp.altitude_m is not None:
        vals.append(sp.altitude_m)
    if sp.body_rate_ff_rad_s is not None:
        vals.extend(sp.body_rate_ff_rad_s)
    if sp.attitude_reference is not None:
        vals.extend(v for row in sp.attitude_reference for v in row)
    if sp.altitude_reference is not None:
        vals.extend(sp.altitude_reference)
    try:
        return all(math.isfinite(float(v)) for v in vals)
    except (TypeError, ValueError):
        return False
