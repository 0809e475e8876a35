"""Every topic the flight log can hold: PX4's where PX4 has one (names, fields and types from PX4's
msg/*.msg, so pyulog, PlotJuggler and Flight Review plot them unchanged), and the LPV internals no
other autopilot logs under an `lpv_` prefix. The table is declarative and longer than a module
usually is because it lists PX4's fields one by one; docs/logs.md is generated from it.

Intervals (ms, 0 = every sample) follow PX4's `logged_topics.cpp` for the SITL build, grouped by
SDLOG_PROFILE bit; a topic in several selected groups is logged at the smallest interval.
"""
from __future__ import annotations

import enum
from typing import Any, Sequence

from autopilot.lpv.parameterisation import Parameterisation, params_from_rho_values
from autopilot.lpv.vertex_weights import dominant_vertices
from autopilot.ulog.topic import NAN, Topic, derived, fixed, live, same_time

N_DOMINANT_VERTICES = 4


class LogProfile(enum.IntFlag):
    """SDLOG_PROFILE bits (PX4's numbering); the bits this vehicle has no topics for log nothing."""

    DEFAULT = 1 << 0
    ESTIMATOR_REPLAY = 1 << 1
    THERMAL_CALIBRATION = 1 << 2
    SYSTEM_IDENTIFICATION = 1 << 3
    HIGH_RATE = 1 << 4
    DEBUG = 1 << 5
    SENSOR_COMPARISON = 1 << 6
    VISION_AND_AVOIDANCE = 1 << 7
    RAW_FIFO_GYRO = 1 << 8
    RAW_FIFO_ACCEL = 1 << 9
    MAVLINK_TUNNEL = 1 << 10
    HIGH_RATE_SENSORS = 1 << 11


ALL_PROFILES = int(sum(LogProfile))
_D, _R, _S, _H, _G = (LogProfile.DEFAULT, LogProfile.ESTIMATOR_REPLAY, LogProfile.SYSTEM_IDENTIFICATION,
                      LogProfile.HIGH_RATE, LogProfile.DEBUG)


class TopicId(enum.IntEnum):
    """Index of a topic in TOPICS: the first argument of `Logger.write`."""

    VEHICLE_ATTITUDE = 0
    VEHICLE_ATTITUDE_SETPOINT = 1
    VEHICLE_RATES_SETPOINT = 2
    VEHICLE_ANGULAR_VELOCITY = 3
    VEHICLE_LOCAL_POSITION = 4
    VEHICLE_GLOBAL_POSITION = 5
    SENSOR_COMBINED = 6
    ACTUATOR_MOTORS = 7
    ACTUATOR_OUTPUTS = 8
    VEHICLE_STATUS = 9
    ESTIMATOR_STATUS = 10
    ESTIMATOR_INNOVATIONS = 11
    ESTIMATOR_INNOVATION_TEST_RATIOS = 12
    TRAJECTORY_SETPOINT = 13
    OFFBOARD_CONTROL_MODE = 14
    LPV_SCHEDULE = 15
    LPV_REFERENCE = 16
    LPV_LOOP = 17


def _schedule_vertices(values: Sequence[Any], box: Any) -> tuple:
    """lpv_schedule's derived fields: the dominant vertices of rho (values[0:8]) in `box`
    ((lower, upper) of the design's parameters, from `Logger.start`, optionally with the
    parameterisation's name third: rho is then mapped to the box parameters first); none known:
    index 0xFFFF, weight NaN."""
    k = N_DOMINANT_VERTICES
    if box is None:
        return (0xFFFF,) * k + (NAN,) * k
    params = values[0:8]
    if len(box) > 2:
        params = params_from_rho_values(Parameterisation(box[2]), list(params))
    idx, w = dominant_vertices(params, box[0], box[1], k)
    return tuple(idx) + tuple(w)


def _innovations(name: str, doc: str, intervals: dict[int, int]) -> Topic:
    # PX4's EstimatorInnovations.msg, the subset the EKF fills (the same struct serves
    # estimator_innovations, _variances and _test_ratios; a ratio of a vector is in element 0)
    return Topic(name, (
        live("timestamp", "uint64_t"), same_time(),
        live("gps_hvel", "float", 2, "GNSS horizontal velocity N, E [m/s]"),
        live("gps_vvel", "float", 0, "GNSS vertical velocity [m/s]"),
        live("gps_hpos", "float", 2, "GNSS horizontal position N, E [m]"),
        live("gps_vpos", "float", 0, "GNSS vertical position [m]"),
        live("baro_vpos", "float", 0, "barometric height [m]"),
        live("heading", "float", 0, "heading [rad]"),
        live("mag_field", "float", 3, "magnetic field [Gauss]"),
    ), intervals, doc)


TOPICS: tuple[Topic, ...] = (
    Topic("vehicle_attitude", (
        live("timestamp", "uint64_t"), same_time(),
        live("q", "float", 4, "attitude quaternion w, x, y, z: FRD body relative to NED"),
        fixed("delta_q_reset", "float", 0.0, 4), fixed("quat_reset_counter", "uint8_t", 0),
    ), {_D: 0, _H: 0}, "estimated attitude (PX4 SITL logs it at full rate)"),
    Topic("vehicle_attitude_setpoint", (
        live("timestamp", "uint64_t"),
        live("roll_body", doc="roll setpoint [rad]"), live("pitch_body", doc="pitch setpoint [rad]"),
        live("yaw_body", doc="yaw setpoint [rad]"), live("yaw_sp_move_rate", doc="yaw-rate feed-forward [rad/s]"),
        live("q_d", "float", 4, "attitude setpoint quaternion w, x, y, z"),
        live("thrust_body", "float", 3, "normalised thrust in FRD; z = -mean rotor command (the LPV loop "
                                        "controls altitude, so this is an output, not a demand)"),
        fixed("reset_integral", "bool", False), fixed("fw_control_yaw_wheel", "bool", False),
    ), {_D: 50, _H: 0}, "the setpoint the controller was given (flight mode or offboard)"),
    Topic("vehicle_rates_setpoint", (
        live("timestamp", "uint64_t"),
        live("roll", doc="body-rate feed-forward p [rad/s]"), live("pitch", doc="q [rad/s]"),
        live("yaw", doc="r [rad/s]"), live("thrust_body", "float", 3, "as in vehicle_attitude_setpoint"),
        fixed("reset_integral", "bool", False),
    ), {_D: 20, _H: 0}, "body-rate feed-forward (offboard SET_ATTITUDE_TARGET rates; NaN when masked)"),
    Topic("vehicle_angular_velocity", (
        live("timestamp", "uint64_t"), same_time(),
        live("xyz", "float", 3, "body rates p, q, r in FRD [rad/s]"),
        fixed("xyz_derivative", "float", NAN, 3), fixed("dynamic_range", "float", NAN),
    ), {_D: 10, _S: 0, _H: 0}, "body rates"),
    Topic("vehicle_local_position", (
        live("timestamp", "uint64_t"), same_time(),
        live("xy_valid", "bool"), live("z_valid", "bool"), live("v_xy_valid", "bool"), live("v_z_valid", "bool"),
        live("x", doc="north [m]"), live("y", doc="east [m]"), live("z", doc="down [m] (altitude = -z)"),
        fixed("delta_xy", "float", 0.0, 2), fixed("xy_reset_counter", "uint8_t", 0),
        fixed("delta_z", "float", 0.0), fixed("z_reset_counter", "uint8_t", 0),
        live("vx", doc="north [m/s]"), live("vy", doc="east [m/s]"), live("vz", doc="down [m/s]"),
        live("z_deriv", doc="dz/dt [m/s]"),
        fixed("delta_vxy", "float", 0.0, 2), fixed("vxy_reset_counter", "uint8_t", 0),
        fixed("delta_vz", "float", 0.0), fixed("vz_reset_counter", "uint8_t", 0),
        live("ax", doc="north acceleration [m/s^2] (NaN: not estimated)"), live("ay", doc="east [m/s^2]"),
        live("az", doc="down [m/s^2]"),
        live("heading", doc="yaw [rad]"), fixed("heading_var", "float", NAN), fixed("unaided_heading", "float", NAN),
        fixed("delta_heading", "float", 0.0), fixed("heading_reset_counter", "uint8_t", 0),
        fixed("heading_good_for_control", "bool", True), fixed("tilt_var", "float", NAN),
        live("xy_global", "bool"), live("z_global", "bool"),
        live("ref_timestamp", "uint64_t", doc="when the origin was set [µs]"),
        live("ref_lat", "double", doc="origin latitude [deg]"), live("ref_lon", "double", doc="origin longitude [deg]"),
        live("ref_alt", doc="origin altitude AMSL [m]"),
        fixed("dist_bottom", "float", NAN), fixed("dist_bottom_var", "float", NAN),
        fixed("dist_bottom_valid", "bool", False), fixed("dist_bottom_sensor_bitfield", "uint8_t", 0),
        live("eph", doc="1-sigma horizontal position [m]"), live("epv", doc="1-sigma vertical position [m]"),
        fixed("evh", "float", NAN), fixed("evv", "float", NAN), fixed("dead_reckoning", "bool", False),
        fixed("vxy_max", "float", 0.0), fixed("vz_max", "float", 0.0),
        fixed("hagl_min", "float", 0.0), fixed("hagl_max", "float", 0.0),
    ), {_D: 0}, "position and velocity in the local NED frame, origin = home"),
    Topic("vehicle_global_position", (
        live("timestamp", "uint64_t"), same_time(),
        live("lat", "double", doc="[deg]"), live("lon", "double", doc="[deg]"), live("alt", doc="AMSL [m]"),
        fixed("alt_ellipsoid", "float", NAN),
        live("lat_lon_valid", "bool"), live("alt_valid", "bool"), fixed("alt_ellipsoid_valid", "bool", False),
        fixed("delta_alt", "float", 0.0), fixed("delta_terrain", "float", 0.0),
        fixed("lat_lon_reset_counter", "uint8_t", 0), fixed("alt_reset_counter", "uint8_t", 0),
        fixed("terrain_reset_counter", "uint8_t", 0),
        live("eph", doc="[m]"), live("epv", doc="[m]"),
        fixed("terrain_alt", "float", NAN), fixed("terrain_alt_valid", "bool", False),
        fixed("dead_reckoning", "bool", False),
    ), {_D: 0}, "WGS84 position"),
    Topic("sensor_combined", (
        live("timestamp", "uint64_t"),
        live("gyro_rad", "float", 3, "gyro FRD [rad/s]"),
        live("gyro_integral_dt", "uint32_t", doc="IMU sample period [µs]"),
        fixed("accelerometer_timestamp_relative", "int32_t", 0),
        live("accelerometer_m_s2", "float", 3, "specific force FRD [m/s^2]"),
        live("accelerometer_integral_dt", "uint32_t", doc="[µs]"),
        fixed("accelerometer_clipping", "uint8_t", 0), fixed("gyro_clipping", "uint8_t", 0),
        fixed("accel_calibration_count", "uint8_t", 0), fixed("gyro_calibration_count", "uint8_t", 0),
    ), {_D: 0, _R: 0, _S: 0, _H: 0}, "IMU samples (HIL_SENSOR)"),
    Topic("actuator_motors", (
        live("timestamp", "uint64_t"), same_time(), fixed("reversible_flags", "uint16_t", 0),
        live("control", "float", 12, "motor commands 0..1 (rotor speed / OMEGA_MAX); 4..11 NaN"),
    ), {_D: 100, _S: 0, _H: 0}, "normalised motor commands (HIL_ACTUATOR_CONTROLS)"),
    Topic("actuator_outputs", (
        live("timestamp", "uint64_t"),
        live("noutputs", "uint32_t", doc="valid outputs (4)"),
        live("output", "float", 16, "rotor speed commands [rad/s] (natural units); 4..15 0"),
    ), {_D: 100, _S: 0}, "rotor speed commands"),
    Topic("vehicle_status", (
        live("timestamp", "uint64_t"),
        live("armed_time", "uint64_t", doc="[µs], 0 while disarmed"), live("takeoff_time", "uint64_t", doc="[µs]"),
        live("arming_state", "uint8_t", doc="1 disarmed, 2 armed"),
        live("latest_arming_reason", "uint8_t"), live("latest_disarming_reason", "uint8_t"),
        live("nav_state_timestamp", "uint64_t", doc="when nav_state was entered [µs]"),
        live("nav_state_user_intention", "uint8_t"), live("nav_state", "uint8_t", doc="PX4 NAVIGATION_STATE_*"),
        fixed("executor_in_charge", "uint8_t", 0),
        fixed("valid_nav_states_mask", "uint32_t", 0), fixed("can_set_nav_states_mask", "uint32_t", 0),
        fixed("failure_detector_status", "uint16_t", 0), fixed("hil_state", "uint8_t", 1),
        fixed("vehicle_type", "uint8_t", 1, doc="rotary wing"),
        live("failsafe", "bool"), fixed("failsafe_and_user_took_over", "bool", False),
        fixed("failsafe_defer_state", "uint8_t", 0), fixed("emergency_declared", "bool", False),
        fixed("gcs_connection_lost", "bool", False), fixed("gcs_connection_lost_counter", "uint8_t", 0),
        fixed("high_latency_data_link_lost", "bool", False),
        fixed("is_vtol", "bool", False), fixed("is_vtol_tailsitter", "bool", False),
        fixed("in_transition_mode", "bool", False), fixed("in_transition_to_fw", "bool", False),
        fixed("system_type", "uint8_t", 2, doc="MAV_TYPE_QUADROTOR"),
        live("system_id", "uint8_t"), live("component_id", "uint8_t"),
        fixed("safety_button_available", "bool", False), fixed("safety_off", "bool", True),
        fixed("power_input_valid", "bool", True), fixed("usb_connected", "bool", False),
        fixed("open_drone_id_system_present", "bool", False), fixed("open_drone_id_system_healthy", "bool", False),
        fixed("parachute_system_present", "bool", False), fixed("parachute_system_healthy", "bool", False),
        fixed("avoidance_system_required", "bool", False), fixed("avoidance_system_valid", "bool", False),
        fixed("rc_calibration_in_progress", "bool", False), fixed("calibration_enabled", "bool", False),
        live("pre_flight_checks_pass", "bool"),
    ), {_D: 200, _R: 0}, "arming and mode (write it every step or on change)"),
    Topic("estimator_status", (
        live("timestamp", "uint64_t"), same_time(),
        fixed("filter_fault_flags", "uint32_t", 0),
        live("pos_horiz_accuracy", doc="1-sigma [m]"), live("pos_vert_accuracy", doc="1-sigma [m]"),
        live("hdg_test_ratio", doc="heading (magnetometer) innovation test ratio"),
        live("vel_test_ratio"), live("pos_test_ratio"), live("hgt_test_ratio"),
        live("solution_status_flags", "uint16_t", doc="ESTIMATOR_STATUS flags (bits 0..11 as MAVLink)"),
        fixed("reset_count_vel_ne", "uint8_t", 0), fixed("reset_count_vel_d", "uint8_t", 0),
        fixed("reset_count_pos_ne", "uint8_t", 0), fixed("reset_count_pod_d", "uint8_t", 0),
        fixed("reset_count_quat", "uint8_t", 0),
    ), {_D: 200, _R: 0}, "EKF health: a subset of PX4's EstimatorStatus.msg"),
    _innovations("estimator_innovations", "EKF innovations: a subset of PX4's EstimatorInnovations.msg",
                 {_D: 500, _R: 0}),
    _innovations("estimator_innovation_test_ratios",
                 "innovation test ratios (innovation^2 / (gate^2 variance)), same fields", {_D: 500, _R: 0}),
    Topic("trajectory_setpoint", (
        live("timestamp", "uint64_t"),
        live("position", "float", 3, "NED [m], NaN: not controlled"),
        live("velocity", "float", 3, "NED [m/s]"), live("acceleration", "float", 3, "NED [m/s^2]"),
        fixed("jerk", "float", NAN, 3),
        live("yaw", doc="[rad]"), live("yawspeed", doc="[rad/s]"),
    ), {_D: 200, _H: 0}, "offboard SET_POSITION_TARGET_LOCAL_NED as received"),
    Topic("offboard_control_mode", (
        live("timestamp", "uint64_t"),
        live("position", "bool"), live("velocity", "bool"), live("acceleration", "bool"),
        live("attitude", "bool"), live("body_rate", "bool"),
        fixed("thrust_and_torque", "bool", False), fixed("direct_actuator", "bool", False),
    ), {_D: 100}, "which offboard setpoint kinds are in use"),
    Topic("lpv_schedule", (
        live("timestamp", "uint64_t"),
        live("rho", "float", 8, "scheduling vector (O1..O4 [rad/s], cos(phi)cos(theta), phi', theta', "
                                "psi' [rad/s]), before clipping to the box"),
        live("outside_box", "bool", doc="rho left the design box this step (the LMI guarantee was left)"),
        live("gain_norm", doc="||K(rho)||_F, Frobenius norm of the scheduled gain"),
        derived("vertex_index", "uint16_t", N_DOMINANT_VERTICES,
                "the vertices with the largest weights pi_i(rho), largest first (bit j: parameter j at its upper bound)"),
        derived("vertex_weight", "float", N_DOMINANT_VERTICES, "their weights pi_i(rho)"),
    ), {_D: 0, _H: 0, _G: 0}, "LPV gain scheduling", derive=_schedule_vertices),
    Topic("lpv_reference", (
        live("timestamp", "uint64_t"),
        live("scheme", "uint8_t", doc="LPV_SCHEME (1..3)"),
        live("x_ref", "float", 12, "augmented reference [z', z, phi', phi, theta', theta, psi', psi, xu1..xu4] "
                                   "(altitude up [m, m/s], angles [rad, rad/s], prefilter [rad/s])"),
        live("x", "float", 12, "augmented state the loop measured, same order"),
        live("error", "float", 12, "the error the feedback acted on (scheme 1: x - x_ref; 2, 3: plant - model)"),
        live("w_rad_s", "float", 4, "prefilter input w = u_ref + K(rho) e [rad/s]"),
    ), {_D: 0, _H: 0, _G: 0}, "the scheme's reference and error signals"),
    Topic("lpv_loop", (
        live("timestamp", "uint64_t"),
        live("compute_us", doc="control step compute time [µs]"),
        live("period_us", doc="time since the previous step, vehicle time [µs]"),
        live("jitter_us", doc="period - nominal period [µs]"),
        live("overruns", "uint32_t", doc="deadline overruns so far"),
    ), {_D: 100, _G: 0}, "control loop timing"),
)

if [t.name for t in TOPICS] != [i.name.lower() for i in TopicId]:  # pragma: no cover - table error
    raise ValueError("TopicId and TOPICS disagree")
BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}
