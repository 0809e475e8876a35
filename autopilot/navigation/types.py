"""The values the horizontal loop and the navigator exchange: what the horizontal loop is asked to
follow (`HorizontalTarget`), its gains and limits. Values only."""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping

from autopilot.frozen_init import fast_slots_init

Vec2 = tuple[float, float]


@fast_slots_init
@dataclass(frozen=True, slots=True)
class HorizontalTarget:
    """What the horizontal loop follows, in the local NED frame's north/east plane.

    A group left None is not controlled (PX4's NaN setpoint fields):

    - position given: position control, with `vel_ne_m_s` (if given) as its velocity feed-forward
      and `acc_ne_m_s2` (if given) as the acceleration feed-forward;
    - no position, velocity given: velocity control, `acc_ne_m_s2` its feed-forward;
    - acceleration only: the acceleration is flown open loop (no position or velocity feedback).

    pos_ne_m : (north, east) [m];  vel_ne_m_s : [m/s];  acc_ne_m_s2 : [m/s²]
    """

    pos_ne_m: Vec2 | None = None
    vel_ne_m_s: Vec2 | None = None
    acc_ne_m_s2: Vec2 | None = None

    def finite(self) -> bool:
        """Every given component is finite, and at least one group is given (`finite_readable`
        with a sum per group, checked element-wise only when the sum is not finite)."""
        p, v, a = self.pos_ne_m, self.vel_ne_m_s, self.acc_ne_m_s2
        if p is None and v is None and a is None:
            return False
        for g in (p, v, a):
            if g is not None and not math.isfinite(sum(g)) and not all(math.isfinite(x) for x in g):
                return False
        return True

    def finite_readable(self) -> bool:
        """Every given component is finite, and at least one group is given."""
        groups = [g for g in (self.pos_ne_m, self.vel_ne_m_s, self.acc_ne_m_s2) if g is not None]
        return bool(groups) and all(math.isfinite(v) for g in groups for v in g)


@dataclass(frozen=True, slots=True)
class PositionGains:
    """The cascade's gains (PX4's names; docs/control_schemes.md, "Horizontal position loop").

    xy_p_1_s : MPC_XY_P, velocity demand per metre of position error [1/s]
    vel_p_1_s : MPC_XY_VEL_P_ACC, acceleration per m/s of velocity error [1/s]
    vel_i_1_s2 : MPC_XY_VEL_I_ACC, integral gain [1/s²]
    vel_d_s : MPC_XY_VEL_D_ACC, gain on the (filtered) derivative of the velocity estimate [s]
    veld_lp_hz : MPC_VELD_LP, cut-off of that derivative's first-order low-pass [Hz]
    """

    xy_p_1_s: float = 0.7
    vel_p_1_s: float = 2.4
    vel_i_1_s2: float = 0.4
    vel_d_s: float = 0.5
    veld_lp_hz: float = 5.0

    def __post_init__(self) -> None:
        _check_positive(self, allow_zero=("vel_i_1_s2", "vel_d_s"))

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> "PositionGains":
        return cls(float(p["MPC_XY_P"]), float(p["MPC_XY_VEL_P_ACC"]), float(p["MPC_XY_VEL_I_ACC"]),
                   float(p["MPC_XY_VEL_D_ACC"]), float(p["MPC_VELD_LP"]))


@dataclass(frozen=True, slots=True)
class PositionLimits:
    """tilt_max_rad : largest tilt the loop asks for (min of MPC_TILTMAX_AIR and LPV_TILT_MAX)
    vel_max_m_s : MPC_XY_VEL_MAX, largest horizontal velocity demand [m/s]"""

    tilt_max_rad: float = math.radians(35.0)
    vel_max_m_s: float = 12.0

    def __post_init__(self) -> None:
        _check_positive(self)
        if self.tilt_max_rad >= math.pi / 2:
            raise ValueError(f"PositionLimits.tilt_max_rad must be < pi/2, got {self.tilt_max_rad!r}")

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> "PositionLimits":
        tilt = math.radians(min(float(p["MPC_TILTMAX_AIR"]), float(p["LPV_TILT_MAX"])))
        return cls(tilt, float(p["MPC_XY_VEL_MAX"]))


def _check_positive(obj, allow_zero: tuple[str, ...] = ()) -> None:
    for f in fields(obj):
        v = getattr(obj, f.name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 or (v == 0 and f.name in allow_zero))):
            raise ValueError(f"{type(obj).__name__}.{f.name} must be a positive finite number, got {v!r}")
