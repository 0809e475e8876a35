"""The bytes of one log file, in the order PX4's logger writes them (pure: no clock, no I/O).

    header, 'B' flag bits, 'I' info, 'F' formats (every registered topic), 'P' parameters,
    'A' subscriptions (the topics the profile logs), then the data section:
    'D' samples, 'P' changed parameters, 'L' strings, 'O' dropouts, 'S' syncs.

Samples that cannot be logged as given (wrong count, a value that does not fit its type, a
timestamp older than the topic's previous one) are counted and dropped, never raised: the ULog
spec wants timestamps increasing per subscription.
"""
from __future__ import annotations

import enum
import platform
from dataclasses import dataclass, field
from typing import Any, Sequence

from autopilot.ulog import format as ulog
from autopilot.ulog.format import UlogEncodeError
from autopilot.ulog.registry import TOPICS
from autopilot.ulog.topic import Topic


@dataclass(frozen=True)
class LogIdentity:
    """The 'I' info keys PX4 writes (docs/logs.md). sys_name "PX4" makes Flight Review and
    PlotJuggler treat the file as a PX4 log; ver_hw names this vehicle."""

    sys_name: str = "PX4"
    ver_hw: str = "LPV_QUAD_SITL"
    ver_sw: str = "lpv-quad"
    ver_sw_release: int = 0x00010000  # 0.1.0, type 0 = development (0xAABBCCTT)
    sys_os_name: str = field(default_factory=platform.system)
    sys_toolchain: str = "CPython"
    sys_toolchain_ver: str = field(default_factory=platform.python_version)
    sys_uuid: str = "LPVQUAD00000001"
    mav_type: int = 2  # parameter MAV_TYPE: 2 = quadrotor (Flight Review's vehicle type)


@dataclass(frozen=True)
class SessionStart:
    """What a log file starts with.

    time_us : vehicle time at the start [µs] (file header timestamp; data use the same clock)
    utc_us : UTC at the start [µs since 1970], None when unknown (no boot_time_utc_us then)
    params : (name, value) at the start; an int is logged as int32_t, a float as float
    profile : SDLOG_PROFILE bits
    reason : why the log started ("armed", "boot"), logged as the first string
    box : (lower, upper[, parameterisation]) of the LPV design box, for lpv_schedule's vertex
        weights (None: unknown; `autopilot.ulog.registry._schedule_vertices`)
    """

    time_us: int
    utc_us: int | None = None
    params: tuple[tuple[str, int | float], ...] = ()
    profile: int = 1
    reason: str = ""
    box: tuple | None = None


class Rejection(enum.Enum):
    NOT_SUBSCRIBED = "topic not in the profile"
    BAD_VALUES = "values do not fit the topic"
    TIME_BACKWARDS = "timestamp older than the topic's last"


class SessionEncoder:
    """Encodes one file. `begin()` once, then any of the data-section methods."""

    def __init__(self, start: SessionStart, identity: LogIdentity = LogIdentity(),
                 topics: Sequence[Topic] = TOPICS) -> None:
        self.start = start
        self.identity = identity
        self.topics = tuple(topics)
        self.msg_ids: dict[int, int] = {}
        for index, topic in enumerate(self.topics):
            if topic.interval_ms(start.profile) is not None:
                self.msg_ids[index] = len(self.msg_ids)
        self.last_us = [-1] * len(self.topics)  # per topic, the latest timestamp logged
        self.samples = 0  # 'D' messages encoded (`sample`, and the logger's fast step path)
        self.rejected: dict[Rejection, int] = {r: 0 for r in Rejection}
        self.last_error = ""

    # ---- definitions section -------------------------------------------------------------
    def begin(self) -> bytes:
        s, ident = self.start, self.identity
        out = [ulog.file_header(s.time_us), ulog.flag_bits(),
               ulog.info("sys_name", ident.sys_name), ulog.info("ver_hw", ident.ver_hw),
               ulog.info("ver_sw", ident.ver_sw), ulog.info("ver_sw_release", ident.ver_sw_release, "uint32_t"),
               ulog.info("sys_os_name", ident.sys_os_name), ulog.info("sys_toolchain", ident.sys_toolchain),
               ulog.info("sys_toolchain_ver", ident.sys_toolchain_ver), ulog.info("sys_uuid", ident.sys_uuid),
               ulog.info("time_ref_utc", 0, "int32_t")]  # UTC offset of local time [s]: names are UTC
        if s.utc_us is not None:
            out.append(ulog.info("boot_time_utc_us", max(0, int(s.utc_us) - int(s.time_us)), "uint64_t"))
        for topic in self.topics:
            out.append(ulog.format_message(topic.name, topic.format_fields()))
        params = dict(s.params)
        params.setdefault("MAV_TYPE", ident.mav_type)
        for name, value in params.items():
            msg = self.parameter(name, value)  # a name or value ULog cannot hold is left out
            if msg is not None:
                out.append(msg)
        for index, msg_id in self.msg_ids.items():
            out.append(ulog.add_logged(msg_id, self.topics[index].name))
        if s.reason:
            out.append(ulog.logging(6, s.time_us, f"[logger] started: {s.reason}"))
        return b"".join(out)

    # ---- data section ---------------------------------------------------------------------
    def sample(self, topic_index: int, time_us: int, values: Sequence[Any]) -> bytes | None:
        """A 'D' message, or None (counted in `rejected`)."""
        msg_id = self.msg_ids.get(topic_index)
        if msg_id is None:
            self.rejected[Rejection.NOT_SUBSCRIBED] += 1
            return None
        if time_us < self.last_us[topic_index]:
            self.rejected[Rejection.TIME_BACKWARDS] += 1
            return None
        try:
            payload = self.topics[topic_index].pack(time_us, values, self.start.box)
        except (UlogEncodeError, TypeError, ValueError, IndexError) as exc:
            self.rejected[Rejection.BAD_VALUES] += 1
            self.last_error = str(exc)[:80]
            return None
        self.last_us[topic_index] = time_us
        self.samples += 1
        return ulog.data(msg_id, payload)

    def parameter(self, name: str, value: int | float) -> bytes | None:
        try:
            return ulog.parameter(name, value)
        except UlogEncodeError as exc:
            self.last_error = str(exc)[:80]
            return None

    def string(self, severity: int, time_us: int, text: str) -> bytes:
        return ulog.logging(severity, time_us, text)

    def dropout(self, duration_ms: float) -> bytes:
        return ulog.dropout(duration_ms)

    def sync(self) -> bytes:
        return ulog.sync()
