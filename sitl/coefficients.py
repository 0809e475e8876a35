"""Plant coefficients: the vehicle and environment parameters flattened for the vector fields.

The vector fields are pure-float Python for speed (a numpy call costs about a microsecond, a
float multiply tens of nanoseconds); they read their constants from one tuple, `hot`, built
once here from `quadrotor.airframe.VehicleParams` and `sitl.environment.Environment`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from quadrotor.airframe import VehicleParams
from sitl.environment import Environment


@dataclass(frozen=True)
class PlantCoefficients:
    """The `params` argument of the plant vector fields `f(t, x, u, params)`.

    Parameters
    ----------
    vehicle : physical parameters (mass, inertia, rotor coefficients, motor lag, limits)
    environment : ground, drag and wind
    """

    vehicle: VehicleParams
    environment: Environment = Environment()
    hot: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        v, e = self.vehicle, self.environment
        tau = v.motor_tau_s
        ground = e.ground_down_m
        hot = (
            1.0 / v.mass_kg,  # 0 m_inv
            v.gravity_m_s2,  # 1 g
            v.thrust_coeff_n_s2,  # 2 b
            v.thrust_coeff_n_s2 * v.arm_length_m,  # 3 b l
            v.drag_coeff_n_m_s2,  # 4 d
            v.j_tp_n_m_s2,  # 5 J_TP
            v.ixx_kg_m2,  # 6
            v.iyy_kg_m2,  # 7
            v.izz_kg_m2,  # 8
            1.0 / v.ixx_kg_m2,  # 9
            1.0 / v.iyy_kg_m2,  # 10
            1.0 / v.izz_kg_m2,  # 11
            (1.0 / tau) if tau > 0.0 else 0.0,  # 12 1/tau (0: rotor speed follows the command)
            e.drag_n_s_m / v.mass_kg,  # 13 c/m
            ground if ground is not None else math.inf,  # 14 ground down coordinate
            1.0 / e.ground_tau_s,  # 15
            None if e.wind.is_calm else e.wind.velocity_ned_m_s,  # 16 wind(t) or None
        )
        object.__setattr__(self, "hot", hot)

    @property
    def omega_max_rad_s(self) -> float:
        return self.vehicle.omega_max_rad_s

    @property
    def rotor_lag(self) -> bool:
        return self.vehicle.motor_tau_s > 0.0
