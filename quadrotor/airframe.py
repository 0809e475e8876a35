"""Vehicle parameters and the rotor mixer (docs/conventions.md §2).

Rotors in the thesis' "+" layout: 1 front (+x), 2 right (+y), 3 rear, 4 left; 1 and 3 spin
counter-clockwise seen from above, 2 and 4 clockwise. Forces and torques in body FRD:

    T  = b (O1² + O2² + O3² + O4²)          thrust along -z body
    tx = b l (O4² - O2²)                    roll torque
    ty = b l (O1² - O3²)                    pitch torque
    tz = d (O1² + O3² - O2² - O4²)          yaw torque
    Or = O2 + O4 - O1 - O3                  residual rotor speed; h = J_TP Or along +z body
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the quadrotor (SI units; Bresciani 2008 identified values).

    The derived quantities (`hover_omega_rad_s`, `mixer`, `mixer_inv`) are computed once.
    Use `replace(**overrides)` to build a mismatched copy, e.g. for the plant truth.
    """

    mass_kg: float = 1.0
    arm_length_m: float = 0.24
    ixx_kg_m2: float = 8.1e-3
    iyy_kg_m2: float = 8.1e-3
    izz_kg_m2: float = 14.2e-3
    j_tp_n_m_s2: float = 104e-6
    thrust_coeff_n_s2: float = 54.2e-6
    drag_coeff_n_m_s2: float = 1.1e-6
    gravity_m_s2: float = 9.81
    omega_max_rad_s: float = 500.0
    motor_tau_s: float = 0.02
    mixer: np.ndarray = field(init=False, repr=False, compare=False)
    mixer_inv: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if not f.init:
                continue
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"VehicleParams.{f.name} must be a finite number, got {value!r}")
            if f.name != "motor_tau_s" and value <= 0.0:
                raise ValueError(f"VehicleParams.{f.name} must be positive, got {value!r}")
            if f.name == "motor_tau_s" and value < 0.0:
                raise ValueError(f"VehicleParams.motor_tau_s must be >= 0, got {value!r}")
        b, bl, d = self.thrust_coeff_n_s2, self.thrust_coeff_n_s2 * self.arm_length_m, self.drag_coeff_n_m_s2
        mixer = np.array(
            [
                [b, b, b, b],  # T
                [0.0, -bl, 0.0, bl],  # tx
                [bl, 0.0, -bl, 0.0],  # ty
                [d, -d, d, -d],  # tz
            ]
        )
        mixer.setflags(write=False)
        mixer_inv = np.linalg.inv(mixer)
        mixer_inv.setflags(write=False)
        object.__setattr__(self, "mixer", mixer)
        object.__setattr__(self, "mixer_inv", mixer_inv)

    @property
    def inertia_diag_kg_m2(self) -> np.ndarray:
        return np.array([self.ixx_kg_m2, self.iyy_kg_m2, self.izz_kg_m2])

    @property
    def hover_omega_rad_s(self) -> float:
        """Rotor speed that holds the vehicle level in hover: sqrt(m g / 4 b)."""
        return math.sqrt(self.mass_kg * self.gravity_m_s2 / (4.0 * self.thrust_coeff_n_s2))

    def wrench_from_omega(self, omega_rad_s: np.ndarray) -> np.ndarray:
        """[T_N, tx_Nm, ty_Nm, tz_Nm] in body FRD from the four rotor speeds."""
        omega = np.asarray(omega_rad_s, dtype=float)
        return self.mixer @ (omega * omega)

    def omega_sq_from_wrench(self, wrench: np.ndarray) -> np.ndarray:
        """Squared rotor speeds that produce [T, tx, ty, tz] (may be negative: caller clips)."""
        return self.mixer_inv @ np.asarray(wrench, dtype=float)

    @staticmethod
    def residual_omega_rad_s(omega_rad_s: np.ndarray) -> float:
        """Or = O2 + O4 - O1 - O3 (docs/conventions.md §2)."""
        o = omega_rad_s
        return float(o[1] + o[3] - o[0] - o[2])

    def replace(self, **overrides: float) -> "VehicleParams":
        unknown = set(overrides) - {f.name for f in dataclasses.fields(self) if f.init}
        if unknown:
            raise KeyError(f"unknown vehicle parameter(s): {sorted(unknown)}")
        return dataclasses.replace(self, **overrides)

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}


BRESCIANI = VehicleParams()

# Short names accepted on command lines (`--param m=1.2`).
PARAM_ALIASES = {
    "m": "mass_kg",
    "l": "arm_length_m",
    "ixx": "ixx_kg_m2",
    "iyy": "iyy_kg_m2",
    "izz": "izz_kg_m2",
    "jtp": "j_tp_n_m_s2",
    "b": "thrust_coeff_n_s2",
    "d": "drag_coeff_n_m_s2",
    "g": "gravity_m_s2",
    "omega_max": "omega_max_rad_s",
    "tau": "motor_tau_s",
}


def parse_param_overrides(items: list[str] | None) -> dict[str, float]:
    """Parse `["m=1.2", "ixx_kg_m2=9e-3"]` into field overrides; raises ValueError clearly."""
    out: dict[str, float] = {}
    valid = {f.name for f in dataclasses.fields(VehicleParams) if f.init}
    for item in items or []:
        key, sep, raw = item.partition("=")
        key = key.strip()
        name = PARAM_ALIASES.get(key.lower(), key)
        if not sep or name not in valid:
            raise ValueError(
                f"bad parameter override {item!r}: expected NAME=VALUE with NAME one of "
                f"{sorted(PARAM_ALIASES)} or {sorted(valid)}"
            )
        try:
            out[name] = float(raw)
        except ValueError:
            raise ValueError(f"bad parameter override {item!r}: {raw!r} is not a number") from None
    return out
