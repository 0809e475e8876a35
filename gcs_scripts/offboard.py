"""Offboard setpoints scheduled on vehicle time: a `SetpointStreamer` hooked into the message
loop sends SET_ATTITUDE_TARGET + SET_POSITION_TARGET_LOCAL_NED (altitude) each time the vehicle's
telemetry timestamps advance by one period, so the stream has the same density in vehicle time at
any lockstep speed factor (real time, 10x, or as fast as the CPU allows).

Two ways to stream (docs/mavlink.md, "Offboard trajectories"):
- hold (PX4's semantics): each message is the setpoint from now on, stamped with the vehicle time
  it was sent at;
- trajectory (`lookahead_s > 0`, the vehicle's LPV_OFB_TRAJ = 1): samples r(t_k) of a smooth
  trajectory on a fixed grid t_k = k period of vehicle time, each sent `lookahead_s` before its
  time and stamped with it in `time_boot_ms`; the vehicle interpolates them, so what it flies does
  not depend on when the datagrams arrive.
"""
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
    vehicle time. Hold mode (`lookahead_s` = 0): t = the vehicle's latest timestamp. Trajectory
    mode: t on the grid k `period_s`, sent once the vehicle's time reaches t - `lookahead_s`."""

    def __init__(self, vehicle, setpoint: Callable[[float], AttitudeAltitude], rate_hz: float = 50.0,
                 lookahead_s: float = 0.0, feedforward: bool = True):
        self.vehicle = vehicle
        self.setpoint = setpoint
        self.period_s = 1.0 / rate_hz
        self.period_ms = int(round(1000.0 / rate_hz))
        self.lookahead_s = lookahead_s
        self.feedforward = feedforward
        self.next_s: float | None = None
        self._next_k: int | None = None
        self.sent = 0
        self.last_sent_s: float | None = None
        self.max_gap_s = 0.0  # largest vehicle-time gap between two sends (a stalled client shows here)

    def on_message(self, msg) -> None:
        t = self.vehicle.vehicle_time_s
        if self.lookahead_s > 0.0:
            self._send_ahead(t)
            return
        if self.next_s is not None and t < self.next_s:
            return
        self.send(t)
        # next grid point after t (no catch-up burst if the vehicle ran ahead of us)
        self.next_s = t + self.period_s if self.next_s is None else max(self.next_s + self.period_s, t)

    def _send_ahead(self, now_s: float) -> None:
        """Every grid sample up to now + lookahead not yet sent (at most a lookahead's worth)."""
        horizon_ms = int((now_s + self.lookahead_s) * 1000.0)
        first = horizon_ms // self.period_ms - int(self.lookahead_s * 1000.0) // self.period_ms
        k = first if self._next_k is None else max(self._next_k, first)
        for _ in range(1000):
            if k * self.period_ms > horizon_ms:
                break
            self.send(now_s, sample_ms=k * self.period_ms)
            k += 1
        self._next_k = k

    def send(self, t_s: float, sample_ms: int | None = None) -> None:
        """Send the setpoint of vehicle time `t_s` (hold), or of the grid time `sample_ms` stamped
        with it (trajectory)."""
        sp = self.setpoint(t_s if sample_ms is None else sample_ms * 1e-3)
        q = quat_from_euler_zyx(sp.phi_rad, sp.theta_rad, sp.psi_rad)
        if self.feedforward:
            rates = body_rates_from_euler_rates(sp.phi_rad, sp.theta_rad, *sp.euler_rates_rad_s)
            mask = 0
        else:
            rates, mask = (0.0, 0.0, 0.0), 1 | 2 | 4
        v = self.vehicle
        boot_ms = (int(t_s * 1e3) if sample_ms is None else sample_ms) & 0xFFFFFFFF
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
