"""The land detector (PX4's `land_detector`, simplified to what the vehicle measures): in the air
once armed above LNDMC_ALT_MAX; landed again after LNDMC_TRIG_TIME still (|vertical speed| below
LNDMC_Z_VEL_MAX) and either near the ground (below LNDMC_ALT_MAX above the local frame's origin:
the ground is flat in SITL) or on low thrust (the collective thrust below LNDMC_LOW_T_THR of
hover's, as PX4 judges ground contact: the ground carries the vehicle), which finds the ground
when the height estimate is off (a shifted or stuck barometer). Pure: altitude, climb rate,
thrust and vehicle time in, state out (the thresholds derived from the parameters once per change,
`autopilot.params.derived`)."""
from __future__ import annotations

from typing import Mapping

from autopilot.params.derived import DerivedParams


class LandDetector:
    def __init__(self, params: Mapping[str, float]) -> None:
        self._p = params
        self._limits = DerivedParams(params, _limits)
        self.in_air = False
        self._still_since_us: int | None = None

    def reset_on_ground(self) -> None:
        """The vehicle is on the ground (the failure detector stopped the motors)."""
        self.in_air, self._still_since_us = False, None

    def update(self, armed: bool, altitude_m: float, climb_rate_m_s: float, now_us: int,
               thrust_of_hover: float = 1.0) -> str | None:
        """"liftoff" or "landed" when the state changes this call, else None. `thrust_of_hover`:
        the collective thrust commanded, as a fraction of hover thrust."""
        alt_max_m, low_thrust_of_hover, z_vel_max_m_s, trigger_us = self._limits()
        near_ground = altitude_m < alt_max_m
        low_thrust = thrust_of_hover < low_thrust_of_hover
        if not self.in_air:  # liftoff: above the ground on thrust (not a height estimate alone)
            if armed and not near_ground and not low_thrust:
                self.in_air, self._still_since_us = True, None
                return "liftoff"
            return None
        on_ground = near_ground or low_thrust
        if not (on_ground and abs(climb_rate_m_s) < z_vel_max_m_s):
            self._still_since_us = None
            return None
        if self._still_since_us is None:
            self._still_since_us = now_us
        if now_us - self._still_since_us >= trigger_us:
            self.in_air, self._still_since_us = False, None
            return "landed"
        return None


def _limits(p) -> tuple[float, float, float, int]:
    """LNDMC_ALT_MAX [m], LNDMC_LOW_T_THR, LNDMC_Z_VEL_MAX [m/s], LNDMC_TRIG_TIME [µs]."""
    return (float(p["LNDMC_ALT_MAX"]), float(p["LNDMC_LOW_T_THR"]), float(p["LNDMC_Z_VEL_MAX"]),
            int(float(p["LNDMC_TRIG_TIME"]) * 1e6))
