"""Offboard intake: setpoint message fields in, the current `OffboardSetpoint` out.

Parses with the limits of the moment (LPV_TILT_MAX, MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX,
MPC_Z_VEL_MAX_UP/DN,
LPV_ALT_MAX), counts rejected and sanitised setpoints, and tells the commander that a setpoint
arrived (the offboard timeout). The parsing itself is pure (`autopilot.mavlink.setpoints`).
With LPV_OFB_TRAJ = 1 every accepted setpoint is also a sample of a smooth trajectory at the
vehicle time its `time_boot_ms` gives (`autopilot.offboard_trajectory`).
Implements `autopilot.mavlink.context.OffboardInput`.
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

from autopilot.commander.commander import Commander
from autopilot.mavlink.faults import FaultCounter, InputFault
from autopilot.mavlink.position_targets import PositionTargetMessage, parse_position_target_full
from autopilot.mavlink.setpoints import (POS_IGNORE_VZ, POS_IGNORE_Z, OffboardLimits, OffboardSetpoint, ParseResult,
                                         parse_attitude_target, parse_position_target)
from autopilot.offboard_trajectory import OffboardTrajectory
from autopilot.params.derived import DerivedParams
from quadrotor.frames import GeodeticOrigin
from quadrotor.state import VehicleState


def offboard_limits(p: Mapping[str, float]) -> OffboardLimits:
    rates = tuple(math.radians(p[name]) for name in ("MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX"))
    return OffboardLimits(math.radians(p["LPV_TILT_MAX"]), rates, p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"],
                          p["LPV_ALT_MAX"])


class OffboardIntake:
    """Parameters: `state`, `origin` and `home_up_m` give the estimate, the local frame's geodetic
    origin and home's altitude above it, for position targets in the body and global frames."""

    def __init__(self, params: Mapping[str, float], commander: Commander, faults: FaultCounter,
                 now_us: Callable[[], int], state: Callable[[], VehicleState | None] = lambda: None,
                 origin: Callable[[], GeodeticOrigin | None] = lambda: None,
                 home_up_m: Callable[[], float] = lambda: 0.0) -> None:
        self._params = params
        # read every control step: derived once per parameter change (autopilot/params/derived.py)
        self._trajectory_mode = DerivedParams(params, lambda p: int(p["LPV_OFB_TRAJ"]) == 1)
        self._timeout_us = DerivedParams(params, lambda p: int(p["COM_OF_LOSS_T"] * 1e6))
        self._commander = commander
        self._faults = faults
        self._now_us = now_us
        self._state = state
        self._origin = origin
        self._home_up_m = home_up_m
        self.setpoint = OffboardSetpoint()
        self.attitude_mask = 0  # the type_mask of the last SET_ATTITUDE_TARGET (echoed in ATTITUDE_TARGET)
        self.trajectory = OffboardTrajectory()
        self._last_sample_us: int | None = None
        self._attitude_in_use = False
        self._position_listeners: list[Callable[[int, float, float, float], None]] = []

    def on_position_target(self, listener: Callable[[int, float, float, float], None]) -> None:
        """Call `listener(now_us, z_ned_m, vz_ned_m_s, yaw_rad)` for every accepted position target."""
        self._position_listeners.append(listener)

    @property
    def kinds_in_use(self) -> tuple[bool, bool]:
        """(attitude, altitude): which setpoint kinds the client is giving."""
        return self._attitude_in_use and self.setpoint.horizontal is None, self.setpoint.altitude_m is not None

    def trajectory_mode(self) -> bool:
        """LPV_OFB_TRAJ = 1: accepted setpoints are samples of a smooth trajectory."""
        return self._trajectory_mode()

    def step_trajectory(self) -> OffboardTrajectory | None:
        """The trajectory a control step hands to `compose_setpoint`: None unless `trajectory_mode()`."""
        return self.trajectory if self._trajectory_mode() else None

    def timeout_us(self) -> int:
        """The offboard setpoint's freshness window, COM_OF_LOSS_T [µs] (int(seconds * 1e6))."""
        return self._timeout_us()

    def attitude_target(self, q: tuple[float, ...], body_rates: tuple[float, float, float], thrust: float,
                        type_mask: int, time_boot_ms: int = 0) -> None:
        res = parse_attitude_target(self.setpoint, q, body_rates, thrust, type_mask, offboard_limits(self._params))
        if self._take(res):
            self.attitude_mask = type_mask
            self._attitude_in_use = not type_mask & 128
            if self.trajectory_mode() and not type_mask & 128:
                # the sample as sent (finite, it was parsed): the trajectory's own rates, not the
                # clipped feed-forward, or the interpolant's derivatives would contradict its values;
                # the reference generator bounds what is flown
                sp = self.setpoint
                rates = None if sp.body_rate_ff_rad_s is None else tuple(
                    0.0 if type_mask & bit else float(v) for v, bit in zip(body_rates, (1, 2, 4)))
                self.trajectory.add_attitude(self._sample_time_us(time_boot_ms), sp.phi_rad, sp.theta_rad,
                                             sp.psi_rad, rates)

    def position_target(self, frame: int, type_mask: int, z_ned_m: float, vz_ned_m_s: float, yaw_rad: float,
                        time_boot_ms: int = 0) -> None:
        res = parse_position_target(self.setpoint, self._now_us(), frame, type_mask, z_ned_m, vz_ned_m_s, yaw_rad,
                                    offboard_limits(self._params))
        if not self._take(res):
            return
        for listener in self._position_listeners:
            listener(self._now_us(), z_ned_m, vz_ned_m_s, yaw_rad)
        if self.trajectory_mode() and not type_mask & POS_IGNORE_Z:
            rate = None if type_mask & POS_IGNORE_VZ else -float(vz_ned_m_s)  # as sent, as for the attitude
            self.trajectory.add_altitude(self._sample_time_us(time_boot_ms), self.setpoint.altitude_m, rate)

    def position_target_full(self, message: PositionTargetMessage) -> None:
        """SET_POSITION_TARGET_LOCAL_NED with horizontal content (or in the body frame) and
        SET_POSITION_TARGET_GLOBAL_INT (`autopilot.mavlink.position_targets`)."""
        res = parse_position_target_full(self.setpoint, self._now_us(), message, self._state(), self._origin(),
                                         self._home_up_m(), offboard_limits(self._params))
        h = res.setpoint.horizontal if res.setpoint is not None else None
        self._take(res, needs_position=h is not None and (h.pos_ne_m is not None or h.vel_ne_m_s is not None))

    def _sample_time_us(self, time_boot_ms: int) -> int:
        """The vehicle time a trajectory sample is for: its `time_boot_ms` when that is within
        COM_OF_LOSS_T of vehicle time, else its arrival. A gap longer than COM_OF_LOSS_T since the
        previous sample starts a new trajectory (the old samples are dropped)."""
        now = self._now_us()
        window = self._timeout_us()
        t = int(time_boot_ms) * 1000
        if abs(t - now) > window:
            t = now
        if self._last_sample_us is not None and abs(t - self._last_sample_us) > window:
            self.trajectory.clear()
        self._last_sample_us = t
        return t

    def _take(self, res: ParseResult, needs_position: bool = False) -> bool:
        if res.setpoint is None:
            assert res.rejection is not None
            self._faults.record(InputFault.BAD_SETPOINT, res.rejection.value)
            return False
        for fix in res.sanitised:
            self._faults.record(InputFault.SANITISED_SETPOINT, fix.value)
        self.setpoint = res.setpoint
        self._commander.offboard_setpoint_received(needs_position)
        return True
