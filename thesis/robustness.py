"""Model mismatch "each alone" and the robustness goals of the certified integral design
(docs/results.md, "Robustness").

The controller keeps its model (BRESCIANI); the plant differs in one parameter at a time:
mass x0.7 and x1.3, Ixx = Iyy x1.2, Izz x1.2, thrust coefficient b x0.85 and x1.15. The goals:

* scenario 1, schemes 1 and 3, every case: every channel settles within 1.5 s, the altitude RMS
  error after settling is at most 1 cm, every angle's at most 0.2°;
* scenarios 1–3 (nominal plant, every scheme): rho outside the certified box at most 5 % of the
  time, and every channel settles within 1.5 s (scheme 2 included).
Other runs (mismatch in scenarios 2–3, scheme 2 mismatched) are reported, not judged.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from quadrotor.airframe import BRESCIANI, VehicleParams
from thesis.metrics import RunMetrics

CASES: dict[str, dict[str, float]] = {
    "nominal": {},
    "m x0.7": {"mass_kg": 0.7 * BRESCIANI.mass_kg},
    "m x1.3": {"mass_kg": 1.3 * BRESCIANI.mass_kg},
    "Ixx,Iyy x1.2": {"ixx_kg_m2": 1.2 * BRESCIANI.ixx_kg_m2, "iyy_kg_m2": 1.2 * BRESCIANI.iyy_kg_m2},
    "Izz x1.2": {"izz_kg_m2": 1.2 * BRESCIANI.izz_kg_m2},
    "b x0.85": {"thrust_coeff_n_s2": 0.85 * BRESCIANI.thrust_coeff_n_s2},
    "b x1.15": {"thrust_coeff_n_s2": 1.15 * BRESCIANI.thrust_coeff_n_s2},
}

SETTLING_MAX_S = 1.5
Z_RMS_MAX_M = 0.01
ANGLE_RMS_MAX_RAD = math.radians(0.2)
RHO_OUTSIDE_MAX = 0.05
ANGLES = ("phi", "theta", "psi")


def plant_vehicle(case: str, base: VehicleParams = BRESCIANI) -> VehicleParams:
    """The plant of a mismatch case (KeyError for an unknown case)."""
    return base.replace(**CASES[case])


@dataclass(frozen=True)
class GoalCheck:
    """Which goals a flown run meets (None: the goal does not apply to this run)."""

    settling: bool | None  # every channel within 1.5 s
    tracking: bool | None  # z and angle RMS (scenario 1, schemes 1 and 3)
    rho_inside: bool | None  # rho outside <= 5 % (nominal plant)

    @property
    def applies(self) -> bool:
        return not (self.settling is None and self.tracking is None and self.rho_inside is None)

    @property
    def met(self) -> bool:
        return self.settling is not False and self.tracking is not False and self.rho_inside is not False


def settled_within(m: RunMetrics, limit_s: float = SETTLING_MAX_S) -> bool:
    """Every channel settles, within `limit_s` (time from the start of the run)."""
    return all(m.channels[c].settled and m.channels[c].settling_s <= limit_s for c in (*ANGLES, "z"))


def check_goals(m: RunMetrics, scenario: int, scheme: int, case: str) -> GoalCheck:
    """The goals of the module docstring for one run."""
    judged = scenario == 1 and scheme in (1, 3)
    tracking = None
    if judged:
        tracking = (m.channels["z"].rms_err <= Z_RMS_MAX_M
                    and all(m.channels[c].rms_err <= ANGLE_RMS_MAX_RAD for c in ANGLES))
    nominal = case == "nominal"
    rho_inside = m.rho_outside_frac <= RHO_OUTSIDE_MAX if nominal else None
    settling = settled_within(m) if (judged or nominal) else None
    return GoalCheck(settling, tracking, rho_inside)
