"""Initial conditions of the plant and their command-line form (`alt=10,phi=0.1`)."""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from quadrotor.airframe import VehicleParams


@dataclass(frozen=True)
class InitialCondition:
    """Where the flight starts (NED position, NED velocity, ZYX Euler angles, body rates).

    `rotor_omega_rad_s` None means: hover rotor speed when the vehicle starts in the air
    (above the ground), zero when it starts on the ground.
    """

    n_m: float = 0.0
    e_m: float = 0.0
    d_m: float = 0.0
    vn_m_s: float = 0.0
    ve_m_s: float = 0.0
    vd_m_s: float = 0.0
    phi_rad: float = 0.0
    theta_rad: float = 0.0
    psi_rad: float = 0.0
    p_rad_s: float = 0.0
    q_rad_s: float = 0.0
    r_rad_s: float = 0.0
    rotor_omega_rad_s: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is not None and not math.isfinite(v):
                raise ValueError(f"InitialCondition.{f.name} must be finite, got {v!r}")

    def rotor_speed(self, vehicle: VehicleParams, ground_down_m: float | None) -> float:
        if self.rotor_omega_rad_s is not None:
            return self.rotor_omega_rad_s
        airborne = ground_down_m is None or self.d_m < ground_down_m
        return vehicle.hover_omega_rad_s if airborne else 0.0


# command-line keys -> field names
INIT_KEYS = {
    "n": "n_m", "e": "e_m", "d": "d_m", "vn": "vn_m_s", "ve": "ve_m_s", "vd": "vd_m_s",
    "phi": "phi_rad", "theta": "theta_rad", "psi": "psi_rad",
    "p": "p_rad_s", "q": "q_rad_s", "r": "r_rad_s", "omega": "rotor_omega_rad_s",
}


def parse_initial_condition(text: str | None, base: InitialCondition = InitialCondition()) -> InitialCondition:
    """Parse `"alt=10,phi=0.1"` (keys: alt (up, = -d), and those of `INIT_KEYS`; SI units)."""
    if not text:
        return base
    values: dict[str, float] = {}
    for item in text.split(","):
        key, sep, raw = item.partition("=")
        key = key.strip().lower()
        if not sep or (key != "alt" and key not in INIT_KEYS):
            raise ValueError(
                f"bad initial condition {item!r}: expected KEY=VALUE with KEY one of "
                f"{['alt', *INIT_KEYS]}"
            )
        try:
            value = float(raw)
        except ValueError:
            raise ValueError(f"bad initial condition {item!r}: {raw!r} is not a number") from None
        if key == "alt":
            values["d_m"] = -value
        else:
            values[INIT_KEYS[key]] = value
    return replace(base, **values)
