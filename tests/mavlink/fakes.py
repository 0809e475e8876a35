"""Fakes of the two protocols a MAVLink handler may use (`GcsOutput`, `OffboardInput`), a link that
records what is sent on it, and helpers to build the messages a ground station sends (encoded and
decoded by pymavlink, so source ids and types are real)."""
from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.commander import Commander
from autopilot.mavlink.context import HandlerContext
from autopilot.mavlink.faults import FaultCounter
from autopilot.failure_injection import FailureRelay
from autopilot.flight_log import NoLogs
from autopilot.mavlink.link import LinkMode
from autopilot.mavlink.log_transfer import LogService
from autopilot.mavlink.signing import SigningControl
from autopilot.mavlink.signing_store import SigningStore
from autopilot.mavlink.mission_protocol import MissionService
from autopilot.navigation.mission import MissionStore
from autopilot.mavlink.streams import StreamScheduler
from autopilot.params.store import ParamStore
from quadrotor.frames import GeodeticOrigin

HOME = GeodeticOrigin(47.397742, 8.545594, 488.0)


@dataclass(eq=False)
class FakeLink:
    name: str = "gcs"
    mode: LinkMode = LinkMode.NORMAL
    sent: list = field(default_factory=list)

    def send(self, msg) -> None:
        self.sent.append(msg)

    def types(self) -> list[str]:
        return [m.get_type() for m in self.sent]


class FakeGcs:
    """Records everything a handler asks of the ground-station side."""

    def __init__(self, links: list[FakeLink], available: dict[int, list] | None = None) -> None:
        self.links = links
        self.statustexts: list[tuple[int, str]] = []
        self.queued_param_lists: list[FakeLink] = []
        self.after_ack: list[tuple[FakeLink, object]] = []
        self.available = available or {}
        self._streams = {id(link): StreamScheduler(link.mode) for link in links}

    def statustext(self, severity, text: str) -> None:
        self.statustexts.append((int(severity), text))

    def broadcast(self, msg) -> None:
        for link in self.links:
            link.send(msg)

    def streams_for(self, link) -> StreamScheduler:
        return self._streams[id(link)]

    def queue_param_list(self, link) -> None:
        self.queued_param_lists.append(link)

    def send_after_ack(self, link, msg) -> None:
        self.after_ack.append((link, msg))

    def flush_after_ack(self) -> None:
        for link, msg in self.after_ack:
            link.send(msg)
        self.after_ack.clear()

    def requested_messages(self, msg_id: int) -> list | None:
        return self.available.get(msg_id)


class FakeOffboard:
    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def attitude_target(self, q, body_rates, thrust, type_mask, time_boot_ms=0) -> None:
        self.calls.append(("attitude", tuple(q), tuple(body_rates), thrust, type_mask, time_boot_ms))

    def position_target(self, frame, type_mask, z_ned_m, vz_ned_m_s, yaw_rad, time_boot_ms=0) -> None:
        self.calls.append(("position", frame, type_mask, z_ned_m, vz_ned_m_s, yaw_rad, time_boot_ms))

    def position_target_full(self, message) -> None:
        self.calls.append(("position_full", message))


class Clock:
    def __init__(self) -> None:
        self.t_us = 0

    def __call__(self) -> int:
        return self.t_us


class Env:
    """A HandlerContext from real pure cores (commander, parameter store, fault counter, mission
    store and protocol on a wall clock of its own) and fakes."""

    def __init__(self, links: int = 2, available: dict[int, list] | None = None,
                 signing: SigningControl | None = None) -> None:
        self.clock = Clock()
        self.wall = Clock()
        self.params = ParamStore(None)
        self.store = MissionStore()
        self.commander = Commander(self.clock, self.params, missions=self.store)
        self.faults = FaultCounter()
        self.links = [FakeLink("gcs", LinkMode.NORMAL), FakeLink("offboard", LinkMode.ONBOARD)][:links]
        self.gcs = FakeGcs(self.links, available)
        self.offboard = FakeOffboard()
        self.logs = LogService(NoLogs())
        self.plant_sent: list = []  # what the failure relay sent to the (absent) plant
        self.failures = FailureRelay(self.plant_sent.append, self.gcs.statustext)
        self.signing = signing if signing is not None else SigningControl(SigningStore(None))
        self.missions = MissionService(self.store, self.commander, self.params, self.faults, self.gcs.statustext,
                                       self.gcs.broadcast, self.wall)
        self.ctx = HandlerContext(1, 1, self.clock, self.commander, self.params, self.faults, self.gcs,
                                  self.offboard, lambda: HOME, self.logs, self.signing, self.failures, self.missions)


_PARSER = mavlink.MAVLink(None, 0, 0)


def wire(msg, src_system: int = 255, src_component: int = 190):
    """`msg` as the vehicle receives it: packed by a ground station, parsed back by pymavlink."""
    enc = mavlink.MAVLink(None, src_system, src_component)
    out = _PARSER.parse_buffer(msg.pack(enc))
    assert out and len(out) == 1, out
    return out[0]


def command_long(command: int, *params: float, target=(1, 1), **kw):
    p = list(params) + [0.0] * (7 - len(params))
    return wire(mavlink.MAVLink_command_long_message(target[0], target[1], command, 0, *p), **kw)


def acks(link: FakeLink) -> list:
    return [m for m in link.sent if m.get_type() == "COMMAND_ACK"]
