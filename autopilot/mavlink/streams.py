"""Telemetry stream scheduling per link (PX4 `mavlink_main.cpp` default rates), on vehicle time.

Pure: the scheduler is told the time and answers which streams are due. SET_MESSAGE_INTERVAL
changes one stream's interval; 0 restores the default, -1 disables it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.link import LinkMode

# Streams this vehicle can produce (message name -> MAVLink id).
STREAMABLE: dict[str, int] = {
    name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
    for name in (
        "HEARTBEAT", "SYS_STATUS", "EXTENDED_SYS_STATE", "ATTITUDE", "ATTITUDE_QUATERNION",
        "ATTITUDE_TARGET", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "HOME_POSITION",
        "HIGHRES_IMU", "SERVO_OUTPUT_RAW", "ACTUATOR_OUTPUT_STATUS", "TIMESYNC", "SYSTEM_TIME",
        "DEBUG_FLOAT_ARRAY", "NAMED_VALUE_FLOAT", "VFR_HUD", "ESTIMATOR_STATUS", "GPS_RAW_INT",
        "BATTERY_STATUS",
    )
}
NAME_BY_ID: dict[int, str] = {v: k for k, v in STREAMABLE.items()}

# Default rates [Hz] per link mode: PX4 v1.14 configure_streams_to_default() for the streams
# above (HEARTBEAT is always 1 Hz in PX4; ACTUATOR_OUTPUT_STATUS is not a PX4 default stream).
DEFAULT_RATES_HZ: dict[LinkMode, dict[str, float]] = {
    LinkMode.NORMAL: {
        "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 1.0, "ATTITUDE": 15.0,
        "ATTITUDE_TARGET": 2.0, "LOCAL_POSITION_NED": 1.0, "GLOBAL_POSITION_INT": 5.0,
        "HOME_POSITION": 0.5, "SERVO_OUTPUT_RAW": 1.0, "DEBUG_FLOAT_ARRAY": 1.0,
        "NAMED_VALUE_FLOAT": 1.0, "VFR_HUD": 4.0, "ESTIMATOR_STATUS": 1.0, "GPS_RAW_INT": 1.0,
        "BATTERY_STATUS": 0.5,
    },
    LinkMode.ONBOARD: {
        "HEARTBEAT": 1.0, "SYS_STATUS": 5.0, "EXTENDED_SYS_STATE": 5.0, "ATTITUDE": 100.0,
        "ATTITUDE_QUATERNION": 50.0, "ATTITUDE_TARGET": 10.0, "LOCAL_POSITION_NED": 30.0,
        "GLOBAL_POSITION_INT": 50.0, "HOME_POSITION": 0.5, "HIGHRES_IMU": 50.0,
        "SERVO_OUTPUT_RAW": 10.0, "ACTUATOR_OUTPUT_STATUS": 10.0, "SYSTEM_TIME": 1.0, "TIMESYNC": 10.0,
        "DEBUG_FLOAT_ARRAY": 10.0, "NAMED_VALUE_FLOAT": 10.0, "VFR_HUD": 10.0, "ESTIMATOR_STATUS": 5.0, "GPS_RAW_INT": 5.0,
        "BATTERY_STATUS": 0.5,
    },
    LinkMode.PLANT: {"HEARTBEAT": 1.0},
}

MAX_RATE_HZ = 1000.0


@dataclass
class StreamScheduler:
    mode: LinkMode
    intervals_us: dict[str, int] = field(default_factory=dict)  # 0 = off
    _next_due_us: dict[str, int] = field(default_factory=dict)
    earliest_due_us: int = 0  # no stream is due before this (a per-tick shortcut; 0: look)

    def __post_init__(self) -> None:
        for name in STREAMABLE:
            self.intervals_us[name] = self.default_interval_us(name)

    def default_interval_us(self, name: str) -> int:
        rate = DEFAULT_RATES_HZ[self.mode].get(name, 0.0)
        return int(round(1e6 / rate)) if rate > 0 else 0

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics: >0 interval, 0 default, -1 off. False if not streamable."""
        name = NAME_BY_ID.get(int(msg_id))
        if name is None:
            return False
        if interval_us == 0:
            value = self.default_interval_us(name)
        elif interval_us < 0:
            value = 0
        else:
            value = max(int(interval_us), int(1e6 / MAX_RATE_HZ))
        self.intervals_us[name] = value
        self._next_due_us.pop(name, None)
        self.earliest_due_us = 0
        return True

    def interval_us(self, msg_id: int) -> int | None:
        """Current interval (0 = off) or None when the id is not streamable (MESSAGE_INTERVAL)."""
        name = NAME_BY_ID.get(int(msg_id))
        return None if name is None else self.intervals_us[name]

    def due(self, now_us: int) -> list[str]:
        """Streams due at `now_us`; each is rescheduled on its own grid (no burst after a gap)."""
        if now_us < self.earliest_due_us:  # nothing due yet (the earliest next due time is later)
            return []
        out = []
        earliest = None
        for name, interval in self.intervals_us.items():
            if interval <= 0:
                continue
            nxt = self._next_due_us.get(name)
            if nxt is None or now_us >= nxt:
                out.append(name)
                if nxt is None or now_us - nxt >= interval:
                    nxt = now_us  # first send, or fell behind: restart the grid, never catch up
                nxt += interval
                self._next_due_us[name] = nxt
            if earliest is None or nxt < earliest:
                earliest = nxt
        self.earliest_due_us = earliest if earliest is not None else 0
        return out
