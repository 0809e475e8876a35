"""What the augmented design model contains beyond the thesis' (docs/lpv_design.md §1, §5).

* integrators: xi_c' = e_c, the position error of channel c in (z, phi, theta, psi), appended to
  the state [x (8); xu (4); xi]; in the LMI problem each integrator state is scaled like its
  channel's position times `integrator_scale_per_s` (5/s: xi ~ e / 5 at the loop's bandwidth;
  with 1/s the alpha >= 2 problems end numerically infeasible);
* the prefilter: the thesis' filter xu' = -100 xu + 100 w (FILTER), or the motor itself (MOTOR):
  pole 1/motor_tau_s, the rotor command c = w (clipped to [0, OMEGA_MAX]), the prefilter state
  the controller's model of the rotor speeds, so the rotor lag is inside the certificate.

Every option enters the design's cache key (`autopilot.lpv.design.design_spec`).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from quadrotor.airframe import VehicleParams

CHANNELS = ("z", "phi", "theta", "psi")  # LPV_INT bits 0..3
THESIS_PREFILTER_POLE_RAD_S = 100.0


class PrefilterMode(enum.IntEnum):
    """LPV_PREFILT: the Apkarian prefilter's pole."""

    FILTER = 0  # the thesis' 100 rad/s filter; a feed-forward lead compensates the rotor lag
    MOTOR = 1  # the motor's own lag (pole 1/motor_tau_s) is the prefilter


class OptionsError(ValueError):
    """Design options that cannot describe a model (unknown channel, no motor lag, ...)."""


@dataclass(frozen=True)
class DesignOptions:
    """Integrators and prefilter of the design model (module docstring). The defaults are the
    product's design; `thesis()` is the thesis' model (no integrators, 100 rad/s filter)."""

    integrators: tuple[str, ...] = ("z", "psi")
    integrator_scale_per_s: float = 5.0
    prefilter: PrefilterMode = PrefilterMode.MOTOR

    def __post_init__(self) -> None:
        bad = [c for c in self.integrators if c not in CHANNELS]
        if bad:
            raise OptionsError(f"unknown integrator channel(s) {bad}; choose from {CHANNELS}")
        ordered = tuple(c for c in CHANNELS if c in self.integrators)
        if ordered != tuple(self.integrators):
            raise OptionsError(f"integrators must be distinct and in the order {CHANNELS}, got {self.integrators}")
        if not (math.isfinite(self.integrator_scale_per_s) and self.integrator_scale_per_s > 0.0):
            raise OptionsError(f"integrator scale must be > 0, got {self.integrator_scale_per_s}")
        object.__setattr__(self, "prefilter", PrefilterMode(self.prefilter))

    @staticmethod
    def thesis() -> "DesignOptions":
        return DesignOptions(integrators=(), prefilter=PrefilterMode.FILTER)

    @staticmethod
    def from_bits(integrator_bits: int, prefilter: int) -> "DesignOptions":
        """From LPV_INT (bit 0 z, 1 phi, 2 theta, 3 psi) and LPV_PREFILT."""
        bits = int(integrator_bits)
        if not 0 <= bits < 1 << len(CHANNELS):
            raise OptionsError(f"integrator bitmask must be in [0, {(1 << len(CHANNELS)) - 1}], got {bits}")
        return DesignOptions(integrators=tuple(c for i, c in enumerate(CHANNELS) if bits >> i & 1),
                             prefilter=PrefilterMode(int(prefilter)))

    @property
    def integrator_bits(self) -> int:
        return sum(1 << CHANNELS.index(c) for c in self.integrators)

    def prefilter_pole_rad_s(self, vehicle: VehicleParams) -> float:
        """100 rad/s (FILTER) or 1 / motor_tau_s (MOTOR; needs a motor lag)."""
        if self.prefilter is PrefilterMode.FILTER:
            return THESIS_PREFILTER_POLE_RAD_S
        tau = vehicle.motor_tau_s
        if not (math.isfinite(tau) and tau > 0.0):
            raise OptionsError(f"the motor as prefilter needs motor_tau_s > 0, got {tau!r}")
        return 1.0 / tau

    def as_dict(self, vehicle: VehicleParams) -> dict:
        """The cache-key form (the pole as a number: it is what the model uses)."""
        return {"integrators": list(self.integrators), "integrator_scale_per_s": float(self.integrator_scale_per_s),
                "prefilter": self.prefilter.name.lower(), "prefilter_pole_rad_s": self.prefilter_pole_rad_s(vehicle)}

    def describe(self) -> str:
        ints = f"integrators {','.join(self.integrators)} (scale {self.integrator_scale_per_s:g}/s)" \
            if self.integrators else "no integrators"
        pf = "motor" if self.prefilter is PrefilterMode.MOTOR else f"{THESIS_PREFILTER_POLE_RAD_S:g} rad/s filter"
        return f"{ints}, prefilter {pf}"


def parse_integrators(text: str) -> tuple[str, ...]:
    """"z,psi" -> ("z", "psi"); "none" or "" -> (); raises OptionsError for an unknown channel."""
    if text.strip().lower() in ("", "none", "off", "no"):
        return ()
    names = tuple(c.strip() for c in text.split(",") if c.strip())
    bad = [c for c in names if c not in CHANNELS]
    if bad:
        raise OptionsError(f"unknown integrator channel(s) {bad}; choose from {CHANNELS} or 'none'")
    return tuple(c for c in CHANNELS if c in names)
