"""One scenario flown by one scheme on the nonlinear plant (sitl in-process simulation)."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.control.factory import make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from quadrotor.airframe import BRESCIANI, VehicleParams
from quadrotor.state import VehicleState
from sitl.environment import CALM, Environment
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.simulate import SimulationLog, simulate
from sitl.truth import PlantTruth, vehicle_state_from_truth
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


Watch = Callable[[PlantTruth], None]
"""Called with the plant's truth every control period before the controller runs; it may raise to
abort the flight (e.g. on divergence or a wall-time budget: `thesis.campaign.watch`)."""


def watched(watch: Watch | None, observe: Callable[[PlantTruth], VehicleState]) -> Callable[[PlantTruth], VehicleState]:
    """`observe` with `watch` called on the truth first (`observe` itself when `watch` is None)."""
    if watch is None:
        return observe

    def observe_watched(truth: PlantTruth) -> VehicleState:
        watch(truth)
        return observe(truth)

    return observe_watched


def score_log(scenario: Scenario, log: SimulationLog, plant_vehicle: VehicleParams
              ) -> tuple[np.ndarray, np.ndarray, RunMetrics]:
    """Reference, response [phi, theta, psi, z_rel] and the metrics of a flown `log` of `scenario`."""
    t = log.time_s - log.time_s[0]
    reference = scenario.reference(t)
    response = np.column_stack([log.euler_rad, log.altitude_m - scenario.initial.altitude_m])
    metrics = run_metrics(
        t, reference, response, log.rotor_omega_cmd_rad_s, plant_vehicle.omega_max_rad_s,
        plant_vehicle.hover_omega_rad_s, log.rho_outside_box,
    )
    return reference, response, metrics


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
    environment: Environment = CALM,
    watch: Watch | None = None,
) -> RunResult:
    """Fly `scenario` with scheme 1, 2 or 3 on the `model` plant ("rigid" or "thesis").

    `design` is the verified LMI design (`autopilot.lpv.design.load_or_synthesize`); `feedforward`
    the model the controller inverts ("rigid" or "design", `autopilot.control.feedforward`);
    `environment` the plant's world (ground, drag, wind and gusts; default calm); `watch` a hook
    on the truth every control period (`Watch`; its exception ends the flight and propagates).
    """
    plant = Plant(model=model, vehicle=plant_vehicle, environment=environment, initial=initial_condition(scenario),
                  physics_hz=physics_hz)
    controller = make_controller(scheme, design, controller_vehicle, limits, loop_hz, trajectory=scenario.trajectory(),
                                 feedforward=feedforward)
    hold = AttitudeAltitudeSetpoint(psi_rad=scenario.initial.psi_rad, altitude_m=scenario.initial.altitude_m)
    log = simulate(plant, controller, hold, scenario.duration_s, control_hz=loop_hz,
                   observe=watched(watch, vehicle_state_from_truth))
    reference, response, metrics = score_log(scenario, log, plant_vehicle)
    return RunResult(scenario, int(scheme), model, log, reference, response, metrics)
