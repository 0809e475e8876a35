"""Offboard setpoints scheduled on vehicle time: a `SetpointStreamer` hooked into the message
loop sends SET_ATTITUDE_TARGET + SET_POSITION_TARGET_LOCAL_NED (altitude) each time the vehicle's
telemetry timestamps advance by one period, so the stream has the same density in vehicle time at
any lockstep speed factor (real time, 10x, or as fast as the CPU allows)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from quadrotor.frames import body_rates_from_euler_rates, quat_from_euler_zyx

POSITION_Z_ONLY = 1531  # SET_POSITION_TARGET_LOCAL_NED: z only (docs/mavlink.md)
POSITION_Z_VZ = 1499  # z with vz as its feed-forward rate


@dataclass(frozen=True)
class AttitudeAltitude:
    """One offboard setpoint: ZYX Euler angles [rad], their rates [rad/s] (feed-forward), altitude
    above home [m]."""

    phi_rad: float
    theta_rad: float
    psi_rad: float
    altitude_m: float
    euler_rates_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    climb_rate_m_s: float = 0.0  # the altitude's rate (feed-forward), up


class SetpointStreamer:
    """Call `on_message(msg)` with every received message; sends `setpoint(t)` every `period_s` of
    vehicle time (t = the vehicle's timestamp + `lead_s`, compensating the round trip)."""

    def __init__(self, vehicle, setpoint: Callable[[float], AttitudeAltitude], rate_hz: float = 50.0,
                 lead_s: float = 0.0, feedforward: bool = True):
        self.vehicle = vehicle
        self.setpoint = setpoint
        self.period_s = 1.0 / rate_hz
        self.lead_s = lead_s
        self.feedforward = feedforward
        self.next_s: float | None = None
        self.sent = 0
        self.last_sent_s: float | None = None
        self.max_gap_s = 0.0  # largest vehicle-time gap between two sends (a stalled client shows here)

    def on_message(self, msg) -> None:
        t = self.vehicle.vehicle_time_s
        if self.next_s is not None and t < self.next_s:
            return
        self.send(t)
        # next grid point after t (no catch-up burst if the vehicle ran ahead of us)
        self.next_s = t + self.period_s if self.next_s is None else max(self.next_s + self.period_s, t)

    def send(self, t_s: float) -> None:
        sp = self.setpoint(t_s + self.lead_s)
        q = quat_from_euler_zyx(sp.phi_rad, sp.theta_rad, sp.psi_rad)
        if self.feedforward:
            rates = body_rates_from_euler_rates(sp.phi_rad, sp.theta_rad, *sp.euler_rates_rad_s)
            mask = 0
        else:
            rates, mask = (0.0, 0.0, 0.0), 1 | 2 | 4
        v = self.vehicle
        boot_ms = int(t_s * 1e3) & 0xFFFFFFFF
        v.mav.set_attitude_target_send(boot_ms, v.target_system, v.target_component, mask,
                                       [float(x) for x in q], float(rates[0]), float(rates[1]), float(rates[2]), 0.5)
        pos_mask = POSITION_Z_VZ if self.feedforward else POSITION_Z_ONLY
        v.mav.set_position_target_local_ned_send(boot_ms, v.target_system, v.target_component,
                                                 mavlink.MAV_FRAME_LOCAL_NED, pos_mask,
                                                 0, 0, -sp.altitude_m, 0, 0, -sp.climb_rate_m_s, 0, 0, 0, 0, 0)
        self.sent += 1
        if self.last_sent_s is not None:
            self.max_gap_s = max(self.max_gap_s, t_s - self.last_sent_s)
        self.last_sent_s = t_s
