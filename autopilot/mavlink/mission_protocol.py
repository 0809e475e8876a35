"""The MAVLink mission protocol as PX4 serves it (`mavlink_mission.cpp`; docs/mavlink.md,
"Missions") for the three plan types (mission, fence, rally):

    upload    MISSION_COUNT(n) -> MISSION_REQUEST_INT(0) -> MISSION_ITEM_INT(0) -> ... -> MISSION_ACK
    download  MISSION_REQUEST_LIST -> MISSION_COUNT(n) ; MISSION_REQUEST_INT(i) -> MISSION_ITEM_INT(i) ...
    MISSION_CLEAR_ALL -> MISSION_ACK;  MISSION_SET_CURRENT -> MISSION_CURRENT
    progress  MISSION_CURRENT (on change and at 1 Hz), MISSION_ITEM_REACHED (per item reached)

The float forms (MISSION_REQUEST, MISSION_ITEM) are answered and accepted the same way. Every
uploaded item is checked (`autopilot.navigation.mission.check_item`): the first one refused ends
the upload with its MISSION_ACK result and a STATUSTEXT naming item and reason, and the plan on the
vehicle is left as it was. An upload replaces its plan only when complete. One upload at a time
(another partner gets MAV_MISSION_ERROR); a lost request is repeated every `RETRY_US` and an upload
silent for `TIMEOUT_US` is dropped (wall clock: the partner's pace, not the simulation's).
Downloads read the stored plan and need no state: any in-range request is answered. Items are
returned in the frame they were uploaded in.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Mapping

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.faults import FaultCounter, InputFault
from autopilot.navigation.mission import GLOBAL_FRAMES, MAX_ITEMS, MissionItem, MissionStore, MissionType, check_item
from px4.modes import FlightMode
from px4.wire import Severity

if TYPE_CHECKING:
    from autopilot.commander.commander import Commander
    from autopilot.mavlink.link import Link

RETRY_US = 250_000  # PX4's MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT
TIMEOUT_US = 5_000_000  # PX4's MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT
CURRENT_INTERVAL_US = 1_000_000  # MISSION_CURRENT while nothing changes (vehicle time)
REACHED_REPEATS = 3  # the last MISSION_ITEM_REACHED goes out again with the next periodic MISSION_CURRENT
UINT16_MAX = 65535


@dataclass
class _Upload:
    link: "Link"
    partner: tuple[int, int]
    mission_type: MissionType
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_sent_us: int = 0
    last_recv_us: int = 0


def item_from_message(msg) -> MissionItem:
    """MISSION_ITEM_INT or MISSION_ITEM as a `MissionItem` (float latitude/longitude to 1e-7 deg)."""
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM":
        if msg.frame in GLOBAL_FRAMES:
            ok = math.isfinite(x) and math.isfinite(y) and abs(x) <= 90 and abs(y) <= 180
            x, y = (int(round(x * 1e7)), int(round(y * 1e7))) if ok else (2_000_000_000, 2_000_000_000)
        else:
            x = int(round(x)) if math.isfinite(x) and abs(x) < 2**31 else 0
            y = int(round(y)) if math.isfinite(y) and abs(y) < 2**31 else 0
    return MissionItem(int(msg.seq), int(msg.frame), int(msg.command), int(msg.current), int(msg.autocontinue),
                       float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4), int(x), int(y),
                       float(msg.z), int(getattr(msg, "mission_type", 0)))


def item_message(item: MissionItem, target: tuple[int, int], current: bool, as_int: bool):
    """The stored item as MISSION_ITEM_INT (`as_int`) or MISSION_ITEM, in its uploaded frame."""
    common = (target[0], target[1], item.seq, item.frame, item.command, int(current), item.autocontinue,
              item.param1, item.param2, item.param3, item.param4)
    if as_int:
        return mavlink.MAVLink_mission_item_int_message(*common, item.x, item.y, item.z, item.mission_type)
    x, y = (item.lat_deg, item.lon_deg) if item.frame in GLOBAL_FRAMES else (float(item.x), float(item.y))
    return mavlink.MAVLink_mission_item_message(*common, x, y, item.z, item.mission_type)


class MissionService:
    """The protocol's state and answers (module docstring): `handle(link, msg)` for the MISSION_*
    messages, `service(now_us)` every service tick (retries, timeouts, progress messages).

    Parameters
    ----------
    store : the plans;  commander : the mission's progress and MISSION_SET_CURRENT
    params : LPV_ALT_MAX (the item check);  faults : bad-input counter
    statustext : STATUSTEXT to every ground station;  broadcast : a message to every ground station
    wall_us : the wall clock [µs] (retries and timeouts)
    """

    def __init__(self, store: MissionStore, commander: "Commander", params: Mapping[str, float], faults: FaultCounter,
                 statustext: Callable[[Severity, str], None], broadcast: Callable[[object], None],
                 wall_us: Callable[[], int]) -> None:
        self.store = store
        self._commander = commander
        self._params = params
        self._faults = faults
        self._statustext = statustext
        self._broadcast = broadcast
        self._wall_us = wall_us
        self._upload: _Upload | None = None
        self._done: tuple[tuple[int, int], MissionType, int] | None = None  # the last completed upload
        self._current_sent: tuple[int, int, int, int] | None = None
        self._key_inputs: tuple | None = None  # what `current_key` read when it gave `_key`
        self._key: tuple[int, int, int, int] | None = None
        self._next_current_us = 0
        self._reached_repeats = 0
        self._last_reached: int | None = None
        self._handlers = {"MISSION_COUNT": self._on_count, "MISSION_ITEM_INT": self._on_item,
                          "MISSION_ITEM": self._on_item, "MISSION_REQUEST_LIST": self._on_request_list,
                          "MISSION_REQUEST_INT": self._on_request, "MISSION_REQUEST": self._on_request,
                          "MISSION_ACK": lambda link, msg: None, "MISSION_CLEAR_ALL": self._on_clear_all,
                          "MISSION_SET_CURRENT": self._on_set_current}

    @property
    def uploading(self) -> bool:
        return self._upload is not None

    def handle(self, link: "Link", msg) -> None:
        self._handlers[msg.get_type()](link, msg)

    # ---- upload --------------------------------------------------------------------------------
    def _ack(self, link: "Link", partner: tuple[int, int], result: int, mission_type: int) -> None:
        link.send(mavlink.MAVLink_mission_ack_message(partner[0], partner[1], result, int(mission_type)))

    def _request(self, up: _Upload) -> None:
        seq = len(up.items)
        up.link.send(mavlink.MAVLink_mission_request_int_message(up.partner[0], up.partner[1], seq, int(up.mission_type)))
        up.last_sent_us = self._wall_us()

    def _on_count(self, link: "Link", msg) -> None:
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        raw_type = int(getattr(msg, "mission_type", 0))
        up = self._upload
        if up is not None:
            if up.partner == partner and up.mission_type == raw_type and not up.items:
                self._request(up)  # our first request was lost
            else:
                self._ack(link, partner, mavlink.MAV_MISSION_ERROR, raw_type)
            return
        if raw_type not in MAX_ITEMS:
            self._ack(link, partner, mavlink.MAV_MISSION_UNSUPPORTED, raw_type)
            return
        mission_type = MissionType(raw_type)
        if msg.count > MAX_ITEMS[mission_type]:
            self._statustext(Severity.ERROR, f"Mission refused: {msg.count} items, at most {MAX_ITEMS[mission_type]}")
            self._ack(link, partner, mavlink.MAV_MISSION_NO_SPACE, raw_type)
            return
        if msg.count == 0:
            self.store.clear(mission_type)
            self._ack(link, partner, mavlink.MAV_MISSION_ACCEPTED, raw_type)
            return
        now = self._wall_us()
        self._upload = _Upload(link, partner, mission_type, int(msg.count), last_recv_us=now)
        self._done = None
        self._request(self._upload)

    def _on_item(self, link: "Link", msg) -> None:
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        up = self._upload
        if up is None or up.partner != partner:
            done = self._done
            if done is not None and done[0] == partner and msg.seq == done[2] - 1:
                self._ack(link, partner, mavlink.MAV_MISSION_ACCEPTED, done[1])  # our ACK was lost
            else:
                self._ack(link, partner, mavlink.MAV_MISSION_ERROR, getattr(msg, "mission_type", 0))
            return
        if msg.seq != len(up.items):
            return  # a repeat of an item we have (or one ahead of our request): ignored, as PX4 does
        up.last_recv_us = self._wall_us()
        item = item_from_message(msg)
        refusal = check_item(item, up.mission_type, float(self._params["LPV_ALT_MAX"]))
        if refusal is not None:
            self._upload = None
            self._faults.record(InputFault.BAD_MISSION_ITEM, refusal.reason[:43])
            self._statustext(Severity.ERROR, f"Mission refused: {refusal.reason}"[:50])
            self._ack(link, partner, refusal.result, up.mission_type)
            return
        up.items.append(item)
        if len(up.items) < up.count:
            self._request(up)
            return
        self._upload = None
        self._done = (partner, up.mission_type, up.count)
        self.store.replace(up.mission_type, up.items)
        self._ack(link, partner, mavlink.MAV_MISSION_ACCEPTED, up.mission_type)
        if up.mission_type is MissionType.MISSION:
            self._statustext(Severity.INFO, f"Mission accepted: {up.count} items")

    # ---- download, clear, current ----------------------------------------------------------------
    def _on_request_list(self, link: "Link", msg) -> None:
        raw_type = int(getattr(msg, "mission_type", 0))
        count = self.store.count(MissionType(raw_type)) if raw_type in MAX_ITEMS else 0
        link.send(mavlink.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), count, raw_type))

    def _on_request(self, link: "Link", msg) -> None:
        raw_type = int(getattr(msg, "mission_type", 0))
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        items = self.store.items(MissionType(raw_type)) if raw_type in MAX_ITEMS else ()
        if not 0 <= msg.seq < len(items):
            self._ack(link, partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, raw_type)
            return
        current = raw_type == MissionType.MISSION and msg.seq == self._commander.navigator.mission.current_seq
        link.send(item_message(items[msg.seq], partner, current, msg.get_type() == "MISSION_REQUEST_INT"))

    def _on_clear_all(self, link: "Link", msg) -> None:
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        raw_type = int(getattr(msg, "mission_type", 0))
        if self._upload is not None and self._upload.partner != partner:
            self._ack(link, partner, mavlink.MAV_MISSION_ERROR, raw_type)
            return
        if raw_type not in MAX_ITEMS and raw_type != MissionType.ALL:
            self._ack(link, partner, mavlink.MAV_MISSION_UNSUPPORTED, raw_type)
            return
        self._upload = None
        self.store.clear(MissionType(raw_type))
        self._ack(link, partner, mavlink.MAV_MISSION_ACCEPTED, raw_type)

    def _on_set_current(self, link: "Link", msg) -> None:
        if self._commander.navigator.set_mission_current(int(msg.seq)):
            self._current_sent = None  # MISSION_CURRENT goes out at the next tick
        else:
            self._statustext(Severity.ERROR, f"Mission: no item {msg.seq}")

    # ---- every service tick ----------------------------------------------------------------------
    def current_key(self) -> tuple[int, int, int, int]:
        """MISSION_CURRENT's fields (seq, total, mission_state, mission_mode), without building it."""
        runner = self._commander.navigator.mission
        in_mission = self._commander.mode is FlightMode.AUTO_MISSION
        return (runner.current_seq, runner.count if runner.count else UINT16_MAX, int(runner.state(in_mission)),
                1 if in_mission else 2)

    def service(self, now_us: int) -> None:
        """Progress messages (vehicle time `now_us`), request retries and the upload timeout."""
        commander = self._commander
        runner = commander.navigator.mission
        for seq in runner.drain_reached():
            self._broadcast(mavlink.MAVLink_mission_item_reached_message(seq))
            self._last_reached, self._reached_repeats = seq, REACHED_REPEATS
        # everything `current_key` reads (the runner's seq, plan, finished and started flags, the
        # mode), read cheaply: while these are the same, so is the key, and it is not recomputed
        inputs = (runner, runner.current_seq, runner.store.mission(), runner.finished, runner.started, commander.mode)
        if inputs != self._key_inputs:
            self._key_inputs, self._key = inputs, self.current_key()
        key = self._key
        if key != self._current_sent or now_us >= self._next_current_us:
            self._broadcast(mavlink.MAVLink_mission_current_message(*key))
            if key == self._current_sent and self._reached_repeats > 0 and self._last_reached is not None:
                self._broadcast(mavlink.MAVLink_mission_item_reached_message(self._last_reached))
                self._reached_repeats -= 1
            self._current_sent, self._next_current_us = key, now_us + CURRENT_INTERVAL_US
        up = self._upload
        if up is None:
            return
        wall = self._wall_us()
        if wall - up.last_recv_us > TIMEOUT_US:
            self._upload = None
            self._statustext(Severity.ERROR, "Mission upload timed out")
        elif wall - up.last_sent_us > RETRY_US:
            self._request(up)
