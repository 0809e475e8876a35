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
