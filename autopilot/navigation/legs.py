"""Legs: the pieces every automatic flight is made of (hold a point, fly to a point, take off,
land), so that a goto, a return and a mission are sequences of the same few things
(docs/mavlink.md, "Modes"). Values only; the navigator flies them.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

Ned = tuple[float, float, float]


class LegKind(enum.Enum):
    HOLD = "hold"  # stay at the point (for `hold_s`, or for ever when hold_s is None)
    GOTO = "goto"  # fly to the point, done within the acceptance radii (then hold `hold_s`)
    TAKEOFF = "takeoff"  # climb at MPC_TKO_SPEED to the point's altitude, holding its north/east
    LAND = "land"  # fly to above the point, then descend at MPC_LAND_SPEED until touchdown


@dataclass(frozen=True, slots=True)
class Leg:
    """One leg. `target_ned_m` is the point (for LAND its down coordinate is ignored);
    `speed_xy_m_s` overrides the cruise speed (None: MPC_XY_CRUISE or the mission's
    DO_CHANGE_SPEED); `accept_xy_m` / `accept_z_m` the acceptance radii of a GOTO (None:
    NAV_ACC_RAD / NAV_MC_ALT_RAD); `psi_rad` the heading to turn to (None: keep);
    `mission_seq` the mission item it flies (None outside missions)."""

    kind: LegKind
    target_ned_m: Ned
    hold_s: float | None = 0.0
    speed_xy_m_s: float | None = None
    accept_xy_m: float | None = None
    accept_z_m: float | None = None
    psi_rad: float | None = None
    mission_seq: int | None = None

    def __post_init__(self) -> None:
        if len(self.target_ned_m) != 3 or not all(math.isfinite(v) for v in self.target_ned_m):
            raise ValueError(f"Leg target must be three finite numbers, got {self.target_ned_m!r}")


def horizontal_distance_m(a: Ned, b: Ned) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def rtl_plan(home_ned_m: Ned, here_ned_m: Ned, return_alt_m: float, alt_accept_m: float) -> list[Leg]:
    """AUTO RTL: up to `return_alt_m` above home where the vehicle is (when more than
    `alt_accept_m` below it; a higher vehicle returns at its altitude), then above home, then land.

    `here_ned_m` is the vehicle's position; altitudes are up, heights in NED down."""
    up = max(-here_ned_m[2], -home_ned_m[2] + return_alt_m)
    legs = []
    if -here_ned_m[2] < up - alt_accept_m:
        legs.append(Leg(LegKind.GOTO, (here_ned_m[0], here_ned_m[1], -up)))
    return legs + [Leg(LegKind.GOTO, (home_ned_m[0], home_ned_m[1], -up)),
                   Leg(LegKind.LAND, (home_ned_m[0], home_ned_m[1], -up))]


def within_acceptance(leg: Leg, here_ned_m: Ned, accept_xy_m: float, accept_z_m: float) -> bool:
    """A GOTO leg's point is reached: within its acceptance radius horizontally (the leg's own,
    else `accept_xy_m`) and its altitude acceptance vertically."""
    xy = leg.accept_xy_m if leg.accept_xy_m is not None else accept_xy_m
    z = leg.accept_z_m if leg.accept_z_m is not None else accept_z_m
    return horizontal_distance_m(here_ned_m, leg.target_ned_m) <= xy and abs(here_ned_m[2] - leg.target_ned_m[2]) <= z
