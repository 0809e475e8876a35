"""The land detector (PX4's `land_detector`, simplified to what the vehicle measures): in the air
once armed above LNDMC_ALT_MAX; landed again after LNDMC_TRIG_TIME near the ground (below
LNDMC_ALT_MAX above the local frame's origin: the ground is flat in SITL) and still (|vertical
speed| below LNDMC_Z_VEL_MAX). Pure: altitude, climb rate and vehicle time in, state out."""
from __future__ import annotations

from typing import Mapping


class LandDetector:
    def __init__(self, params: Mapping[str, float]) -> None:
        self._p = params
        self.in_air = False
        self._still_since_us: int | None = None

    def reset_on_ground(self) -> None:
        """The vehicle is on the ground (the failure detector stopped the motors)."""
        self.in_air, self._still_since_us = False, None

    def update(self, armed: bool, altitude_m: float, climb_rate_m_s: float, now_us: int) -> str | None:
        """"liftoff" or "landed" when the state changes this call, else None."""
        p = self._p
        near_ground = altitude_m < float(p["LNDMC_ALT_MAX"])
        if not self.in_air:
            if armed and not near_ground:
                self.in_air, self._still_since_us = True, None
                return "liftoff"
            return None
        if not (near_ground and abs(climb_rate_m_s) < float(p["LNDMC_Z_VEL_MAX"])):
            self._still_since_us = None
            return None
        if self._still_since_us is None:
            self._still_since_us = now_us
        if now_us - self._still_since_us >= int(float(p["LNDMC_TRIG_TIME"]) * 1e6):
            self.in_air, self._still_since_us = False, None
            return "landed"
        return None
