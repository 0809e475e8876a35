"""An in-process flight for the failure monitors: the LPV controller on the plant's truth, the
plant's sensors and failure model between them and the monitors (the real pieces, no sockets)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.factory import make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from autopilot.lpv.design import load_or_synthesize
from px4.failure import FailureRequest
from quadrotor.airframe import BRESCIANI, VehicleParams
from quadrotor import frames
from sitl.environment import Environment, Wind
from sitl.failures import FailureInjector
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.sensors import NOISE_PRESETS, ImuSample, SensorSuite
from sitl.truth import PlantTruth, vehicle_state_from_truth

RATE_HZ = 250.0
_DESIGN = None


def design():
    global _DESIGN
    if _DESIGN is None:
        _DESIGN = load_or_synthesize(BRESCIANI)
    return _DESIGN


def manoeuvre(t: float) -> AttitudeAltitudeSetpoint:
    """Attitude and altitude sweeps around a 5 m hover (about ±11° roll, ±9° pitch, ±17° yaw)."""
    return AttitudeAltitudeSetpoint(phi_rad=0.2 * math.sin(2 * t), theta_rad=0.15 * math.cos(3 * t),
                                    psi_rad=0.3 * math.sin(t), altitude_m=5.0 + 0.5 * math.sin(t))


@dataclass(frozen=True)
class Step:
    t_s: float
    command_rad_s: tuple[float, ...]  # what the controller commanded for the period that just ended
    imu: ImuSample  # the IMU at its end, as the plant sends it
    accel_ok: bool
    gyro_ok: bool
    truth: PlantTruth

    @property
    def tilt_deg(self) -> float:
        phi, theta, _ = frames.euler_zyx_from_quat(self.truth.q_ned_frd)
        return math.degrees(max(abs(phi), abs(theta)))


def fly(duration_s: float, *, noise: str = "realistic", failure: FailureRequest | None = None, t_fail_s: float = 3.0,
        plant_vehicle: VehicleParams = BRESCIANI, wind: bool = True, setpoint=manoeuvre, seed: int = 0,
        start_alt_m: float = 5.0):
    """Yields one `Step` per control period; the failure (if any) starts at `t_fail_s`."""
    env = Environment(drag_n_s_m=0.1, wind=Wind(steady_ned_m_s=(3.0, 1.5, 0.0), gust_std_m_s=1.0, seed=seed)) \
        if wind else Environment()
    plant = Plant(vehicle=plant_vehicle, environment=env, initial=InitialCondition(d_m=-start_alt_m))
    sensors = SensorSuite(NOISE_PRESETS[noise], seed=seed)
    imu_cfg = sensors.config.imu
    failures = FailureInjector(imu_cfg.gyro_range_rad_s, imu_cfg.accel_range_m_s2, seed=seed)
    controller = make_controller(1, design(), BRESCIANI, ReferenceLimits(), RATE_HZ)
    n_sub = int(plant.physics_hz / RATE_HZ)
    for k in range(int(round(duration_s * RATE_HZ))):
        t = k / RATE_HZ
        if failure is not None and abs(t - t_fail_s) < 0.5 / RATE_HZ:
            failures.apply(failure)
        truth = plant.truth()
        state = vehicle_state_from_truth(truth)
        sp = setpoint(t)
        if k == 0:
            controller.reset(state, sp)
        cmd = np.asarray(controller.step(state, sp).rotor_omega_cmd_rad_s, dtype=float)
        plant.set_command(cmd)
        commanded = tuple(plant.command)
        plant.set_command(failures.rotor_command(commanded))
        plant.step(n_sub)
        after = plant.truth()
        imu, accel_ok, gyro_ok = failures.imu(sensors.imu(after))
        yield Step(t + 1 / RATE_HZ, commanded, imu, accel_ok, gyro_ok, after)
