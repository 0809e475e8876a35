"""Integral action on the tracking error, with anti-windup (docs/control_schemes.md, "Integral action").

For each integrated channel c (z, phi, theta, psi: the design model's integrator states, in the
order of `autopilot.lpv.options.CHANNELS`), with e_c the channel's position error of the period
(the yaw error already wrapped to [-pi, pi)):

    xi_c[k+1] = clip(xi_c[k] + dt e_c[k], -xi_max_c, xi_max_c)      (forward Euler, as verified)

unless the integrators are frozen for the period (conditional integration):
  * `held`: the vehicle is on the ground or not flying (the commander's landed state), so an error
    the vehicle cannot remove (the ground, a setpoint below it) is not accumulated;
  * `saturated`: the previous period's rotor command had a rotor at 0 or at OMEGA_MAX, so the
    loop was not acting linearly and the integrator would wind up.
The feedback uses xi[k] (the state before the update), as in the discrete loop the verification
checks (`autopilot.lpv.verify.discrete_closed_loop`). `reset` zeroes xi (at arming).

Plain floats (the control step); the readable numpy form is
`autopilot.control.readable.integral_update`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.lpv.model import CHANNEL_POSITION


@dataclass(frozen=True)
class IntegratorLimits:
    """|xi_z| <= z_max_m_s [m s], |xi_angle| <= angle_max_rad_s [rad s] (LPV_INT_ZMAX, LPV_INT_AMAX)."""

    z_max_m_s: float = 2.0
    angle_max_rad_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("z_max_m_s", "angle_max_rad_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")

    def for_channel(self, channel: str) -> float:
        return self.z_max_m_s if channel == "z" else self.angle_max_rad_s


class IntegralAction:
    """The integrator states of `channels` (module docstring).

    Parameters
    ----------
    channels : integrated channels, e.g. ("z", "psi") (the design's `integrator_channels`)
    dt_s : control period [s]
    limits : the clamps
    """

    def __init__(self, channels: tuple[str, ...], dt_s: float, limits: IntegratorLimits = IntegratorLimits()):
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")
        unknown = [c for c in channels if c not in CHANNEL_POSITION]
        if unknown:
            raise ValueError(f"unknown channel(s) {unknown}")
        self.channels = tuple(channels)
        self.positions = tuple(CHANNEL_POSITION[c] for c in self.channels)
        self.dt_s = float(dt_s)
        self.limits = limits
        self._max = [limits.for_channel(c) for c in self.channels]
        self.xi = [0.0] * len(self.channels)
        self.frozen = False
        self.frozen_steps = 0

    def reset(self) -> None:
        self.xi = [0.0] * len(self.channels)
        self.frozen = False
        self.frozen_steps = 0

    def update(self, e_state: list[float], held: bool, saturated: bool) -> list[float]:
        """Advance with the period's state error `e_state` (the 8 design-state errors, plain
        floats); returns the new xi (a list owned by this object). Non-finite errors are not
        integrated (the state is kept)."""
        frozen = held or saturated
        self.frozen = frozen
        if frozen:
            self.frozen_steps += 1
            return self.xi
        h = self.dt_s
        xi = self.xi
        for k, pos in enumerate(self.positions):
            v = xi[k] + h * e_state[pos]
            m = self._max[k]
            if v > m:
                v = m
            elif v < -m:
                v = -m
            elif v != v:  # NaN: keep the state
                v = xi[k]
            xi[k] = v
        return xi
