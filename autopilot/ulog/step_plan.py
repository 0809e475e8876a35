"""Everything a control step logs, in one `Logger.write_step` call:

    logger.write_step(now_us, CONTROL_STEP_PLAN, state, setpoint, output, imu, health,
                      compute_us, period_us, context)

The arguments are references to what the step already has (no copies, no conversions): the
VehicleState, the AttitudeAltitudeSetpoint and the ControlOutput (None while disarmed) of the
step, its ImuSample and EstimatorHealth (or None), the loop timing, and a `StepContext` with
what changes seldom (arming, mode, home, ids), which the vehicle rebuilds only when one of those
changes. The writer thread turns them into samples with `CONTROL_STEP_PLAN`, one builder per
topic (`autopilot.ulog.vehicle_topics`); a builder returning None logs nothing for that step (no
ControlOutput while disarmed, no IMU sample, no home). These builders are the reference; the
logger encodes with the plan's fast builders (`autopilot.ulog.fast_step`), byte for byte the same.

When ControlOutput carries `gain_norm` (||K(rho)||_F), `x_aug` (the augmented state, 12) and
`error` (the feedback's error, 12), they are logged; until then the gain norm is NaN, x is the
design state of the VehicleState plus the rotor commands (u = xu), and error = x - x_ref.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple

from autopilot.ulog import vehicle_topics as vt
from autopilot.ulog.fast_step import CONTROL_STEP_FAST, StepPlan, state_floats
from autopilot.ulog.registry import TopicId
from px4.modes import FlightMode
from quadrotor.frames import quat_from_euler_zyx


class StepContext(NamedTuple):
    """What a step's log needs beyond its own values; rebuild it when something here changes.

    armed, mode, mode_since_us, armed_since_us : commander state (FlightMode, vehicle time [µs])
    scheme : LPV_SCHEME
    omega_max_rad_s : rotor speed for command 1.0 (actuator_motors = omega / omega_max)
    origin, origin_time_us : home (GeodeticOrigin) and when it was set; None: no global position
    nominal_period_us, overruns : the loop's period and its deadline overruns so far
    imu_period_us : the IMU sample period [µs]
    offboard_attitude, offboard_altitude : which offboard setpoint kinds are in use
    system_id, component_id : MAVLink ids
    """

    armed: bool
    mode: FlightMode
    mode_since_us: int = 0
    armed_since_us: int = 0
    scheme: int = 1
    omega_max_rad_s: float = 1.0
    origin: Any = None
    origin_time_us: int = 0
    nominal_period_us: float = math.nan
    overruns: int = 0
    imu_period_us: int = 0
    offboard_attitude: bool = False
    offboard_altitude: bool = False
    system_id: int = 1
    component_id: int = 1


def _controls(out, ctx: StepContext) -> list[float] | None:
    if out is None:
        return None
    return [w / ctx.omega_max_rad_s for w in out.rotor_omega_cmd_rad_s.tolist()]


def _collective(out, ctx: StepContext) -> float:
    c = _controls(out, ctx)
    return math.nan if c is None else sum(c) / len(c)


def _attitude_setpoint(state, sp, out, imu, health, compute_us, period_us, ctx):
    rates = sp.body_rate_ff_rad_s
    return vt.attitude_setpoint(sp.phi_rad, sp.theta_rad, sp.psi_rad,
                                quat_from_euler_zyx(sp.phi_rad, sp.theta_rad, sp.psi_rad),
                                rates[2] if rates is not None else 0.0, _collective(out, ctx))


def _local_position(state, sp, out, imu, health, compute_us, period_us, ctx):
    eph, epv = (health.pos_horiz_accuracy_m, health.pos_vert_accuracy_m) if health is not None else (math.nan,) * 2
    return vt.local_position(state, ctx.origin, ctx.origin_time_us, eph_m=eph, epv_m=epv)


def _reference(state, sp, out, imu, health, compute_us, period_us, ctx):
    if out is None:
        return None
    x_aug = getattr(out, "x_aug", None)
    if x_aug is None:
        from autopilot.control.state import design_state_values

        x = design_state_values(state) + out.rotor_omega_cmd_rad_s.tolist()
    else:
        x = list(x_aug)
    x_ref = out.x_ref.tolist()
    error = getattr(out, "error", None)
    error = [a - b for a, b in zip(x, x_ref)] if error is None else list(error)
    return vt.lpv_reference(ctx.scheme, x_ref, x, error, out.prefilter_input_rad_s)


def _status(state, sp, out, imu, health, compute_us, period_us, ctx):
    return vt.vehicle_status(ctx.armed, ctx.mode, ctx.mode_since_us, armed_time_us=ctx.armed_since_us,
                             system_id=ctx.system_id, component_id=ctx.component_id)


CONTROL_STEP_PLAN: StepPlan = StepPlan((
    (TopicId.VEHICLE_ATTITUDE, lambda state, *_: vt.attitude(state)),
    (TopicId.VEHICLE_ATTITUDE_SETPOINT, _attitude_setpoint),
    (TopicId.VEHICLE_RATES_SETPOINT, lambda state, sp, out, imu, health, c, p, ctx: vt.rates_setpoint(
        sp.body_rate_ff_rad_s, _collective(out, ctx))),
    (TopicId.VEHICLE_ANGULAR_VELOCITY, lambda state, *_: vt.angular_velocity(state)),
    (TopicId.VEHICLE_LOCAL_POSITION, _local_position),
    (TopicId.VEHICLE_GLOBAL_POSITION, lambda state, sp, out, imu, health, c, p, ctx: None if ctx.origin is None
     else vt.global_position(state, ctx.origin)),
    (TopicId.SENSOR_COMBINED, lambda state, sp, out, imu, health, c, p, ctx: None if imu is None
     else vt.sensor_combined(imu.gyro_frd_rad_s, imu.accel_frd_m_s2, ctx.imu_period_us)),
    (TopicId.ACTUATOR_MOTORS, lambda state, sp, out, imu, health, c, p, ctx: vt.actuator_motors(
        _controls(out, ctx) or [0.0] * 4)),
    (TopicId.ACTUATOR_OUTPUTS, lambda state, sp, out, imu, health, c, p, ctx: vt.actuator_outputs(
        out.rotor_omega_cmd_rad_s if out is not None else [0.0] * 4)),
    (TopicId.VEHICLE_STATUS, _status),
    (TopicId.ESTIMATOR_STATUS, lambda state, sp, out, imu, health, *_: None if health is None
     else vt.estimator_status(health)),
    (TopicId.ESTIMATOR_INNOVATIONS, lambda state, sp, out, imu, health, *_: None if health is None
     else vt.by_name(TopicId.ESTIMATOR_INNOVATIONS, dict(health.innovations))),
    (TopicId.OFFBOARD_CONTROL_MODE, lambda state, sp, out, imu, health, c, p, ctx: vt.offboard_control_mode(
        ctx.offboard_altitude, False, False, ctx.offboard_attitude, False) if ctx.mode is FlightMode.OFFBOARD else None),
    (TopicId.LPV_SCHEDULE, lambda state, sp, out, *_: None if out is None else vt.lpv_schedule(
        out.rho, out.rho_outside_box, getattr(out, "gain_norm", math.nan))),
    (TopicId.LPV_REFERENCE, _reference),
    (TopicId.LPV_LOOP, lambda state, sp, out, imu, health, compute_us, period_us, ctx: vt.lpv_loop(
        compute_us, period_us, ctx.nominal_period_us, ctx.overruns)),
), CONTROL_STEP_FAST, state_floats, group=True)
"""Per-step topics. trajectory_setpoint and estimator_innovation_test_ratios are not in it: they
come with their events (a SET_POSITION_TARGET_LOCAL_NED, an EKF update) through `Logger.write`.
EstimatorHealth.innovations are matched by PX4's flattened field names (`gps_hvel[0]`, `baro_vpos`)."""
