"""The mission's progress and its items as legs (PX4's navigator `Mission`): which item is current,
which were reached, the leg the current item asks for, and the state MISSION_CURRENT reports
(docs/mavlink.md, "Missions").

Pure: the items come from the `MissionStore`, positions are converted with the local frame's
geodetic origin and home handed in (`MissionFrame`), time is not needed (the navigator times the
holds).

Items and what they fly (every item, DO_ commands included, is reported reached when done):

| item | leg |
| --- | --- |
| NAV_WAYPOINT | GOTO its point; acceptance param2 (0: NAV_ACC_RAD), hold param1 s, heading param4 deg |
| NAV_LOITER_TIME | GOTO its point, hold param1 s |
| NAV_LOITER_UNLIM | GOTO its point and hold there for ever (the mission stays on it) |
| NAV_TAKEOFF | TAKEOFF to its altitude above the point where the vehicle is |
| NAV_LAND | LAND at its point (or where the vehicle is, for lat = lon = 0); reached at touchdown |
| NAV_DELAY | HOLD where the setpoint is for param1 s |
| DO_CHANGE_SPEED | the horizontal speed of the following legs becomes param2 (-1: unchanged) |
| NAV_RETURN_TO_LAUNCH | reached at once; the vehicle switches to AUTO RTL |
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation.legs import Leg, LegKind, Ned
from autopilot.navigation.mission import Command, MissionItem, MissionStore, MissionType
from quadrotor.frames import GeodeticOrigin


class MissionState(enum.IntEnum):
    """MISSION_STATE (MISSION_CURRENT.mission_state)."""

    UNKNOWN = mavlink.MISSION_STATE_UNKNOWN
    NO_MISSION = mavlink.MISSION_STATE_NO_MISSION
    NOT_STARTED = mavlink.MISSION_STATE_NOT_STARTED
    ACTIVE = mavlink.MISSION_STATE_ACTIVE
    PAUSED = mavlink.MISSION_STATE_PAUSED
    COMPLETE = mavlink.MISSION_STATE_COMPLETE


@dataclass(frozen=True, slots=True)
class MissionFrame:
    """What converting an item's coordinates needs: the geodetic origin of the local frame, home
    (local NED), where the setpoint is now (items without coordinates fly from there), and the
    altitude limit above home (LPV_ALT_MAX)."""

    origin: GeodeticOrigin
    home_ned_m: Ned
    here_ned_m: Ned
    alt_max_m: float


class ReturnToLaunch:
    """The step of a NAV_RETURN_TO_LAUNCH item: the vehicle leaves the mission for AUTO RTL."""


RETURN_TO_LAUNCH = ReturnToLaunch()


def item_target_ned(item: MissionItem, f: MissionFrame) -> Ned:
    """The item's point in the local frame: north/east from its latitude/longitude (where the
    setpoint is when it has none), down from its altitude by frame (above home for the relative
    frames, AMSL otherwise), clipped to LPV_ALT_MAX above home."""
    if item.has_coordinates:
        n, e, _ = (float(v) for v in f.origin.to_ned(item.lat_deg, item.lon_deg, f.origin.alt_amsl_m))
    else:
        n, e = f.here_ned_m[0], f.here_ned_m[1]
    home_up = -f.home_ned_m[2]
    up = item.z + home_up if item.altitude_relative else item.z - f.origin.alt_amsl_m
    up = min(up, f.alt_max_m + home_up)
    return n, e, -up


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


class MissionRunner:
    """Progress through the mission of `store` (restarted when an upload replaces it)."""

    def __init__(self, store: MissionStore) -> None:
        self.store = store
        self.current_seq = 0
        self.reached_seq = -1
        self.finished = False
        self.started = False
        self.speed_xy_m_s: float | None = None  # DO_CHANGE_SPEED
        self._reached: list[int] = []
        store.on_change(self._on_change)

    def _on_change(self, mission_type: MissionType) -> None:
        if mission_type is MissionType.MISSION:
            items = self.store.mission()
            flagged = [it.seq for it in items if it.current]
            self.restart(flagged[0] if flagged and flagged[0] < len(items) else 0)
            self.reached_seq, self.started = -1, False

    @property
    def count(self) -> int:
        return self.store.count(MissionType.MISSION)

    def restart(self, seq: int = 0) -> None:
        self.current_seq, self.finished, self.speed_xy_m_s = seq, False, None

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: fly item `seq` next (False: no such item)."""
        if not 0 <= seq < self.count:
            return False
        self.current_seq, self.finished = seq, False
        return True

    def drain_reached(self) -> list[int]:
        """The items reached since the last call (MISSION_ITEM_REACHED), in order."""
        out, self._reached = self._reached, []
        return out

    def state(self, in_mission_mode: bool) -> MissionState:
        if self.count == 0:
            return MissionState.NO_MISSION
        if self.finished:
            return MissionState.COMPLETE
        if in_mission_mode:
            return MissionState.ACTIVE
        return MissionState.PAUSED if self.started else MissionState.NOT_STARTED

    def item_reached(self) -> None:
        """The current item's point is reached but the item goes on (NAV_LOITER_UNLIM)."""
        self.reached_seq = self.current_seq
        self._reached.append(self.current_seq)

    def item_done(self) -> None:
        """The current item is done: report it reached and move on (the end finishes the mission)."""
        seq = self.current_seq
        self.reached_seq = seq
        self._reached.append(seq)
        if seq + 1 >= self.count:
            self.finished = True
        else:
            self.current_seq = seq + 1

    def step(self, frame: MissionFrame) -> Leg | ReturnToLaunch | None:
        """The leg of the current item, running instantaneous items (DO_CHANGE_SPEED) on the way;
        RETURN_TO_LAUNCH for a return item; None when the mission is finished (or empty)."""
        self.started = True
        items = self.store.mission()
        for _ in range(len(items) + 1):
            if self.finished or self.current_seq >= len(items):
                self.finished = self.finished or bool(items)
                return None
            item = items[self.current_seq]
            cmd = item.command
            if cmd == Command.DO_CHANGE_SPEED:
                if math.isfinite(item.param2) and item.param2 > 0:
                    self.speed_xy_m_s = float(item.param2)
                self.item_done()
                continue
            if cmd == Command.NAV_RETURN_TO_LAUNCH:
                self.item_done()
                self.finished = True
                return RETURN_TO_LAUNCH
            return self._leg(item, frame)
        return None

    def _leg(self, item: MissionItem, f: MissionFrame) -> Leg:
        seq, cmd = item.seq, item.command
        psi = None if not math.isfinite(item.param4) else math.radians(item.param4)
        speed = self.speed_xy_m_s
        if cmd == Command.NAV_DELAY:
            return Leg(LegKind.HOLD, f.here_ned_m, hold_s=float(item.param1), mission_seq=seq)
        target = item_target_ned(item, f)
        if cmd == Command.NAV_TAKEOFF:
            return Leg(LegKind.TAKEOFF, (f.here_ned_m[0], f.here_ned_m[1], target[2]), psi_rad=psi, mission_seq=seq)
        if cmd == Command.NAV_LAND:
            return Leg(LegKind.LAND, target, speed_xy_m_s=speed, psi_rad=psi, mission_seq=seq)
        hold = _finite_or_none(item.param1) or 0.0
        if cmd == Command.NAV_LOITER_UNLIM:
            return Leg(LegKind.GOTO, target, hold_s=None, speed_xy_m_s=speed, psi_rad=psi, mission_seq=seq)
        accept = item.param2 if cmd == Command.NAV_WAYPOINT and math.isfinite(item.param2) and item.param2 > 0 else None
        if cmd == Command.NAV_LOITER_TIME:
            psi = None  # param4 is the loiter exit flag there
        return Leg(LegKind.GOTO, target, hold_s=hold, speed_xy_m_s=speed, accept_xy_m=accept, psi_rad=psi,
                   mission_seq=seq)
