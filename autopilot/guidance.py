"""The controller setpoint of the moment: the flight mode's guidance (`Commander.guidance()`) and,
in OFFBOARD, the offboard client's setpoint, turned into one `AttitudeAltitudeSetpoint`. Where the
guidance (or a fresh offboard position target) has a horizontal target, the horizontal position
loop (`autopilot.navigation.position_control`) gives roll and pitch; otherwise they are the
setpoint's own (level in the automatic modes).

Pure: guidance, offboard setpoint, vehicle time and the horizontal loop of the step in, setpoint out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from autopilot.commander.types import Guidance, GuidanceKind
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.mavlink.setpoints import OffboardSetpoint
from autopilot.navigation.position_control import HorizontalCommand, PositionController
from autopilot.navigation.types import HorizontalTarget, PositionGains, PositionLimits
from autopilot.params.derived import DerivedParams
from autopilot.offboard_trajectory import OffboardTrajectory, finite_rows
from quadrotor.state import VehicleState

_F8 = np.dtype(np.float64)
_OFFBOARD, _LAND = GuidanceKind.OFFBOARD, GuidanceKind.LAND  # globals: cheaper than the enum's attributes


@dataclass(slots=True)
class HorizontalLoop:
    """The horizontal loop for one control step: its controller, the estimate, the gains and
    limits of the moment and the period. `command` is what it gave this step (None: not used,
    and the shell then resets the controller's integrator)."""

    controller: PositionController
    state: VehicleState | None
    gains: PositionGains
    limits: PositionLimits
    dt_s: float
    command: HorizontalCommand | None = None

    def attitude(self, target: HorizontalTarget, psi_rad: float, acc_up_m_s2: float = 0.0) -> tuple[float, float] | None:
        s = self.state
        if s is None:
            return None
        pos, vel = s.pos_ned_m, s.vel_ned_m_s
        if (type(pos) is np.ndarray and type(vel) is np.ndarray and pos.dtype is _F8 and vel.dtype is _F8
                and pos.ndim == 1 and vel.ndim == 1):
            pn, pe = pos.tolist()[:2]  # float64 to float: what float() of each element gives
            vn, ve = vel.tolist()[:2]
        else:
            pn, pe, vn, ve = float(pos[0]), float(pos[1]), float(vel[0]), float(vel[1])
        cmd = self.controller.update_values(pn, pe, vn, ve, psi_rad, target, self.gains, self.limits, self.dt_s,
                                            acc_up_m_s2)
        self.command = cmd
        return None if cmd is None else (cmd.phi_rad, cmd.theta_rad)


class HorizontalLoopParams:
    """The horizontal loop's gains, limits and period from the parameters
    (`PositionGains.from_params`, `PositionLimits.from_params`, 1 / LPV_RATE_HZ), built again only
    after a parameter changed (`autopilot.params.derived`; a plain mapping is read on every call).
    A value the gains or limits refuse raises on every call, as building them each step did."""

    def __init__(self, params: Mapping[str, float]) -> None:
        self._value = DerivedParams(params, lambda p: (PositionGains.from_params(p), PositionLimits.from_params(p),
                                                       1.0 / p["LPV_RATE_HZ"]))
        self._last: HorizontalLoop | None = None

    def current(self) -> tuple[PositionGains, PositionLimits, float]:
        """(gains, limits, dt_s) of the parameters in force."""
        return self._value()

    def loop(self, controller: PositionController, state: VehicleState | None) -> HorizontalLoop:
        """The `HorizontalLoop` of one control step with the parameters in force (`command` None).
        The previous call's loop object is reused when its controller, gains, limits and period
        are the same (valid until the next call, as a control step uses it)."""
        gains, limits, dt_s = self.current()
        last = self._last
        if (last is not None and last.controller is controller and last.gains is gains and last.limits is limits
                and last.dt_s == dt_s):
            last.state = state
            last.command = None
            return last
        self._last = last = HorizontalLoop(controller, state, gains, limits, dt_s)
        return last


def _fresh(t_us: int | None, now_us: int, timeout_us: int) -> bool:
    return t_us is not None and now_us - t_us <= timeout_us


def compose_setpoint(g: Guidance, offboard: OffboardSetpoint, now_us: int, offboard_timeout_us: int,
                     trajectory: OffboardTrajectory | None = None,
                     horizontal: HorizontalLoop | None = None) -> AttitudeAltitudeSetpoint:
    """The controller setpoint for the mode's guidance. In offboard, an altitude target counts
    while it is fresh (within COM_OF_LOSS_T), otherwise the thrust field's climb command does.
    With a `trajectory` (LPV_OFB_TRAJ = 1) its reconstructed value and derivatives at `now_us`
    are handed on as the reference of each channel it has samples for."""
    kind = g.kind
    if kind is _OFFBOARD:
        return _offboard(g, offboard, now_us, offboard_timeout_us, trajectory, horizontal)
    phi = theta = 0.0
    target = g.horizontal
    if target is not None and horizontal is not None:
        tilt = horizontal.attitude(target, g.psi_rad)
        if tilt is not None:
            phi, theta = tilt
    if kind is _LAND:
        return AttitudeAltitudeSetpoint(phi, theta, g.psi_rad, None, g.climb_rate_m_s)
    return AttitudeAltitudeSetpoint(phi, theta, g.psi_rad, g.altitude_m, g.altitude_rate_ff_m_s)


def _offboard(g: Guidance, o: OffboardSetpoint, now_us: int, timeout_us: int, trajectory: OffboardTrajectory | None,
              horizontal: HorizontalLoop | None) -> AttitudeAltitudeSetpoint:
    fresh_alt = o.altitude_m is not None and _fresh(o.altitude_time_us, now_us, timeout_us)
    fresh_pos = _fresh(o.position_time_us, now_us, timeout_us)
    psi = g.psi_rad if o.psi_rad is None else o.psi_rad
    rates = o.body_rate_ff_rad_s
    since_s = (now_us - o.position_time_us) * 1e-6 if o.position_time_us is not None else 0.0
    if o.yaw_rate_rad_s is not None and fresh_pos:  # yaw-rate control: the heading integrates the rate
        psi = math.remainder(psi + o.yaw_rate_rad_s * since_s, math.tau)
        rates = (0.0, 0.0, o.yaw_rate_rad_s)
    phi, theta = o.phi_rad, o.theta_rad
    if o.horizontal is not None and fresh_pos:
        tilt = horizontal.attitude(o.horizontal, psi) if horizontal is not None else None
        phi, theta = tilt if tilt is not None else (0.0, 0.0)
    att_ref = alt_ref = None
    if trajectory is not None and o.horizontal is None:
        att_ref = trajectory.attitude_rows(now_us)
        alt_ref = trajectory.altitude_row(now_us) if fresh_alt else None
        att_ref, alt_ref = (att_ref if finite_rows(att_ref) else None), (alt_ref if finite_rows([alt_ref]) else None)
    if fresh_alt:  # extrapolated along its feed-forward rate (vz with z, else 0) since it arrived
        rate = o.altitude_rate_ff_m_s
        alt = o.altitude_m + rate * (now_us - o.altitude_time_us) * 1e-6
        return AttitudeAltitudeSetpoint(phi, theta, psi, alt, rate, rates, att_ref, alt_ref)
    climb = o.climb_rate_m_s
    if o.climb_accel_m_s2 is not None and fresh_pos:  # vertical acceleration control
        climb += o.climb_accel_m_s2 * since_s
    return AttitudeAltitudeSetpoint(phi, theta, psi, None, climb, rates, att_ref)
