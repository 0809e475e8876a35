"""In-process flight on the EKF: plant sensors -> (HIL codec) -> EKF -> controller.

The thesis study flies on the plant's truth (`thesis.run.run_scenario`); this module flies the
same scenario with the controller on the estimate of `autopilot.estimation.ekf.Ekf`, fed by the
plant's `SensorSuite` through the same `sitl.sampler.Sampler` (rates, GPS latency, outages) as
the `lpv-sitl` process, optionally through the real HIL codec (MAVLink packing and parsing, so
the estimator sees the wire's quantisation). Lockstep by construction: one IMU sample per
control period.

Before the flight the vehicle sits still on a stand at the scenario's initial pose for
`warmup_s` (sensors running, the plant not stepped): the EKF aligns (tilt from the
accelerometer, heading from the magnetometer), passes the GPS checks and sets its origin, as a
vehicle does on the ground before take-off. The EKF's local frame is anchored where it
initialised: its height is baro-relative to the stand and its horizontal origin is the first GPS
fix, so the estimate is handed to the controller shifted by the stand's (known) position in the
plant frame.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.control.factory import make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from autopilot.estimation.ekf import Ekf
from autopilot.estimation.ekf_config import EkfConfig
from autopilot.estimation.samples import (
    GpsSample,
    ImuSample,
    gps_sample_from_hil_gps,
    imu_sample_from_hil_sensor,
)
from quadrotor import frames
from quadrotor.state import VehicleState
from quadrotor.airframe import BRESCIANI, VehicleParams
from sitl.environment import Environment, Wind
from sitl.hil_bridge import HilCodec
from sitl.plant import Plant
from sitl.sampler import SampleBundle, Sampler, SampleRates
from sitl.sensors import NOISE_PRESETS, SensorSuite
from sitl.simulate import SimulationLog, simulate
from sitl.truth import PlantTruth
from thesis.run import Watch, initial_condition, watched
from thesis.scenario import Scenario


@dataclass(frozen=True)
class SensorFlightOptions:
    """How the sensors, the world and the estimator are set up.

    noise : sensor preset name (`sitl.sensors.NOISE_PRESETS`); seed : sensors and gusts
    wind_ned_m_s, gust_std_m_s, drag_n_s_m : the world (drag defaults to 0.1 N s/m with wind, as lpv-sitl)
    rates : sensor rates (the IMU is sampled every control period)
    quantise : pass the samples through the HIL codec (MAVLink pack and parse)
    warmup_s : time on the stand before the flight
    ekf_params : EKF2_* overrides (display units, `EkfConfig.from_params`)
    gps_outages : sim-time intervals [start, end) [s] of the flight without GPS
    fast : the numba kernels (False: the readable numpy reference)
    """

    noise: str = "realistic"
    seed: int = 0
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_m_s: float = 0.0
    drag_n_s_m: float | None = None
    rates: SampleRates = SampleRates()
    quantise: bool = True
    warmup_s: float = 15.0
    ekf_params: Mapping[str, float] = field(default_factory=dict)
    gps_outages: tuple[tuple[float, float], ...] = ()
    fast: bool = True


@dataclass(frozen=True)
class EstimateLog:
    """Per control period of the flight: truth and estimate, and the estimator's step time.

    time_s (N,); q_true, q_est (N, 4); pos_true_ned_m, pos_est_ned_m, vel_true_ned_m_s,
    vel_est_ned_m_s (N, 3) in the plant frame; step_ns (N,) wall time of `Ekf.on_imu`;
    converged (N,) bool; rejected : samples the EKF refused
    """

    time_s: np.ndarray
    q_true: np.ndarray
    q_est: np.ndarray
    pos_true_ned_m: np.ndarray
    pos_est_ned_m: np.ndarray
    vel_true_ned_m_s: np.ndarray
    vel_est_ned_m_s: np.ndarray
    step_ns: np.ndarray
    converged: np.ndarray
    rejected: int


class _SensorClock:
    """What the Sampler reads as its plant: the stand during the warm-up, then the real plant with
    its time shifted by the warm-up (the estimator's clock runs from power-on)."""

    def __init__(self, plant: Plant, stand: PlantTruth, warmup_us: int) -> None:
        self.plant, self.stand, self.warmup_us = plant, stand, warmup_us
        self.stand_time_us: int | None = 0

    @property
    def time_us(self) -> int:
        return self.stand_time_us if self.stand_time_us is not None else self.plant.time_us + self.warmup_us

    def truth(self) -> PlantTruth:
        if self.stand_time_us is not None:
            return dataclasses.replace(self.stand, time_us=self.stand_time_us)
        return dataclasses.replace(self.plant.truth(), time_us=self.time_us)

    def take_impact_dv_down(self) -> float:
        """Ground impacts since the last IMU sample (none on the stand)."""
        return 0.0 if self.stand_time_us is not None else self.plant.take_impact_dv_down()


def stand_truth(plant: Plant, gravity_m_s2: float) -> PlantTruth:
    """The plant's initial pose held still: zero velocity and acceleration, f = Rᵀ(-g e3)."""
    t = plant.truth()
    r = frames.dcm_frd_to_ned(t.q_ned_frd)
    zero = np.zeros(3)
    return dataclasses.replace(t, vel_ned_m_s=zero, accel_ned_m_s2=zero, omega_frd_rad_s=zero,
                               specific_force_frd_m_s2=r.T @ np.array([0.0, 0.0, -gravity_m_s2]))


class EkfObserver:
    """The `observe` hook of `sitl.simulate.simulate`: samples the plant's sensors, runs the EKF,
    returns its estimate in the plant frame, and records truth and estimate."""

    def __init__(self, plant: Plant, options: SensorFlightOptions, vehicle: VehicleParams = BRESCIANI) -> None:
        self.options = o = options
        config = NOISE_PRESETS[o.noise]
        self.codec = HilCodec(config.home, vehicle.omega_max_rad_s)
        self._parser = mavlink.MAVLink(None, 1, 1)
        self.ekf = Ekf(EkfConfig.from_params(o.ekf_params), fast=o.fast)
        self.stand = stand_truth(plant, vehicle.gravity_m_s2)
        warmup_us = int(round(o.warmup_s * 1e6))
        self.clock = _SensorClock(plant, self.stand, warmup_us)
        outages = tuple((a + o.warmup_s, b + o.warmup_s) for a, b in o.gps_outages)
        self.sampler = Sampler(self.clock, SensorSuite(config, seed=o.seed), self.codec, o.rates, imu_every_sample=True,
                               gps_outages=outages)
        self.anchor_ned_m = self.stand.pos_ned_m.copy()
        self._rows: list[tuple] = []
        self._last: VehicleState | None = None
        self._warm_up(warmup_us, int(round(1e6 / o.rates.imu_hz)))

    def _warm_up(self, warmup_us: int, period_us: int) -> None:
        for t in range(0, warmup_us, period_us):
            self.clock.stand_time_us = t
            self._feed(self.sampler.samples())
        self.clock.stand_time_us = None

    def _decode(self, b: SampleBundle) -> tuple[ImuSample | None, GpsSample | None]:
        if self.options.quantise:
            gps = imu = None
            if b.gps is not None:
                gps = gps_sample_from_hil_gps(self._parser.parse_buffer(self.codec.hil_gps(b.gps))[0])
            if b.imu is not None:
                imu = imu_sample_from_hil_sensor(self._parser.parse_buffer(self.codec.hil_sensor(b.imu, b.mag, b.baro))[0])
            return imu, gps
        gps = None
        if b.gps is not None:
            g = b.gps
            gps = GpsSample(g.time_us, g.fix_type, g.lat_deg, g.lon_deg, g.alt_msl_m, g.vel_ned_m_s, g.eph_m, g.epv_m,
                            g.satellites_visible)
        imu = None
        if b.imu is not None:
            imu = ImuSample(b.imu.time_us, b.imu.accel_frd_m_s2, b.imu.gyro_frd_rad_s,
                            None if b.mag is None else b.mag.field_frd_gauss,
                            None if b.baro is None else b.baro.pressure_alt_m)
        return imu, gps

    def _feed(self, b: SampleBundle | None) -> int:
        if b is None:
            return 0
        imu, gps = self._decode(b)
        if gps is not None:
            self.ekf.on_gps(gps)
        t0 = time.perf_counter_ns()
        if imu is not None:
            self.ekf.on_imu(imu)
        return time.perf_counter_ns() - t0

    def __call__(self, truth: PlantTruth) -> VehicleState:
        step_ns = self._feed(self.sampler.samples())
        est = self.ekf.state
        if est is None:  # not aligned (cannot happen after the warm-up); hold the stand
            raise RuntimeError("the EKF has no estimate after the warm-up")
        a = self.anchor_ned_m
        state = VehicleState(truth.time_us, est.q_ned_frd, est.omega_frd_rad_s, est.pos_ned_m + a, est.vel_ned_m_s)
        self._rows.append((truth.time_us * 1e-6, truth.q_ned_frd, est.q_ned_frd, truth.pos_ned_m, state.pos_ned_m,
                           truth.vel_ned_m_s, est.vel_ned_m_s, step_ns, self.ekf.health().converged))
        return state

    def log(self) -> EstimateLog:
        cols = list(zip(*self._rows)) if self._rows else [[]] * 9
        arr = [np.array(c, dtype=float) for c in cols]
        return EstimateLog(arr[0], arr[1].reshape(-1, 4), arr[2].reshape(-1, 4), arr[3].reshape(-1, 3),
                           arr[4].reshape(-1, 3), arr[5].reshape(-1, 3), arr[6].reshape(-1, 3),
                           np.array(cols[7], dtype=np.int64), np.array(cols[8], dtype=bool),
                           self.ekf.health().rejected_samples)


@dataclass(frozen=True)
class EstimateMetrics:
    """Estimate-vs-truth RMS over the flight (docs/estimation.md, "Benchmark").

    att_rms_deg : tilt error (angle between estimated and true body z axes: roll/pitch, yaw-free)
    yaw_rms_deg : ZYX yaw error (wrapped); alt_rms_m : height; vz_rms_m_s : vertical velocity
    step_us_median : median wall time of one estimator step (`Ekf.on_imu`)
    """

    att_rms_deg: float
    yaw_rms_deg: float
    alt_rms_m: float
    vz_rms_m_s: float
    step_us_median: float


def estimate_metrics(log: EstimateLog) -> EstimateMetrics:
    zt = np.array([frames.dcm_frd_to_ned(q)[:, 2] for q in log.q_true])
    ze = np.array([frames.dcm_frd_to_ned(q)[:, 2] for q in log.q_est])
    tilt = np.arccos(np.clip(np.sum(zt * ze, axis=1), -1.0, 1.0))
    yaw_t = np.array([frames.euler_zyx_from_quat(q)[2] for q in log.q_true])
    yaw_e = np.array([frames.euler_zyx_from_quat(q)[2] for q in log.q_est])
    dyaw = (yaw_e - yaw_t + math.pi) % (2 * math.pi) - math.pi

    def rms(v):
        return float(np.sqrt(np.mean(np.square(v))))

    return EstimateMetrics(
        att_rms_deg=math.degrees(rms(tilt)), yaw_rms_deg=math.degrees(rms(dyaw)),
        alt_rms_m=rms(log.pos_est_ned_m[:, 2] - log.pos_true_ned_m[:, 2]),
        vz_rms_m_s=rms(log.vel_est_ned_m_s[:, 2] - log.vel_true_ned_m_s[:, 2]),
        step_us_median=float(np.median(log.step_ns)) * 1e-3,
    )


@dataclass(frozen=True)
class SensorRunResult:
    scenario: Scenario
    log: SimulationLog
    estimate: EstimateLog
    metrics: EstimateMetrics


def fly_on_ekf(
    scenario: Scenario,
    scheme: int,
    design,
    options: SensorFlightOptions = SensorFlightOptions(),
    *,
    model: str = "rigid",
    vehicle: VehicleParams = BRESCIANI,
    controller_vehicle: VehicleParams | None = None,
    loop_hz: float = 250.0,
    physics_hz: float = 1000.0,
    watch: Watch | None = None,
) -> SensorRunResult:
    """Fly `scenario` with `scheme` (default gains in `design`) on the EKF estimate.

    `vehicle` is the plant's (and its sensors'); `controller_vehicle` the model the controller
    uses (default: the same; another for a model mismatch); `watch` a hook on the truth every
    control period (`thesis.run.Watch`; its exception ends the flight and propagates).
    """
    o = options
    if not math.isclose(o.rates.imu_hz, loop_hz):
        raise ValueError(f"lockstep: the IMU rate ({o.rates.imu_hz} Hz) must equal the loop rate ({loop_hz} Hz)")
    windy = o.wind_ned_m_s != (0.0, 0.0, 0.0) or o.gust_std_m_s > 0.0
    env = Environment(ground_down_m=0.0, drag_n_s_m=o.drag_n_s_m if o.drag_n_s_m is not None else (0.1 if windy else 0.0),
                      wind=Wind(steady_ned_m_s=o.wind_ned_m_s, gust_std_m_s=o.gust_std_m_s, seed=o.seed))
    plant = Plant(model=model, vehicle=vehicle, environment=env, initial=initial_condition(scenario), physics_hz=physics_hz)
    observer = EkfObserver(plant, o, vehicle)
    controller = make_controller(scheme, design, vehicle if controller_vehicle is None else controller_vehicle,
                                 ReferenceLimits(), loop_hz, trajectory=scenario.trajectory())
    hold = AttitudeAltitudeSetpoint(psi_rad=scenario.initial.psi_rad, altitude_m=scenario.initial.altitude_m)
    log = simulate(plant, controller, hold, scenario.duration_s, control_hz=loop_hz, observe=watched(watch, observer))
    est = observer.log()
    return SensorRunResult(scenario, log, est, estimate_metrics(est))
