"""Mission items and the vehicle's three plans (mission, geofence, rally points): the typed item,
the checks an item must pass at upload (what this vehicle flies, and nothing else), and the store
the mission protocol writes and the navigator and the geofence read (docs/mavlink.md, "Missions").

Pure values and a small in-memory store (no persistence: a restarted vehicle has empty plans).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Callable, Iterable

from pymavlink.dialects.v20 import common as mavlink


class MissionType(enum.IntEnum):
    """MAV_MISSION_TYPE."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


class Frame(enum.IntEnum):
    """The MAV_FRAMEs a plan item may use here."""

    GLOBAL = 0  # altitude AMSL
    MISSION = 2  # no coordinates (DO_ commands, delays, return)
    GLOBAL_RELATIVE_ALT = 3  # altitude above home
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6


GLOBAL_FRAMES = frozenset({Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT_INT})
RELATIVE_FRAMES = frozenset({Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT})


class Command(enum.IntEnum):
    """The MAV_CMDs this vehicle accepts in its plans."""

    NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
    NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM
    NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
    NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    NAV_LAND = mavlink.MAV_CMD_NAV_LAND
    NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
    NAV_DELAY = mavlink.MAV_CMD_NAV_DELAY
    DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
    FENCE_RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT
    FENCE_POLYGON_VERTEX_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    FENCE_POLYGON_VERTEX_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    FENCE_CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
    FENCE_CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    RALLY_POINT = mavlink.MAV_CMD_NAV_RALLY_POINT


# Commands with a position (need a global frame and coordinates) and those without (any frame).
POSITION_COMMANDS = frozenset({Command.NAV_WAYPOINT, Command.NAV_LOITER_UNLIM, Command.NAV_LOITER_TIME,
                               Command.NAV_LAND, Command.NAV_TAKEOFF})
ALLOWED: dict[MissionType, frozenset[Command]] = {
    MissionType.MISSION: POSITION_COMMANDS | {Command.NAV_RETURN_TO_LAUNCH, Command.NAV_DELAY, Command.DO_CHANGE_SPEED},
    MissionType.FENCE: frozenset({Command.FENCE_RETURN_POINT, Command.FENCE_POLYGON_VERTEX_INCLUSION,
                                  Command.FENCE_POLYGON_VERTEX_EXCLUSION, Command.FENCE_CIRCLE_INCLUSION,
                                  Command.FENCE_CIRCLE_EXCLUSION}),
    MissionType.RALLY: frozenset({Command.RALLY_POINT}),
}
MAX_ITEMS = {MissionType.MISSION: 500, MissionType.FENCE: 64, MissionType.RALLY: 16}


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One plan item as MAVLink carries it (MISSION_ITEM_INT fields). `x`, `y` are latitude and
    longitude in 1e-7 degrees for global frames, raw integers otherwise; `z` is the altitude [m]
    (AMSL or above home, by frame) or the raw seventh parameter."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MissionType.MISSION

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    @property
    def altitude_relative(self) -> bool:
        return self.frame in RELATIVE_FRAMES

    @property
    def has_coordinates(self) -> bool:
        """Latitude and longitude given (0, 0 means "here" for takeoff and land, as MAVSDK sends)."""
        return self.is_global and not (self.x == 0 and self.y == 0)


@dataclass(frozen=True, slots=True)
class ItemRefusal:
    """Why an item was refused: the MAV_MISSION_RESULT of the MISSION_ACK and the operator's text."""

    result: int
    reason: str


def check_item(item: MissionItem, mission_type: MissionType, alt_max_m: float) -> ItemRefusal | None:
    """None when `item` may be part of a `mission_type` plan on this vehicle, else why not."""
    def refuse(result: int, why: str) -> ItemRefusal:
        return ItemRefusal(result, f"item {item.seq}: {why}")

    if item.mission_type != mission_type:
        return refuse(mavlink.MAV_MISSION_ERROR, f"mission type {item.mission_type} in a {mission_type.name} upload")
    try:
        command = Command(item.command)
    except ValueError:
        return refuse(mavlink.MAV_MISSION_UNSUPPORTED, f"command {item.command} not supported")
    if command not in ALLOWED[mission_type]:
        return refuse(mavlink.MAV_MISSION_UNSUPPORTED, f"{command.name} not allowed in {mission_type.name}")
    needs_position = command in POSITION_COMMANDS or mission_type is not MissionType.MISSION
    if item.frame not in GLOBAL_FRAMES and (needs_position or item.frame != Frame.MISSION):
        return refuse(mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame} not supported")
    params = (item.param1, item.param2, item.param3, item.param4)
    if needs_position:
        if not (-90.0 <= item.lat_deg <= 90.0):
            return refuse(mavlink.MAV_MISSION_INVALID_PARAM5_X, "latitude out of range")
        if not (-180.0 <= item.lon_deg <= 180.0):
            return refuse(mavlink.MAV_MISSION_INVALID_PARAM6_Y, "longitude out of range")
        if mission_type is MissionType.MISSION and not math.isfinite(item.z):
            return refuse(mavlink.MAV_MISSION_INVALID_PARAM7, "altitude not finite")
        if mission_type is MissionType.MISSION and item.altitude_relative and item.z > alt_max_m:
            return refuse(mavlink.MAV_MISSION_INVALID_PARAM7, f"altitude above LPV_ALT_MAX {alt_max_m:g} m")
    return _check_params(command, params, refuse)


def _nonneg_or_nan(v: float) -> bool:
    return math.isnan(v) or v >= 0.0


def _check_params(command: Command, p: tuple[float, float, float, float], refuse) -> ItemRefusal | None:
    if command in (Command.NAV_WAYPOINT, Command.NAV_LOITER_TIME) and not _nonneg_or_nan(p[0]):
        return refuse(mavlink.MAV_MISSION_INVALID_PARAM1, "negative hold time")
    if command is Command.NAV_WAYPOINT and not _nonneg_or_nan(p[1]):
        return refuse(mavlink.MAV_MISSION_INVALID_PARAM2, "negative acceptance radius")
    if command is Command.NAV_DELAY and not (math.isfinite(p[0]) and p[0] >= 0.0):
        return refuse(mavlink.MAV_MISSION_INVALID_PARAM1, "NAV_DELAY needs a delay in seconds (no time of day)")
    if command is Command.DO_CHANGE_SPEED and not (math.isnan(p[1]) or p[1] > 0.0 or p[1] == -1.0):
        return refuse(mavlink.MAV_MISSION_INVALID_PARAM2, "speed must be > 0 (or -1: unchanged)")
    if command in (Command.FENCE_POLYGON_VERTEX_INCLUSION, Command.FENCE_POLYGON_VERTEX_EXCLUSION):
        if not (math.isfinite(p[0]) and p[0] >= 3):
            return refuse(mavlink.MAV_MISSION_INVALID_PARAM1, "a fence polygon needs at least 3 vertices")
    if command in (Command.FENCE_CIRCLE_INCLUSION, Command.FENCE_CIRCLE_EXCLUSION):
        if not (math.isfinite(p[0]) and p[0] > 0):
            return refuse(mavlink.MAV_MISSION_INVALID_PARAM1, "a fence circle needs a radius > 0")
    return None


# ---- the geofence's view of the fence plan ------------------------------------------------------
@dataclass(frozen=True, slots=True)
class FencePolygon:
    inclusion: bool
    vertices_deg: tuple[tuple[float, float], ...]  # (lat, lon)
    altitude_m: float  # the first vertex's z (PX4 keeps it per vertex; fences here are 2-D)


@dataclass(frozen=True, slots=True)
class FenceCircle:
    inclusion: bool
    center_deg: tuple[float, float]
    radius_m: float


@dataclass(frozen=True, slots=True)
class Fence:
    """The fence plan as geometry: polygons (consecutive vertices, `param1` = vertex count), circles
    and the optional return point (lat, lon, alt)."""

    polygons: tuple[FencePolygon, ...] = ()
    circles: tuple[FenceCircle, ...] = ()
    return_point: tuple[float, float, float] | None = None


def fence_from_items(items: Iterable[MissionItem]) -> Fence:
    """Group uploaded fence items into shapes (items are in the order they were uploaded)."""
    polys: list[FencePolygon] = []
    circles: list[FenceCircle] = []
    ret = None
    pending: list[MissionItem] = []

    def flush() -> None:
        if pending:
            polys.append(FencePolygon(pending[0].command == Command.FENCE_POLYGON_VERTEX_INCLUSION,
                                      tuple((p.lat_deg, p.lon_deg) for p in pending), pending[0].z))
            pending.clear()

    for it in items:
        cmd = it.command
        if cmd in (Command.FENCE_POLYGON_VERTEX_INCLUSION, Command.FENCE_POLYGON_VERTEX_EXCLUSION):
            if pending and pending[0].command != cmd:
                flush()  # a polygon cut short by the next one (kept: the geofence decides)
            pending.append(it)
            if len(pending) >= int(pending[0].param1):
                flush()
            continue
        flush()
        if cmd in (Command.FENCE_CIRCLE_INCLUSION, Command.FENCE_CIRCLE_EXCLUSION):
            circles.append(FenceCircle(cmd == Command.FENCE_CIRCLE_INCLUSION, (it.lat_deg, it.lon_deg), it.param1))
        elif cmd == Command.FENCE_RETURN_POINT:
            ret = (it.lat_deg, it.lon_deg, it.z)
    flush()
    return Fence(tuple(polys), tuple(circles), ret)


class MissionStore:
    """The three plans, each replaced whole by an upload (PX4's dataman, in memory). Every change
    bumps the plan's `version` (the MISSION_ACK / MISSION_CURRENT opaque id) and is told to the
    listeners (the navigator restarts a replaced mission)."""

    def __init__(self) -> None:
        self._items: dict[MissionType, tuple[MissionItem, ...]] = {t: () for t in MAX_ITEMS}
        self._version: dict[MissionType, int] = {t: 0 for t in MAX_ITEMS}
        self._listeners: list[Callable[[MissionType], None]] = []

    def on_change(self, listener: Callable[[MissionType], None]) -> None:
        self._listeners.append(listener)

    def items(self, mission_type: MissionType) -> tuple[MissionItem, ...]:
        return self._items[MissionType(mission_type)]

    def count(self, mission_type: MissionType) -> int:
        return len(self._items[MissionType(mission_type)])

    def version(self, mission_type: MissionType) -> int:
        return self._version[MissionType(mission_type)]

    def replace(self, mission_type: MissionType, items: Iterable[MissionItem]) -> None:
        t = MissionType(mission_type)
        self._items[t] = tuple(items)
        self._version[t] += 1
        for listener in self._listeners:
            listener(t)

    def clear(self, mission_type: MissionType) -> None:
        """Empty one plan, or all three for MissionType.ALL."""
        for t in (MAX_ITEMS if mission_type == MissionType.ALL else (MissionType(mission_type),)):
            self.replace(t, ())

    # ---- readers for the other parts of the vehicle -------------------------------------------------
    def mission(self) -> tuple[MissionItem, ...]:
        return self._items[MissionType.MISSION]

    def fence(self) -> Fence:
        """The geofence plan as shapes (for the geofence; the raw items are `items(FENCE)`)."""
        return fence_from_items(self._items[MissionType.FENCE])

    def rally_points(self) -> tuple[tuple[float, float, float], ...]:
        """(lat, lon, alt) of every rally point."""
        return tuple((it.lat_deg, it.lon_deg, it.z) for it in self._items[MissionType.RALLY])
