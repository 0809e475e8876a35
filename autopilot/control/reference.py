"""Reference generator: the thesis' trajectory planner (4.1.1), a jerk-limited 4th-order prefilter.

Per channel c in (z, phi, theta, psi) the generator keeps position p, rate v, acceleration a and
jerk j and is driven by the snap

    s = r'''' + k4 (j_cmd - j),   j_cmd = sat(r''' + k3 (a_cmd - a), J)
    a_cmd = sat(r'' + k2 (v_cmd - v), A),   v_cmd = sat(r' + k1 (r - p), V)

with k4 = 4w, k3 = 3w/2, k2 = 2w/3, k1 = w/4. Unsaturated, the error r - p obeys
(s + w)^4 = 0 (critically damped, no overshoot on a step), and an analytic r(t) with its four
derivatives is followed exactly once the start-up transient has died out. Saturating the nested
commands limits rate, acceleration and jerk. Discrete setpoints (2–50 Hz) are held and the
derivatives of r are zero (or the body-rate feed-forward); the chain is integrated exactly for a
constant snap over each control period.

The angle references are Euler angles (ZYX) and their derivatives; z is altitude up.
"""
from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from quadrotor import frames
from quadrotor.frames import wrap_pi

CH_Z, CH_PHI, CH_THETA, CH_PSI = range(4)
N_CH = 4
N_ORDERS = 5


class Trajectory(Protocol):
    """An analytic reference r(t) with derivatives, channels (z [m, up], phi, theta, psi [rad])."""

    def derivatives(self, t_s: float) -> np.ndarray:
        """(4, 5) array: row = channel (z, phi, theta, psi), column = derivative order 0..4."""


class ReferenceGenerator:
    """Smooth, rate/accel/jerk-limited reference from a target (module docstring).

    Parameters
    ----------
    limits : the bounds and bandwidths
    dt_s : control period [s]
    """

    def __init__(self, limits: ReferenceLimits, dt_s: float):
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")
        self.limits = limits
        self.dt_s = float(dt_s)
        lim = limits
        w = [lim.altitude_bandwidth_rad_s] + [lim.attitude_bandwidth_rad_s] * 3
        self._k1 = [wi / 4.0 for wi in w]
        self._k2 = [2.0 * wi / 3.0 for wi in w]
        self._k3 = [1.5 * wi for wi in w]
        self._k4 = [4.0 * wi for wi in w]
        self._vmax = [lim.max_climb_rate_m_s] + [lim.max_rate_rad_s] * 3
        self._amax = [lim.max_vert_accel_m_s2] + [lim.max_accel_rad_s2] * 3
        self._jmax = [lim.max_vert_jerk_m_s3] + [lim.max_jerk_rad_s3] * 3
        self.p = [0.0] * N_CH
        self.v = [0.0] * N_CH
        self.a = [0.0] * N_CH
        self.j = [0.0] * N_CH

    def reset(self, position: np.ndarray, rate: np.ndarray) -> None:
        """Start at the measured position and rate (acceleration and jerk zero)."""
        self.p = [float(x) for x in position]
        self.v = [max(-vm, min(vm, float(x))) for x, vm in zip(rate, self._vmax)]
        self.a = [0.0] * N_CH
        self.j = [0.0] * N_CH

    def clamp_target(self, target: np.ndarray) -> np.ndarray:
        """Clip the tilt of a target (4, 5) in place; a clipped channel's derivatives are zeroed."""
        tmax = self.limits.max_tilt_rad
        for c in (CH_PHI, CH_THETA):
            if target[c, 0] > tmax or target[c, 0] < -tmax:
                target[c, 0] = tmax if target[c, 0] > 0 else -tmax
                target[c, 1:] = 0.0
        return target

    def step(self, target: np.ndarray) -> None:
        """Advance one period towards `target` (4, 5) (position and derivatives 1..4 per channel)."""
        dt = self.dt_s
        dt2, dt3, dt4 = dt * dt / 2.0, dt * dt * dt / 6.0, dt ** 4 / 24.0
        p, v, a, j = self.p, self.v, self.a, self.j
        rows = target.tolist()
        for c in range(N_CH):
            r0, r1, r2, r3, r4 = rows[c]
            err = r0 - p[c]
            if c == CH_PSI:
                err = wrap_pi(err)
            vm, am, jm = self._vmax[c], self._amax[c], self._jmax[c]
            vc = r1 + self._k1[c] * err
            vc = vm if vc > vm else -vm if vc < -vm else vc
            ac = r2 + self._k2[c] * (vc - v[c])
            ac = am if ac > am else -am if ac < -am else ac
            jc = r3 + self._k3[c] * (ac - a[c])
            jc = jm if jc > jm else -jm if jc < -jm else jc
            s = r4 + self._k4[c] * (jc - j[c])
            pc = p[c] + v[c] * dt + a[c] * dt2 + j[c] * dt3 + s * dt4
            vn = v[c] + a[c] * dt + j[c] * dt2 + s * dt3
            an = a[c] + j[c] * dt + s * dt2
            jn = j[c] + s * dt
            if c == CH_PSI and (pc > math.pi or pc < -math.pi):
                pc = wrap_pi(pc)
            p[c] = pc
            v[c] = vm if vn > vm else -vm if vn < -vm else vn
            a[c] = am if an > am else -am if an < -am else an
            j[c] = jm if jn > jm else -jm if jn < -jm else jn

    def design_state(self, out: np.ndarray) -> np.ndarray:
        """The reference as a design state [z', z, phi', phi, theta', theta, psi', psi] into `out`."""
        for c in range(N_CH):
            out[2 * c] = self.v[c]
            out[2 * c + 1] = self.p[c]
        return out

    def design_state_values(self) -> list[float]:
        """`design_state` as a new list of floats."""
        v, p = self.v, self.p
        return [v[0], p[0], v[1], p[1], v[2], p[2], v[3], p[3]]

    def acceleration(self, out: np.ndarray) -> np.ndarray:
        """[z'', phi'', theta'', psi''] into `out`."""
        out[:] = self.a
        return out


class SetpointTarget:
    """Turns discrete `AttitudeAltitudeSetpoint`s into a generator target (4, 5).

    The altitude target is `altitude_m` when given (with `climb_rate_m_s` as its rate feed-forward),
    else the climb rate is integrated (clamped to the climb-rate limit) from the last altitude target. A body-rate feed-forward becomes an
    Euler-rate target derivative, T(phi, theta) [p, q, r].
    """

    def __init__(self, limits: ReferenceLimits, dt_s: float):
        self.limits = limits
        self.dt_s = dt_s
        self.altitude_m = 0.0
        self.target = np.zeros((N_CH, N_ORDERS))

    def reset(self, altitude_m: float) -> None:
        self.altitude_m = float(altitude_m)

    def update(self, sp: AttitudeAltitudeSetpoint) -> np.ndarray:
        """The target for this period (a view, valid until the next call)."""
        t = self.target
        t[:] = 0.0
        vmax = self.limits.max_climb_rate_m_s
        if sp.altitude_reference is not None:
            t[CH_Z] = sp.altitude_reference
            self.altitude_m = float(sp.altitude_reference[0])
        elif sp.altitude_m is not None:
            self.altitude_m = float(sp.altitude_m)
            rate = float(sp.climb_rate_m_s)  # the altitude's own rate (feed-forward), 0 if fixed
            t[CH_Z, 1] = max(-vmax, min(vmax, rate)) if math.isfinite(rate) else 0.0
        else:
            climb = max(-vmax, min(vmax, float(sp.climb_rate_m_s)))
            self.altitude_m += climb * self.dt_s
            t[CH_Z, 1] = climb
        t[CH_Z, 0] = self.altitude_m
        if sp.attitude_reference is not None:
            t[CH_PHI:] = sp.attitude_reference
            t[CH_PSI, 0] = wrap_pi(t[CH_PSI, 0])
            return t
        t[CH_PHI, 0] = sp.phi_rad
        t[CH_THETA, 0] = sp.theta_rad
        t[CH_PSI, 0] = wrap_pi(sp.psi_rad)
        if sp.body_rate_ff_rad_s is not None:
            p, q, r = sp.body_rate_ff_rad_s
            rates = frames.euler_rates_from_body_rates(sp.phi_rad, sp.theta_rad, p, q, r)
            t[CH_PHI:, 1] = rates
        return t
