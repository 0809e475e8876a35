"""PX4 flight modes and their HEARTBEAT encoding (PX4 `px4_custom_mode.h`, docs/mavlink.md).

    custom_mode = main_mode << 16 | sub_mode << 24

`FlightMode` lists the PX4 modes a ground station may show or ask for; which of them the autopilot
flies is the commander's business (`autopilot.commander.modes.SUPPORTED_MODES`).
"""
from __future__ import annotations

import enum


class MainMode(enum.IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class AutoSubMode(enum.IntEnum):
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class FlightMode(enum.Enum):
    """PX4 modes as (main, sub) codes."""

    MANUAL = (MainMode.MANUAL, 0)
    ALTCTL = (MainMode.ALTCTL, 0)
    POSCTL = (MainMode.POSCTL, 0)
    AUTO_TAKEOFF = (MainMode.AUTO, AutoSubMode.TAKEOFF)
    AUTO_LOITER = (MainMode.AUTO, AutoSubMode.LOITER)
    AUTO_MISSION = (MainMode.AUTO, AutoSubMode.MISSION)
    AUTO_RTL = (MainMode.AUTO, AutoSubMode.RTL)
    AUTO_LAND = (MainMode.AUTO, AutoSubMode.LAND)
    ACRO = (MainMode.ACRO, 0)
    OFFBOARD = (MainMode.OFFBOARD, 0)
    STABILIZED = (MainMode.STABILIZED, 0)

    @property
    def main(self) -> int:
        return int(self.value[0])

    @property
    def sub(self) -> int:
        return int(self.value[1])

    @property
    def custom_mode(self) -> int:
        return encode_custom_mode(self.main, self.sub)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> "FlightMode | None":
        """The mode a HEARTBEAT's custom_mode shows; None for codes PX4 does not define."""
        return mode_from_codes(*decode_custom_mode(custom_mode))

    @classmethod
    def parse(cls, name: str) -> "FlightMode":
        """A mode by name: `OFFBOARD`, `AUTO_LOITER`, `auto.loiter`, or PX4's short names
        (TAKEOFF, LOITER, HOLD, MISSION, RTL, RETURN, LAND)."""
        key = name.strip().upper().replace(".", "_").replace("-", "_")
        aliases = {"TAKEOFF": "AUTO_TAKEOFF", "LOITER": "AUTO_LOITER", "HOLD": "AUTO_LOITER", "LAND": "AUTO_LAND",
                   "MISSION": "AUTO_MISSION", "RTL": "AUTO_RTL", "RETURN": "AUTO_RTL", "POSITION": "POSCTL",
                   "ALTITUDE": "ALTCTL"}
        try:
            return cls[aliases.get(key, key)]
        except KeyError:
            raise ValueError(f"unknown mode {name!r}; one of {[m.name for m in cls]}") from None


def encode_custom_mode(main: int, sub: int = 0) -> int:
    return (int(main) & 0xFF) << 16 | (int(sub) & 0xFF) << 24


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def mode_from_codes(main: int, sub: int) -> FlightMode | None:
    """The FlightMode for PX4 (main, sub) codes; None for codes PX4 does not define.

    AUTO with sub-mode 0 is read as LOITER (as PX4 does for a bare AUTO request); outside AUTO the
    sub-mode is ignored.
    """
    if main == MainMode.AUTO and sub == 0:
        sub = AutoSubMode.LOITER
    if main != MainMode.AUTO:
        sub = 0
    for mode in FlightMode:
        if mode.main == main and mode.sub == sub:
            return mode
    return None


def describe_codes(main: int, sub: int) -> str:
    """A readable name for (main, sub), also for codes PX4 does not define."""
    try:
        name = MainMode(main).name
    except ValueError:
        return f"mode {main}/{sub}"
    if main == MainMode.AUTO:
        try:
            return f"AUTO {AutoSubMode(sub).name}"
        except ValueError:
            return f"AUTO {sub}"
    return name
