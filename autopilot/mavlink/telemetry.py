"""Telemetry message builders: one function per streamed message, from a `TelemetryFrame`.

The frame is a snapshot the vehicle shell fills once per service tick; builders are pure.
DEBUG_FLOAT_ARRAY "LPV" layout (array_id 1) and NAMED_VALUE_FLOAT names are listed in
`LPV_DEBUG_LAYOUT` / `NAMED_VALUES` and in docs/mavlink.md.
(Past 300 lines: one small builder per streamed message, and they share the frame.)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.battery import BatteryStatus, ChargeState
from autopilot.commander.types import LandedState, SystemStatus
from autopilot.estimation.interface import EstimatorHealth
from autopilot.estimation.samples import GpsSample
from autopilot.timing.meter import LoopStats
from px4.modes import FlightMode
from quadrotor.frames import GeodeticOrigin, euler_zyx_from_quat
from quadrotor.state import VehicleState

UINT16_MAX = 65535


@dataclass(frozen=True)
class TelemetryFrame:
    time_us: int  # vehicle time since boot
    unix_time_us: int
    armed: bool
    mode: FlightMode
    system_status: SystemStatus
    landed_state: LandedState
    state: VehicleState | None
    origin: GeodeticOrigin | None
    imu: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], float] | None  # accel, gyro, mag, baro alt
    attitude_target_q: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    attitude_target_rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_target_thrust: float = 0.5
    attitude_target_mask: int = 0
    rotor_cmd_norm: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    rotor_cmd_rad_s: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    rho: tuple[float, ...] = (0.0,) * 8
    rho_outside_box: bool = False
    rho_outside_fraction: float = 0.0
    x_ref: tuple[float, ...] = (0.0,) * 12
    loop: LoopStats = field(default_factory=LoopStats)
    bad_frames: int = 0
    rejected_inputs: int = 0
    sensors_healthy: bool = False
    control_healthy: bool = False
    estimator: EstimatorHealth | None = None
    gps: GpsSample | None = None  # the last HIL_GPS
    prearm_ok: bool = False  # every pre-arm check passes
    battery: BatteryStatus = field(default_factory=BatteryStatus)
    home_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # home in the local frame (DO_SET_HOME moves it)


Builder = Callable[[TelemetryFrame], "list[mavlink.MAVLink_message]"]


def _boot_ms(f: TelemetryFrame) -> int:
    return int(f.time_us // 1000) & 0xFFFFFFFF


def _state_ms(f: TelemetryFrame) -> int:
    """The estimate's own time [ms] (the messages that report it are stamped with it, as PX4 does:
    vehicle time may already be a sample ahead of the estimate)."""
    return int(f.state.time_us // 1000) & 0xFFFFFFFF


def heartbeat(f: TelemetryFrame) -> list:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if f.armed else 0)
    return [mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, f.mode.custom_mode, int(f.system_status), 3)]


_SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE)
_CONTROL = (mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)


_GPS = mavlink.MAV_SYS_STATUS_SENSOR_GPS
_BATTERY = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY


def sys_status(f: TelemetryFrame) -> list:
    """SYS_STATUS as PX4 fills it and MAVSDK / QGroundControl read it: sensors present, enabled and
    healthy (the IMU, magnetometer and barometer while plant data arrives; GPS while the estimator
    uses it for a global position; the battery while readings arrive and it is above its critical
    level), the control bits, the pre-arm bit when every check passes, and the battery's voltage,
    current and charge left."""
    b = f.battery
    present = _SENSORS | _GPS | _CONTROL | mavlink.MAV_SYS_STATUS_PREARM_CHECK | (_BATTERY if b.time_us else 0)
    gps_ok = f.estimator is not None and f.estimator.global_position_ok
    health = (_SENSORS if f.sensors_healthy else 0) | (_GPS if f.sensors_healthy and gps_ok else 0)
    health |= _CONTROL if f.control_healthy else 0
    health |= _BATTERY if b.healthy and b.state < ChargeState.CRITICAL else 0
    if f.sensors_healthy and f.control_healthy and f.prearm_ok:
        health |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
    enabled = present if f.armed else (_SENSORS | _GPS | mavlink.MAV_SYS_STATUS_PREARM_CHECK | (present & _BATTERY))
    errors = min(f.bad_frames, UINT16_MAX)
    volts_mv, amps_ca, remaining = _battery_fields(b)
    return [mavlink.MAVLink_sys_status_message(
        present, enabled, health, min(f.loop.load_permille, 1000), volts_mv, amps_ca, remaining, 0, errors,
        min(f.rejected_inputs, UINT16_MAX), 0, 0, 0)]


def _battery_fields(b: BatteryStatus) -> tuple[int, int, int]:
    """(voltage mV, current cA, remaining %) with MAVLink's unknowns (UINT16_MAX, -1, -1)."""
    if not b.healthy:
        return UINT16_MAX, -1, -1
    volts = min(int(round(b.voltage_v * 1000)), UINT16_MAX - 1)
    amps = int(round(b.current_a * 100)) if math.isfinite(b.current_a) and b.current_a >= 0 else -1
    return volts, min(amps, 32767), int(round(b.remaining * 100))


def battery_status(f: TelemetryFrame) -> list:
    """BATTERY_STATUS as PX4 sends it: cell voltages (the pack's voltage split over BAT1_N_CELLS),
    current, charge drawn, remaining and the warning level."""
    b = f.battery
    if not b.healthy:
        return []
    volts_mv, amps_ca, remaining = _battery_fields(b)
    n = max(min(b.cells, 10), 1)
    cell_mv = min(int(round(volts_mv / n)), UINT16_MAX - 1)
    consumed = int(round(b.consumed_mah)) if math.isfinite(b.consumed_mah) and b.consumed_mah >= 0 else -1
    return [mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767,
        [cell_mv] * n + [UINT16_MAX] * (10 - n), amps_ca, consumed, -1, remaining, 0, int(b.state))]


def gps_raw_int(f: TelemetryFrame) -> list:
    """GPS_RAW_INT from the last HIL_GPS the plant sent (the receiver's own solution)."""
    g = f.gps
    if g is None:
        return []
    vn, ve, vd = g.vel_ned_m_s if g.vel_ned_m_s is not None else (0.0, 0.0, 0.0)
    speed = math.hypot(vn, ve)
    cog = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100)) % 36000 if speed > 0.05 else UINT16_MAX

    def cm(v: float) -> int:
        return UINT16_MAX if not math.isfinite(v) else min(int(round(v * 100)), UINT16_MAX - 1)

    return [mavlink.MAVLink_gps_raw_int_message(
        g.time_us, min(max(int(g.fix_type), 0), 8), int(round(g.lat_deg * 1e7)), int(round(g.lon_deg * 1e7)),
        int(round(g.alt_amsl_m * 1000)), cm(g.eph_m), cm(g.epv_m), cm(speed), cog, min(max(g.satellites, 0), 255))]


def extended_sys_state(f: TelemetryFrame) -> list:
    return [mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, int(f.landed_state))]


def _euler(f: TelemetryFrame) -> tuple[float, float, float]:
    return euler_zyx_from_quat(f.state.q_ned_frd) if f.state is not None else (0.0, 0.0, 0.0)


def attitude(f: TelemetryFrame) -> list:
    if f.state is None:
        return []
    phi, theta, psi = _euler(f)
    p, q, r = (float(v) for v in f.state.omega_frd_rad_s)
    return [mavlink.MAVLink_attitude_message(_state_ms(f), phi, theta, psi, p, q, r)]


def attitude_quaternion(f: TelemetryFrame) -> list:
    if f.state is None:
        return []
    w, x, y, z = (float(v) for v in f.state.q_ned_frd)
    p, q, r = (float(v) for v in f.state.omega_frd_rad_s)
    return [mavlink.MAVLink_attitude_quaternion_message(_state_ms(f), w, x, y, z, p, q, r, [0.0] * 4)]


def attitude_target(f: TelemetryFrame) -> list:
    return [mavlink.MAVLink_attitude_target_message(
        _boot_ms(f), f.attitude_target_mask, list(f.attitude_target_q), *f.attitude_target_rates,
        f.attitude_target_thrust)]


def local_position_ned(f: TelemetryFrame) -> list:
    if f.state is None:
        return []
    x, y, z = (float(v) for v in f.state.pos_ned_m)
    vx, vy, vz = (float(v) for v in f.state.vel_ned_m_s)
    return [mavlink.MAVLink_local_position_ned_message(_state_ms(f), x, y, z, vx, vy, vz)]


def global_position_int(f: TelemetryFrame) -> list:
    if f.state is None or f.origin is None:
        return []
    lat, lon, alt = f.origin.to_geodetic(f.state.pos_ned_m)
    v = f.state.vel_ned_m_s
    hdg = int(round(math.degrees(_euler(f)[2]) % 360.0 * 100)) % 36000
    return [mavlink.MAVLink_global_position_int_message(
        _state_ms(f), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
        int(round(-float(f.state.pos_ned_m[2]) * 1000)), *(int(np.clip(round(c * 100), -32768, 32767)) for c in v), hdg)]


def home_position(f: TelemetryFrame) -> list:
    """HOME_POSITION: home (the local frame's origin unless DO_SET_HOME moved it), geodetic and local."""
    if f.origin is None:
        return []
    lat, lon, alt = f.origin.to_geodetic(f.home_ned_m)
    x, y, z = (float(v) for v in f.home_ned_m)
    return [mavlink.MAVLink_home_position_message(
        int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
        x, y, z, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, f.time_us)]


def highres_imu(f: TelemetryFrame) -> list:
    if f.imu is None:
        return []
    a, g, m, pressure_alt_m = f.imu
    return [mavlink.MAVLink_highres_imu_message(
        f.time_us, *map(float, a), *map(float, g), *map(float, m), 0.0, 0.0, float(pressure_alt_m), 0.0,
        0x1FF | 0x800, 0)]


def servo_output_raw(f: TelemetryFrame) -> list:
    pwm = [int(1000 + 1000 * float(np.clip(u, 0, 1))) if f.armed else 900 for u in f.rotor_cmd_norm]
    return [mavlink.MAVLink_servo_output_raw_message(int(f.time_us) & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0)]


def actuator_output_status(f: TelemetryFrame) -> list:
    values = [float(u) for u in f.rotor_cmd_norm] + [0.0] * 28
    return [mavlink.MAVLink_actuator_output_status_message(f.time_us, 0b1111, values)]


def timesync(f: TelemetryFrame) -> list:
    return [mavlink.MAVLink_timesync_message(0, f.time_us * 1000)]


def system_time(f: TelemetryFrame) -> list:
    return [mavlink.MAVLink_system_time_message(f.unix_time_us, _boot_ms(f))]


def vfr_hud(f: TelemetryFrame) -> list:
    if f.state is None:
        return []
    v = f.state.vel_ned_m_s
    ground = float(math.hypot(v[0], v[1]))
    hdg = int(round(math.degrees(_euler(f)[2]) % 360.0)) % 360
    throttle = int(round(100 * float(np.mean(f.rotor_cmd_norm)))) if f.armed else 0
    return [mavlink.MAVLink_vfr_hud_message(0.0, ground, hdg, throttle, -float(f.state.pos_ned_m[2]), -float(v[2]))]


LPV_DEBUG_ARRAY_ID = 1
LPV_DEBUG_LAYOUT: tuple[str, ...] = (
    "rho[0] omega1 [rad/s]", "rho[1] omega2 [rad/s]", "rho[2] omega3 [rad/s]", "rho[3] omega4 [rad/s]",
    "rho[4] cos(phi)cos(theta)", "rho[5] phi_dot [rad/s]", "rho[6] theta_dot [rad/s]", "rho[7] psi_dot [rad/s]",
    "rho outside the design box this step (0/1)", "fraction of armed steps with rho outside the box",
    "measured loop rate [Hz, vehicle time]", "largest period jitter [us]", "deadline overruns (real time)",
    "mean step compute time [us]", "largest step compute time [us]", "control steps",
    "rotor 1 command [rad/s]", "rotor 2 command [rad/s]", "rotor 3 command [rad/s]", "rotor 4 command [rad/s]",
    *(f"x_ref[{i}]" for i in range(12)),
    "bad frames received", "rejected or sanitised inputs",
    "deadline slots skipped by overruns (real time)",
)


def estimator_status(f: TelemetryFrame) -> list:
    """ESTIMATOR_STATUS: PX4's flags, test ratios and accuracies from the estimator's health."""
    h = f.estimator
    if h is None:
        return []

    def fin(v: float) -> float:
        return float(v) if math.isfinite(v) else 0.0

    return [mavlink.MAVLink_estimator_status_message(
        f.time_us, int(h.flags), fin(h.vel_ratio), fin(h.pos_horiz_ratio), fin(h.pos_vert_ratio), fin(h.mag_ratio),
        0.0, 0.0, fin(h.pos_horiz_accuracy_m), fin(h.pos_vert_accuracy_m))]


# The estimator's latest innovations, as NAMED_VALUE_FLOAT (name -> EstimatorHealth innovation key)
EKF_INNOVATIONS: dict[str, str] = {
    "EKF_VN": "gps_hvel[0]", "EKF_VE": "gps_hvel[1]", "EKF_VD": "gps_vvel", "EKF_PN": "gps_hpos[0]",
    "EKF_PE": "gps_hpos[1]", "EKF_HGT": "baro_vpos", "EKF_HDG": "heading",
}


def debug_float_array(f: TelemetryFrame) -> list:
    L = f.loop
    data = [*f.rho, float(f.rho_outside_box), f.rho_outside_fraction, L.rate_hz, L.period_jitter_max_us,
            float(L.overruns), L.compute_mean_us, L.compute_max_us, float(L.steps), *f.rotor_cmd_rad_s,
            *f.x_ref, float(f.bad_frames), float(f.rejected_inputs), float(L.missed_slots)]
    assert len(data) == len(LPV_DEBUG_LAYOUT)
    data = [float(x) if math.isfinite(x) else 0.0 for x in data] + [0.0] * (58 - len(data))
    return [mavlink.MAVLink_debug_float_array_message(f.time_us, b"LPV", LPV_DEBUG_ARRAY_ID, data)]


NAMED_VALUES: dict[str, str] = {
    "LPV_RHO_OUT": "1 when rho is outside the design box this step",
    "LPV_LOOP_HZ": "measured control loop rate [Hz, vehicle time]",
    "LPV_OVERRUN": "deadline overruns (real-time mode)",
    "LPV_PER50": "loop period p50 [us] (real-time mode, docs/timing.md)",
    "LPV_JIT99": "loop |period jitter| p99 [us] (real-time mode)",
    "LPV_JITMAX": "loop |period jitter| max [us] over the stats window (real-time mode)",
    "LPV_CMP99": "control step compute time p99 [us] (real-time mode)",
    **{name: f"estimator innovation {key} (latest; m, m/s or rad)" for name, key in EKF_INNOVATIONS.items()},
}


def named_value_float(f: TelemetryFrame) -> list:
    ms = _boot_ms(f)
    L = f.loop
    values = [float(f.rho_outside_box), L.rate_hz, float(L.overruns), L.period_p50_us, L.jitter_p99_us,
              L.period_jitter_max_us, L.compute_p99_us]
    innov = dict(f.estimator.innovations) if f.estimator is not None else {}
    values += [float(innov.get(key, 0.0)) for key in EKF_INNOVATIONS.values()]
    return [mavlink.MAVLink_named_value_float_message(ms, name.encode(), v if math.isfinite(v) else 0.0)
            for name, v in zip(NAMED_VALUES, values)]


BUILDERS: dict[str, Builder] = {
    "HEARTBEAT": heartbeat,
    "SYS_STATUS": sys_status,
    "EXTENDED_SYS_STATE": extended_sys_state,
    "ATTITUDE": attitude,
    "ATTITUDE_QUATERNION": attitude_quaternion,
    "ATTITUDE_TARGET": attitude_target,
    "LOCAL_POSITION_NED": local_position_ned,
    "GLOBAL_POSITION_INT": global_position_int,
    "HOME_POSITION": home_position,
    "HIGHRES_IMU": highres_imu,
    "SERVO_OUTPUT_RAW": servo_output_raw,
    "ACTUATOR_OUTPUT_STATUS": actuator_output_status,
    "TIMESYNC": timesync,
    "SYSTEM_TIME": system_time,
    "VFR_HUD": vfr_hud,
    "ESTIMATOR_STATUS": estimator_status,
    "GPS_RAW_INT": gps_raw_int,
    "BATTERY_STATUS": battery_status,
    "DEBUG_FLOAT_ARRAY": debug_float_array,
    "NAMED_VALUE_FLOAT": named_value_float,
}


def statustext(severity: int, text: str) -> mavlink.MAVLink_statustext_message:
    return mavlink.MAVLink_statustext_message(int(severity), text.encode("ascii", "replace")[:50], 0, 0)


# Capabilities announced in AUTOPILOT_VERSION (no MAVLink FTP: FILE_TRANSFER_PROTOCOL gets a NAK;
# QGroundControl's plan view needs MISSION_INT and the fence and rally bits).
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
FLIGHT_SW_VERSION = (1 << 24) | (14 << 16) | (0 << 8) | 0xFF  # reported as PX4 v1.14.0 (official)


def autopilot_version(sysid: int) -> mavlink.MAVLink_autopilot_version_message:
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 1, b"lpvquad\0", b"\0" * 8, b"\0" * 8, 0, 0,
        0x4C50560000000000 | sysid, [0] * 18)

