"""One scenario flown by one scheme on the nonlinear plant (sitl in-process simulation)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.control.factory import make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from quadrotor.airframe import BRESCIANI, VehicleParams
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.simulate import SimulationLog, simulate
from thesis.metrics import RunMetrics, run_metrics
from thesis.scenario import Scenario


@dataclass(frozen=True)
class RunResult:
    """A flown scenario: the log, the reference and response [phi, theta, psi, z_rel], metrics."""

    scenario: Scenario
    scheme: int
    model: str
    log: SimulationLog
    reference: np.ndarray
    response: np.ndarray
    metrics: RunMetrics


def initial_condition(scenario: Scenario) -> InitialCondition:
    """Hover at rest at the scenario's altitude and attitude (rotors at hover speed)."""
    ini = scenario.initial
    return InitialCondition(d_m=-ini.altitude_m, phi_rad=ini.phi_rad, theta_rad=ini.theta_rad, psi_rad=ini.psi_rad)


def run_scenario(
    scenario: Scenario,
    scheme: int,
    design,
    *,
    model: str = "rigid",
    plant_vehicle: VehicleParams = BRESCIANI,
    controller_vehicle: VehicleParams = BRESCIANI,
    limits: ReferenceLimits = ReferenceLimits(),
    loop_hz: float = 250.0,
    physics_hz: float = 1000.0,
    feedforward: str = "rigid",
) -> RunResult:
    """Fly `scenario` with scheme 1, 2 or 3 on the `model` plant ("rigid" or "thesis").

    `design` is the verified LMI design (`autopilot.lpv.design.load_or_synthesize`); `feedforward`
    the model the controller inverts ("rigid" or "design", `autopilot.control.feedforward`).
    """
    plant = Plant(model=model, vehicle=plant_vehicle, initial=initial_condition(scenario), physics_hz=physics_hz)
    controller = make_controller(scheme, design, controller_vehicle, limits, loop_hz, trajectory=scenario.trajectory(),
                                 feedforward=feedforward)
    hold = AttitudeAltitudeSetpoint(psi_rad=scenario.initial.psi_rad, altitude_m=scenario.initial.altitude_m)
    log = simulate(plant, controller, hold, scenario.duration_s, control_hz=loop_hz)
    t = log.time_s - log.time_s[0]
    reference = scenario.reference(t)
    response = np.column_stack([log.euler_rad, log.altitude_m - scenario.initial.altitude_m])
    metrics = run_metrics(
        t, reference, response, log.rotor_omega_cmd_rad_s, plant_vehicle.omega_max_rad_s,
        plant_vehicle.hover_omega_rad_s, log.rho_outside_box,
    )
    return RunResult(scenario, int(scheme), model, log, reference, response, metrics)
