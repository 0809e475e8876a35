"""The vehicle's values as the logger's samples: one pure function per topic, returning the flat
tuple of live values `Logger.write` takes (order: `Topic.live_names`). Conversions only (frames,
units, PX4 enumerations); nothing is computed that the vehicle does not have. NaN marks a value
this vehicle does not produce.

    logger.write(TopicId.VEHICLE_ATTITUDE, now_us, vehicle_topics.attitude(state))
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from px4.modes import FlightMode
from px4.wire import ParamType
from quadrotor.frames import GeodeticOrigin
from quadrotor.state import VehicleState

from autopilot.ulog.registry import TOPICS, TopicId

NAN = math.nan

# PX4 vehicle_status.nav_state (NAVIGATION_STATE_*) for each flight mode
NAV_STATE: dict[FlightMode, int] = {
    FlightMode.MANUAL: 0, FlightMode.ALTCTL: 1, FlightMode.POSCTL: 2, FlightMode.AUTO_MISSION: 3,
    FlightMode.AUTO_LOITER: 4, FlightMode.AUTO_RTL: 5, FlightMode.ACRO: 10, FlightMode.OFFBOARD: 14,
    FlightMode.STABILIZED: 15, FlightMode.AUTO_TAKEOFF: 17, FlightMode.AUTO_LAND: 18,
}
ARMING_STATE_DISARMED, ARMING_STATE_ARMED = 1, 2


def _f(v) -> list[float]:
    """Python floats of a small vector (a float ndarray converts in one call)."""
    if isinstance(v, np.ndarray) and v.dtype == np.float64:
        return v.tolist()
    return [float(x) for x in (v.tolist() if hasattr(v, "tolist") else v)]


def by_name(topic: TopicId, values: Mapping[str, float], default: float = NAN) -> tuple:
    """A sample of `topic` from {flattened field name: value} (`gps_hvel[0]`, `baro_vpos`); names
    not given take `default`. For topics whose values come as a mapping (EKF innovations)."""
    if not values:
        return (default,) * TOPICS[topic].n_live
    return tuple([values.get(n, default) for n in TOPICS[topic].live_names])


def attitude(state: VehicleState) -> tuple:
    return tuple(_f(state.q_ned_frd))


def attitude_setpoint(phi_rad: float, theta_rad: float, psi_rad: float, q_d: Sequence[float],
                      yaw_rate_ff_rad_s: float = 0.0, collective: float = NAN) -> tuple:
    """collective: mean normalised rotor command 0..1 (thrust_body z = -collective, PX4's sign)."""
    return (float(phi_rad), float(theta_rad), float(psi_rad), float(yaw_rate_ff_rad_s), *_f(q_d),
            0.0, 0.0, -float(collective))


def rates_setpoint(body_rates_rad_s: Sequence[float] | None, collective: float = NAN) -> tuple:
    p, q, r = _f(body_rates_rad_s) if body_rates_rad_s is not None else (NAN, NAN, NAN)
    return (p, q, r, 0.0, 0.0, -float(collective))


def angular_velocity(state: VehicleState) -> tuple:
    return tuple(_f(state.omega_frd_rad_s))


def local_position(state: VehicleState, origin: GeodeticOrigin | None = None, origin_time_us: int = 0,
                   accel_ned_m_s2: Sequence[float] | None = None, eph_m: float = NAN, epv_m: float = NAN,
                   valid: bool = True) -> tuple:
    x, y, z = _f(state.pos_ned_m)
    vx, vy, vz = _f(state.vel_ned_m_s)
    ax, ay, az = _f(accel_ned_m_s2) if accel_ned_m_s2 is not None else (NAN, NAN, NAN)
    w, qx, qy, qz = _f(state.q_ned_frd)
    heading = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))  # ZYX yaw
    has_origin = origin is not None
    lat, lon, alt = (origin.lat_deg, origin.lon_deg, origin.alt_amsl_m) if has_origin else (NAN, NAN, NAN)
    return (valid, valid, valid, valid, x, y, z, vx, vy, vz, vz, ax, ay, az, heading,
            has_origin, has_origin, int(origin_time_us) if has_origin else 0, lat, lon, float(alt),
            float(eph_m), float(epv_m))


def global_position(state: VehicleState, origin: GeodeticOrigin, eph_m: float = NAN, epv_m: float = NAN,
                    valid: bool = True) -> tuple:
    lat, lon, alt = origin.to_geodetic(state.pos_ned_m)
    return (lat, lon, alt, valid, valid, float(eph_m), float(epv_m))


def sensor_combined(gyro_rad_s: Sequence[float], accel_m_s2: Sequence[float], sample_period_us: int) -> tuple:
    dt = int(sample_period_us) if sample_period_us > 0 else 0
    return (*_f(gyro_rad_s), dt, *_f(accel_m_s2), dt)


_NAN8 = [NAN] * 8
_ZERO12 = [0.0] * 12


def actuator_motors(controls: Sequence[float]) -> tuple:
    """controls: the 4 normalised rotor commands (motors 5..12 are NaN: not present)."""
    c = _f(controls)
    return tuple(c + _NAN8 if len(c) == 4 else c + [NAN] * (12 - len(c)))


def actuator_outputs(rotor_cmd_rad_s: Sequence[float]) -> tuple:
    o = _f(rotor_cmd_rad_s)
    return (len(o), *o, *(_ZERO12 if len(o) == 4 else [0.0] * (16 - len(o))))


def vehicle_status(armed: bool, mode: FlightMode, mode_since_us: int, armed_time_us: int = 0,
                   takeoff_time_us: int = 0, failsafe: bool = False, preflight_ok: bool = True,
                   system_id: int = 1, component_id: int = 1, arming_reason: int = 0,
                   disarming_reason: int = 0) -> tuple:
    nav = NAV_STATE.get(mode, 0)
    return (int(armed_time_us) if armed else 0, int(takeoff_time_us),
            ARMING_STATE_ARMED if armed else ARMING_STATE_DISARMED, int(arming_reason), int(disarming_reason),
            int(mode_since_us), nav, nav, bool(failsafe), int(system_id), int(component_id), bool(preflight_ok))


def estimator_status(health) -> tuple:
    """From `autopilot.estimation.interface.EstimatorHealth` (flags = ESTIMATOR_STATUS flags)."""
    return (float(health.pos_horiz_accuracy_m), float(health.pos_vert_accuracy_m), float(health.mag_ratio),
            float(health.vel_ratio), float(health.pos_horiz_ratio), float(health.pos_vert_ratio),
            int(health.flags) & 0xFFFF)


_NAN3 = (NAN, NAN, NAN)


def trajectory_setpoint(position_ned_m: Sequence[float] = _NAN3, velocity_ned_m_s: Sequence[float] = _NAN3,
                        acceleration_ned_m_s2: Sequence[float] = _NAN3, yaw_rad: float = NAN,
                        yawspeed_rad_s: float = NAN) -> tuple:
    return (*position_ned_m, *velocity_ned_m_s, *acceleration_ned_m_s2, float(yaw_rad), float(yawspeed_rad_s))


def offboard_control_mode(position: bool, velocity: bool, acceleration: bool, attitude: bool,
                          body_rate: bool) -> tuple:
    return (bool(position), bool(velocity), bool(acceleration), bool(attitude), bool(body_rate))


def lpv_schedule(rho: Sequence[float], outside_box: bool, gain_norm: float = NAN) -> tuple:
    """gain_norm: ||K(rho)||_F; the dominant vertices are derived by the writer from rho."""
    return (*_f(rho), bool(outside_box), float(gain_norm))


def lpv_reference(scheme: int, x_ref: Sequence[float], x: Sequence[float], error: Sequence[float],
                  w_rad_s: Sequence[float]) -> tuple:
    """The arrays are copied now (the controller may reuse its buffers)."""
    return (int(scheme), *_f(x_ref), *_f(x), *_f(error), *_f(w_rad_s))


def lpv_loop(compute_us: float, period_us: float, nominal_period_us: float, overruns: int) -> tuple:
    return (float(compute_us), float(period_us), float(period_us) - float(nominal_period_us), int(overruns))


def param_value(spec, value: float) -> int | float:
    """A parameter as ULog stores it: INT32 as int (`int32_t`), REAL32 as float (`float`)."""
    return int(round(value)) if int(spec.type) == int(ParamType.INT32) else float(value)


def param_values(specs, value_of) -> tuple[tuple[str, int | float], ...]:
    """Every parameter for `Logger.start(params=...)`: `param_values(store.specs, store.__getitem__)`."""
    return tuple((s.name, param_value(s, value_of(s.name))) for s in specs)
