"""Offboard position and velocity targets in the local NED frame, streamed on vehicle time: what
gcs_scripts/offboard_position.py and offboard_velocity.py share (docs/mavlink.md, "Offboard").

    streamer = NedStreamer(vehicle)                  # on a VehicleConnection (gcs_scripts.common)
    streamer.position((5.0, 0.0, -3.0), yaw_rad=0.0)  # or .velocity((1.0, 0.0, 0.0))
    streamer.run(2.0)                                # 2 s of vehicle time, one target per period
    streamer.run(10.0, until=lambda s: s.distance_to((5, 0, -3)) < 0.1)

A SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED) goes out every `1 / rate_hz` of vehicle time
(the telemetry timestamps), as MAVSDK's offboard plugin resends its target, so the stream keeps its
density at any lockstep speed factor; LOCAL_POSITION_NED is recorded as it arrives.
"""
from __future__ import annotations

import math
import time
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from gcs_scripts.common import VehicleConnection, VehicleError

MASK_POSITION_YAW = 0b1001_1111_1000  # x, y, z and yaw (velocity, acceleration, yaw rate ignored)
MASK_VELOCITY_YAW = 0b1001_1100_0111  # vx, vy, vz and yaw


class NedStreamer:
    """Streams the current target (module docstring) while it receives the vehicle's messages."""

    def __init__(self, vehicle: VehicleConnection, rate_hz: float = 20.0, wall_timeout_s: float = 300.0) -> None:
        self.vehicle = vehicle
        self.period_s = 1.0 / rate_hz
        self.wall_timeout_s = wall_timeout_s
        self._target: tuple[int, tuple[float, ...]] | None = None
        self._next_s: float | None = None
        self.position_ned_m: tuple[float, float, float] | None = None
        self.velocity_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.track: list[tuple[float, float, float, float]] = []  # (vehicle time, n, e, d)

    def position(self, ned_m, yaw_rad: float = 0.0) -> None:
        n, e, d = (float(v) for v in ned_m)
        self._target = (MASK_POSITION_YAW, (n, e, d, 0.0, 0.0, 0.0, yaw_rad))
        self._next_s = None  # the new target goes out at once

    def velocity(self, ned_m_s, yaw_rad: float = 0.0) -> None:
        vn, ve, vd = (float(v) for v in ned_m_s)
        self._target = (MASK_VELOCITY_YAW, (0.0, 0.0, 0.0, vn, ve, vd, yaw_rad))
        self._next_s = None

    def distance_to(self, ned_m) -> float:
        if self.position_ned_m is None:
            return math.inf
        return math.dist(self.position_ned_m, [float(v) for v in ned_m])

    def _send(self) -> None:
        v = self.vehicle
        mask, (x, y, z, vx, vy, vz, yaw) = self._target
        v.mav.set_position_target_local_ned_send(int(v.vehicle_time_s * 1000) & 0xFFFFFFFF, v.target_system,
                                                 v.target_component, mavlink.MAV_FRAME_LOCAL_NED, mask,
                                                 x, y, z, vx, vy, vz, 0.0, 0.0, 0.0, yaw, 0.0)

    def wait_position(self, timeout_s: float = 10.0) -> tuple[float, float, float]:
        """The vehicle's position once a LOCAL_POSITION_NED has arrived."""
        self.run(timeout_s, until=lambda s: s.position_ned_m is not None, wall_only=True)
        if self.position_ned_m is None:
            raise VehicleError("no LOCAL_POSITION_NED from the vehicle")
        return self.position_ned_m

    def run(self, seconds: float, until: Callable[["NedStreamer"], bool] | None = None, wall_only: bool = False) -> bool:
        """Stream for `seconds` of vehicle time (wall time with `wall_only`), or until `until(self)`
        holds (then True). Bounded by `wall_timeout_s` of wall time."""
        v = self.vehicle
        wall_end = time.monotonic() + (seconds if wall_only else self.wall_timeout_s)
        start = None
        for _ in range(10_000_000):
            if time.monotonic() > wall_end:
                if wall_only:
                    return False
                raise VehicleError("the vehicle's time stopped advancing (no telemetry)")
            msg = v.poll(0.05)
            now = v.vehicle_time_s
            if msg is not None and msg.get_type() == "LOCAL_POSITION_NED":
                self.position_ned_m = (msg.x, msg.y, msg.z)
                self.velocity_ned_m_s = (msg.vx, msg.vy, msg.vz)
                self.track.append((now, msg.x, msg.y, msg.z))
            if self._target is not None and (self._next_s is None or now >= self._next_s):
                self._send()
                self._next_s = now + self.period_s
            if until is not None and until(self):
                return True
            if start is None:
                start = now
            if not wall_only and now - start >= seconds:
                return False
        return False
