"""PX4 flight modes and their HEARTBEAT encoding (DESIGN §8, PX4 `px4_custom_mode.h`).

custom_mode = main_mode << 16 | sub_mode << 24.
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
    """The modes this vehicle flies, with their PX4 (main, sub) codes."""

    ALTCTL = (MainMode.ALTCTL, 0)
    OFFBOARD = (MainMode.OFFBOARD, 0)
    AUTO_TAKEOFF = (MainMode.AUTO, AutoSubMode.TAKEOFF)
    AUTO_LOITER = (MainMode.AUTO, AutoSubMode.LOITER)
    AUTO_LAND = (MainMode.AUTO, AutoSubMode.LAND)

    @property
    def main(self) -> int:
        return int(self.value[0])

    @property
    def sub(self) -> int:
        return int(self.value[1])

    @property
    def custom_mode(self) -> int:
        return encode_custom_mode(self.main, self.sub)


def encode_custom_mode(main: int, sub: int = 0) -> int:
    return (int(main) & 0xFF) << 16 | (int(sub) & 0xFF) << 24


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def mode_from_codes(main: int, sub: int) -> FlightMode | None:
    """The FlightMode for PX4 (main, sub) codes; None for a mode this vehicle does not fly.

    AUTO with sub-mode 0 is read as LOITER (as PX4 does for a bare AUTO request).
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
