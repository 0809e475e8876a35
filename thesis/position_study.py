"""The horizontal position loop in process (plant and controllers composed directly, no MAVLink):
the inner loop's measured response that the outer loop's design stands on, and a position hold on
the EKF with realistic sensors and wind (docs/control_schemes.md, "Horizontal position loop").

- `measure_inner_response`: roll setpoint sines through the LPV attitude/altitude loop on the
  nonlinear plant (truth state, hover); per frequency the fundamental of the lateral acceleration
  the vehicle achieves over the one the setpoint asks for (g tan(phi_sp)): G(jw) of
  `autopilot.navigation.loop_design` (L2), measured from the closed loop.
- `fly_hold`: hover and hold a point with `PositionController` on the estimate of the EKF fed by
  the plant's sensors (`thesis.sensor_flight.EkfObserver`), in wind; what the estimate and the
  truth do around the point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.factory import make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from autopilot.navigation.position_control import PositionController
from autopilot.navigation.types import HorizontalTarget, PositionGains, PositionLimits
from quadrotor.airframe import BRESCIANI, VehicleParams
from sitl.environment import Environment, Wind
from sitl.initial import InitialCondition
from sitl.plant import Plant, substeps_per_period
from sitl.simulate import simulate
from thesis.sensor_flight import EkfObserver, SensorFlightOptions


def measure_inner_response(design, freqs_rad_s, *, amplitude_rad: float = math.radians(3.0), periods: int = 4,
                           settle_s: float = 3.0, vehicle: VehicleParams = BRESCIANI, loop_hz: float = 250.0,
                           altitude_m: float = 5.0) -> np.ndarray:
    """G(jw) at each of `freqs_rad_s` [rad/s]: lateral acceleration achieved / asked (complex)."""
    g = vehicle.gravity_m_s2
    out = []
    for w in np.asarray(freqs_rad_s, dtype=float):
        if not (math.isfinite(w) and w > 0):
            raise ValueError(f"frequencies must be positive, got {w!r}")
        plant = Plant(vehicle=vehicle, initial=InitialCondition(d_m=-altitude_m), physics_hz=1000.0)
        ctrl = make_controller(1, design, vehicle, ReferenceLimits(), loop_hz)
        log = simulate(plant, ctrl, lambda t: AttitudeAltitudeSetpoint(amplitude_rad * math.sin(w * t), 0.0, 0.0,
                                                                       altitude_m, 0.0),
                       settle_s + periods * 2.0 * math.pi / w, control_hz=loop_hz)
        t = log.time_s - log.time_s[0]
        keep = t >= settle_s
        t = t[keep]
        asked = g * np.tan(amplitude_rad * np.sin(w * t))
        e = np.exp(-1j * w * t)
        out.append(np.sum(log.accel_ned_m_s2[keep, 1] * e) / np.sum(asked * e))
    return np.array(out)


@dataclass(frozen=True)
class HoldResult:
    """Over the hold (after `settle_s`): est_rms_m, est_max_m the estimate about the hold point
    (what the loop achieves); truth_rms_m, truth_max_m the true position about its mean (the
    vehicle's wander: the loop's error plus the estimate's drift); drift_m the estimate's error
    change over the hold (GPS wander through the EKF); tilt_max_deg the largest commanded tilt."""

    est_rms_m: float
    est_max_m: float
    truth_rms_m: float
    truth_max_m: float
    drift_m: float
    tilt_max_deg: float


def fly_hold(design, options: SensorFlightOptions = SensorFlightOptions(), *, duration_s: float = 30.0,
             settle_s: float = 5.0, gains: PositionGains = PositionGains(), limits: PositionLimits = PositionLimits(),
             vehicle: VehicleParams = BRESCIANI, loop_hz: float = 250.0, altitude_m: float = 5.0) -> HoldResult:
    """Hover at `altitude_m` and hold the point the estimate starts at, on the EKF (`options`:
    sensors, wind, seed), for `settle_s` + `duration_s`."""
    o = options
    windy = o.wind_ned_m_s != (0.0, 0.0, 0.0) or o.gust_std_m_s > 0.0
    env = Environment(ground_down_m=0.0, drag_n_s_m=o.drag_n_s_m if o.drag_n_s_m is not None else (0.1 if windy else 0.0),
                      wind=Wind(steady_ned_m_s=o.wind_ned_m_s, gust_std_m_s=o.gust_std_m_s, seed=o.seed))
    plant = Plant(vehicle=vehicle, environment=env, initial=InitialCondition(d_m=-altitude_m), physics_hz=1000.0)
    observer = EkfObserver(plant, o, vehicle)
    ctrl = make_controller(1, design, vehicle, ReferenceLimits(), loop_hz)
    pos = PositionController(vehicle.gravity_m_s2)
    n_sub, dt = substeps_per_period(plant.physics_hz, loop_hz), 1.0 / loop_hz
    hold = None
    est, truth, err, tilts = [], [], [], []
    for k in range(int(round((settle_s + duration_s) * loop_hz))):
        t = plant.truth()
        s = observer(t)
        if hold is None:
            hold = (float(s.pos_ned_m[0]), float(s.pos_ned_m[1]))
            ctrl.reset(s, AttitudeAltitudeSetpoint(altitude_m=altitude_m))
        cmd = pos.update((float(s.pos_ned_m[0]), float(s.pos_ned_m[1])), (float(s.vel_ned_m_s[0]), float(s.vel_ned_m_s[1])),
                         0.0, HorizontalTarget(hold), gains, limits, dt)
        phi, theta = (cmd.phi_rad, cmd.theta_rad) if cmd is not None else (0.0, 0.0)
        out = ctrl.step(s, AttitudeAltitudeSetpoint(phi, theta, 0.0, altitude_m, 0.0))
        plant.set_command(np.asarray(out.rotor_omega_cmd_rad_s, dtype=float))
        if k >= settle_s * loop_hz:
            est.append(s.pos_ned_m[:2] - np.array(hold))
            truth.append(t.pos_ned_m[:2].copy())
            err.append(s.pos_ned_m[:2] - t.pos_ned_m[:2])
            tilts.append(math.degrees(math.acos(min(1.0, math.cos(phi) * math.cos(theta)))))
        plant.step(n_sub)
    est_a, truth_a, err_a = np.array(est), np.array(truth), np.array(err)
    truth_a -= truth_a.mean(axis=0)
    est_r, truth_r = np.linalg.norm(est_a, axis=1), np.linalg.norm(truth_a, axis=1)
    return HoldResult(float(np.sqrt(np.mean(est_r ** 2))), float(est_r.max()), float(np.sqrt(np.mean(truth_r ** 2))),
                      float(truth_r.max()), float(np.linalg.norm(err_a[-1] - err_a[0])), float(max(tilts)))
