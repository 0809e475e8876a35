"""The seam between the flight-control cores and the shells around them.

The autopilot process (MAVLink, modes, scheduler) and the in-process simulation both talk to a
controller only through these types. Everything here is pure: arrays in, arrays out, no clock.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from autopilot.frozen_init import fast_slots_init
from quadrotor.state import VehicleState


@fast_slots_init
@dataclass(frozen=True, slots=True)
class AttitudeAltitudeSetpoint:
    """What a pilot, a flight mode or an offboard client asks of the LPV loop.

    `altitude_m` (up) holds an altitude target, and `climb_rate_m_s` is then its rate (a
    feed-forward, 0 for a fixed altitude); when `altitude_m` is None, `climb_rate_m_s` (up) is
    integrated into an altitude target by the reference generator. `body_rate_ff_rad_s` is an optional
    feed-forward of body rates (SET_ATTITUDE_TARGET), None when masked.

    `attitude_reference` (rows phi, theta, psi) and `altitude_reference` (altitude up), when given,
    are the reference's value and its first four time derivatives at this instant (a sample of a
    smooth trajectory, e.g. an offboard trajectory stream, `autopilot.offboard_trajectory`): the
    reference generator then follows them as it follows an analytic r(t), and the plain fields of
    that channel are only for display.
    """

    phi_rad: float = 0.0
    theta_rad: float = 0.0
    psi_rad: float = 0.0
    altitude_m: float | None = None
    climb_rate_m_s: float = 0.0
    body_rate_ff_rad_s: tuple[float, float, float] | None = None
    attitude_reference: tuple[tuple[float, ...], ...] | None = None
    altitude_reference: tuple[float, ...] | None = None


@fast_slots_init
@dataclass(frozen=True, slots=True)
class ControlOutput:
    """One control step's result.

    rotor_omega_cmd_rad_s : rotor speed commands (prefilter output u = xu), clipped to
        [0, OMEGA_MAX] [rad/s]
    prefilter_input_rad_s : the LPV design input w (Apkarian prefilter input) [rad/s]
    rho : scheduling vector used for K(rho) (8,), before clipping to the box
    rho_outside_box : True when rho left the design box this step (the guarantee was left)
    x_ref : augmented reference state the loop tracked (12,)
    integrator_state : the integrator states xi[k+1] after this step, in the design's channel
        order (z, phi, theta, psi; those integrated) [m s, rad s]; () without integral action
    integrators_frozen : True when this step did not update them (held on the ground, or the
        previous command saturated)
    """

    rotor_omega_cmd_rad_s: np.ndarray
    prefilter_input_rad_s: np.ndarray
    rho: np.ndarray
    rho_outside_box: bool
    x_ref: np.ndarray = field(default_factory=lambda: np.zeros(12))
    integrator_state: tuple[float, ...] = ()
    integrators_frozen: bool = False


class AttitudeAltitudeController(Protocol):
    """A complete attitude/altitude loop: reference generator + one LPV scheme + prefilter."""

    def reset(self, state: VehicleState, setpoint: AttitudeAltitudeSetpoint) -> None:
        """Start from `state` (reference generator and prefilter initialised on it)."""

    def step(self, state: VehicleState, setpoint: AttitudeAltitudeSetpoint) -> ControlOutput:
        """Advance one control period (the period is fixed at construction)."""

    def hold_integrators(self, hold: bool) -> None:
        """Hold the integral action while `hold` (the vehicle is on the ground); a loop without
        integrators ignores it."""
