"""Offboard position targets as PX4 takes them: every type_mask it accepts, the frames, the
refusals; the router's split between the attitude path and the horizontal loop; and what the
setpoint composition makes of them."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.types import Guidance, GuidanceKind
from autopilot.guidance import HorizontalLoop, compose_setpoint
from autopilot.mavlink import router
from autopilot.mavlink.position_targets import PositionTargetMessage, parse_position_target_full
from autopilot.mavlink.setpoints import OffboardLimits, OffboardSetpoint, Rejection, parse_attitude_target
from autopilot.navigation.position_control import PositionController
from autopilot.navigation.types import PositionGains, PositionLimits
from quadrotor.frames import GeodeticOrigin, quat_from_euler_zyx
from quadrotor.state import VehicleState
from tests.mavlink.fakes import Env, wire

LIMITS = OffboardLimits(math.radians(35), (3.8, 3.8, 3.5), 3.0, 1.5, 50.0)
ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
POS_YAW, VEL_YAW, POS_VEL = 2552, 2503, 2496  # MAVSDK's set_position_ned, set_velocity_ned, set_position_velocity_ned
ACC, VEL_YAWRATE = 3135, 1479  # set_acceleration_ned; set_velocity_body (yaw rate)


def state(psi=0.0, vel=(0.0, 0.0, 0.0), pos=(1.0, 2.0, -3.0)):
    return VehicleState(0, quat_from_euler_zyx(0.0, 0.0, psi), np.zeros(3), np.array(pos, float), np.array(vel, float))


def msg(mask, frame=1, x=0.0, y=0.0, z=0.0, v=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0), yaw=0.0, yaw_rate=0.0, is_global=False):
    return PositionTargetMessage(frame, mask, x, y, z, *v, *a, yaw, yaw_rate, 0, is_global)


def parse(m, s=None, origin=ORIGIN, home_up=0.0, now=10):
    return parse_position_target_full(OffboardSetpoint(), now, m, s if s is not None else state(), origin, home_up,
                                      LIMITS)


def test_position_velocity_acceleration_and_their_combinations():
    sp = parse(msg(POS_YAW, x=5.0, y=-2.0, z=-4.0, yaw=0.5)).setpoint
    assert sp.horizontal.pos_ne_m == (5.0, -2.0) and sp.horizontal.vel_ne_m_s is None
    assert sp.altitude_m == 4.0 and sp.psi_rad == 0.5 and sp.position_time_us == 10
    sp = parse(msg(VEL_YAW, v=(1.0, 0.5, -0.5), yaw=0.2)).setpoint
    assert sp.horizontal.vel_ne_m_s == (1.0, 0.5) and sp.horizontal.pos_ne_m is None
    assert sp.altitude_m is None and sp.climb_rate_m_s == 0.5
    sp = parse(msg(POS_VEL, x=1.0, y=1.0, z=-3.0, v=(2.0, 0.0, 0.0))).setpoint
    assert sp.horizontal.pos_ne_m == (1.0, 1.0) and sp.horizontal.vel_ne_m_s == (2.0, 0.0)
    sp = parse(msg(ACC, a=(0.5, -0.5, 0.0)), state(vel=(0.0, 0.0, -0.4))).setpoint
    assert sp.horizontal.acc_ne_m_s2 == (0.5, -0.5) and sp.horizontal.pos_ne_m is sp.horizontal.vel_ne_m_s is None
    assert sp.climb_accel_m_s2 == 0.0 and sp.climb_rate_m_s == pytest.approx(0.4)  # from the vertical speed now
    sp = parse(msg(3580, x=1.0, y=2.0)).setpoint  # x, y only: the altitude is held
    assert sp.horizontal.pos_ne_m == (1.0, 2.0) and sp.altitude_m is None and sp.climb_rate_m_s == 0.0


def test_the_body_frame_rotates_velocity_by_the_attitude_and_yaw_rate_integrates_from_the_heading():
    sp = parse(msg(VEL_YAWRATE, frame=8, v=(1.0, 0.0, 0.0), yaw_rate=0.3), state(psi=math.pi / 2)).setpoint
    assert sp.horizontal.vel_ne_m_s == pytest.approx((0.0, 1.0), abs=1e-12)  # forward, facing east
    assert sp.yaw_rate_rad_s == 0.3 and sp.psi_rad == pytest.approx(math.pi / 2)
    assert parse(msg(POS_YAW, frame=8, x=1.0, y=1.0, z=-3.0)).rejection is Rejection.UNSUPPORTED_MASK  # PX4: no body positions


@pytest.mark.parametrize("m,why", [
    (msg(POS_YAW, frame=7), Rejection.UNSUPPORTED_FRAME),  # LOCAL_OFFSET_NED: PX4 refuses it too
    (msg(POS_YAW, frame=9), Rejection.UNSUPPORTED_FRAME),  # BODY_OFFSET_NED
    (msg(0b0000_1101_1111_1010), Rejection.UNSUPPORTED_MASK),  # y without x
    (msg(ACC | 512), Rejection.UNSUPPORTED_MASK),  # force
    (msg(0b0000_1111_1111_1111), Rejection.UNSUPPORTED_MASK),  # nothing
    (msg(POS_YAW, x=math.nan), Rejection.NON_FINITE),
    (msg(VEL_YAWRATE, frame=8, yaw_rate=math.inf), Rejection.NON_FINITE),
])
def test_refused_targets(m, why):
    assert parse(m).rejection is why


def test_global_targets_need_the_origin_and_follow_the_altitude_frame():
    lat, lon, _ = ORIGIN.to_geodetic((10.0, -5.0, 0.0))
    sp = parse(msg(POS_YAW, 5, lat, lon, 495.0, is_global=True)).setpoint
    assert sp.horizontal.pos_ne_m == pytest.approx((10.0, -5.0), abs=1e-6) and sp.altitude_m == pytest.approx(7.0)
    sp = parse(msg(POS_YAW, 6, lat, lon, 4.0, is_global=True), home_up=1.0).setpoint  # 4 m above home, 1 m up
    assert sp.altitude_m == pytest.approx(5.0)
    assert parse(msg(POS_YAW, 5, lat, lon, 495.0, is_global=True), origin=None).rejection is Rejection.NO_ESTIMATE
    assert parse(msg(POS_YAW, 1, lat, lon, 495.0, is_global=True)).rejection is Rejection.UNSUPPORTED_FRAME


def test_the_router_keeps_vertical_only_targets_on_the_attitude_path():
    env = Env()
    link = env.links[1]
    for mask in (507, 1531, 1499, 475):
        router.route(env.ctx, link, wire(mavlink.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, 1, mask, 0, 0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)))
    router.route(env.ctx, link, wire(mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, POS_YAW, 2.0, 1.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)))
    router.route(env.ctx, link, wire(mavlink.MAVLink_set_position_target_global_int_message(
        0, 1, 1, 6, POS_YAW, 473977420, 85455940, 3.0, 0, 0, 0, 0, 0, 0, 0, 0)))
    kinds = [c[0] for c in env.offboard.calls]
    assert kinds == ["position"] * 4 + ["position_full"] * 2
    full, glob = env.offboard.calls[4][1], env.offboard.calls[5][1]
    assert (full.x, full.y, full.is_global) == (2.0, 1.0, False)
    assert glob.is_global and glob.x == pytest.approx(47.397742) and glob.frame == 6


def loop(s):
    return HorizontalLoop(PositionController(9.81), s, PositionGains(), PositionLimits(), 0.004)


def test_a_fresh_horizontal_target_flies_through_the_loop_and_an_attitude_target_takes_over_again():
    g = Guidance(GuidanceKind.OFFBOARD, psi_rad=0.0)
    sp = parse(msg(POS_YAW, x=6.0, y=2.0, z=-3.0)).setpoint  # 5 m north of the vehicle at (1, 2)
    hl = loop(state())
    out = compose_setpoint(g, sp, 20, 1_000_000, None, hl)
    assert out.theta_rad < -0.05 and abs(out.phi_rad) < 1e-9 and hl.command is not None and out.altitude_m == 3.0
    stale = compose_setpoint(g, sp, 2_000_000, 1_000_000, None, loop(state()))  # older than COM_OF_LOSS_T
    assert (stale.phi_rad, stale.theta_rad) == (0.0, 0.0)
    q = tuple(float(v) for v in quat_from_euler_zyx(0.1, 0.0, 0.0))
    att = parse_attitude_target(sp, q, (0.0, 0.0, 0.0), 0.5, 7, LIMITS).setpoint
    assert att.horizontal is None
    hl = loop(state())
    out = compose_setpoint(g, att, 30, 1_000_000, None, hl)
    assert out.phi_rad == pytest.approx(0.1) and hl.command is None


def test_yaw_rate_and_vertical_acceleration_are_integrated_from_their_arrival():
    g = Guidance(GuidanceKind.OFFBOARD, psi_rad=0.0)
    sp = parse(msg(VEL_YAWRATE, frame=8, v=(0.0, 0.0, 0.0), yaw_rate=0.2), state(psi=1.0), now=0).setpoint
    out = compose_setpoint(g, sp, 500_000, 1_000_000, None, loop(state(psi=1.0)))
    assert out.psi_rad == pytest.approx(1.1) and out.body_rate_ff_rad_s == (0.0, 0.0, 0.2)
    sp = parse(msg(ACC, a=(0.0, 0.0, -1.0)), state(vel=(0.0, 0.0, 0.0)), now=0).setpoint
    out = compose_setpoint(g, sp, 500_000, 1_000_000, None, loop(state()))
    assert out.altitude_m is None and out.climb_rate_m_s == pytest.approx(0.5)
