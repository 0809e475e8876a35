"""Offboard setpoint parsing, stream scheduling and the clocks (pure parts)."""
import math

import numpy as np
import pytest

from autopilot.clock import LockstepClock, RealtimeClock
from autopilot.mavlink.link import LinkMode
from autopilot.mavlink.setpoints import (OffboardLimits, OffboardSetpoint, Rejection, Sanitised,
                                         parse_attitude_target, parse_position_target)
from autopilot.mavlink.streams import STREAMABLE, StreamScheduler
from quadrotor.frames import quat_from_euler_zyx

LIM = OffboardLimits(math.radians(35), (math.radians(220), math.radians(220), math.radians(60)), 3.0, 1.5, 50.0)
NO_RATES = 1 | 2 | 4


def test_attitude_target_gives_angles_and_thrust_as_climb_command():
    q = quat_from_euler_zyx(0.1, -0.2, 0.3)
    r = parse_attitude_target(OffboardSetpoint(), tuple(q), (0, 0, 0), 0.5, NO_RATES, LIM)
    sp = r.setpoint
    assert (sp.phi_rad, sp.theta_rad, sp.psi_rad) == pytest.approx((0.1, -0.2, 0.3))
    assert sp.climb_rate_m_s == 0.0 and sp.body_rate_ff_rad_s is None and r.sanitised == ()
    assert parse_attitude_target(sp, tuple(q), (0, 0, 0), 1.0, NO_RATES, LIM).setpoint.climb_rate_m_s == 3.0
    assert parse_attitude_target(sp, tuple(q), (0, 0, 0), 0.0, NO_RATES, LIM).setpoint.climb_rate_m_s == -1.5


def test_attitude_target_masks_keep_previous_values():
    prev = OffboardSetpoint(phi_rad=0.2, climb_rate_m_s=1.0)
    r = parse_attitude_target(prev, (math.nan,) * 4, (0.1, 0.2, 0.3), math.nan, 128 | 64, LIM)
    assert r.rejection is None
    assert r.setpoint.phi_rad == 0.2 and r.setpoint.climb_rate_m_s == 1.0
    assert r.setpoint.body_rate_ff_rad_s == pytest.approx((0.1, 0.2, 0.3))
    r = parse_attitude_target(prev, (1, 0, 0, 0), (0.1, math.nan, 0.3), 0.5, 2, LIM)  # pitch rate masked
    assert r.setpoint.body_rate_ff_rad_s == pytest.approx((0.1, 0.0, 0.3))


@pytest.mark.parametrize("q,thrust,why", [((math.nan, 0, 0, 0), 0.5, Rejection.NON_FINITE),
                                          ((math.inf, 0, 0, 0), 0.5, Rejection.NON_FINITE),
                                          ((0.1, 0, 0, 0), 0.5, Rejection.BAD_QUATERNION),
                                          ((1, 0, 0, 0), math.nan, Rejection.NON_FINITE)])
def test_bad_attitude_targets_are_rejected(q, thrust, why):
    assert parse_attitude_target(OffboardSetpoint(), q, (0, 0, 0), thrust, NO_RATES, LIM).rejection is why


def test_attitude_targets_are_sanitised():
    r = parse_attitude_target(OffboardSetpoint(), (1.1, 0, 0, 0), (0, 0, 0), 1.7, NO_RATES, LIM)
    assert set(r.sanitised) == {Sanitised.QUATERNION_NORMALISED, Sanitised.THRUST_CLIPPED}
    assert r.setpoint.thrust == 1.0 and np.linalg.norm(r.setpoint.q_ned_frd) == pytest.approx(1.0)
    q = quat_from_euler_zyx(1.2, 0, 0)
    r = parse_attitude_target(OffboardSetpoint(), tuple(q), (0, 0, 0), 0.5, NO_RATES, LIM)
    assert r.setpoint.phi_rad == pytest.approx(math.radians(35)) and Sanitised.TILT_CLIPPED in r.sanitised


def test_position_target_z_with_vz_gives_the_altitude_rate_feedforward():
    r = parse_position_target(OffboardSetpoint(), 5, 1, 1499, -3.0, -0.8, 0.0, LIM)
    assert r.setpoint.altitude_m == 3.0 and r.setpoint.altitude_rate_ff_m_s == pytest.approx(0.8)
    assert parse_position_target(OffboardSetpoint(), 5, 1, 1531, -3.0, -0.8, 0.0, LIM).setpoint.altitude_rate_ff_m_s == 0.0
    assert parse_position_target(OffboardSetpoint(), 5, 1, 1499, -3.0, math.nan, 0, LIM).rejection is Rejection.NON_FINITE
    from autopilot.commander.types import Guidance, GuidanceKind
    from autopilot.guidance import compose_setpoint

    g = Guidance(GuidanceKind.OFFBOARD, psi_rad=0.0)
    sp = compose_setpoint(g, r.setpoint, 5 + 500_000, 1_000_000)  # fresh, 0.5 s later
    assert sp.altitude_m == pytest.approx(3.4) and sp.climb_rate_m_s == pytest.approx(0.8)
    assert compose_setpoint(g, r.setpoint, 5 + 2_000_000, 1_000_000).altitude_m is None  # stale


def test_position_target_z_only_masks():
    r = parse_position_target(OffboardSetpoint(), 5, 1, 1531, -3.0, 0.0, 0.7, LIM)
    assert r.setpoint.altitude_m == 3.0 and r.setpoint.altitude_time_us == 5 and r.setpoint.psi_rad is None
    r = parse_position_target(OffboardSetpoint(), 5, 1, 507, -3.0, 0.0, 0.7, LIM)
    assert r.setpoint.psi_rad == 0.7
    assert parse_position_target(OffboardSetpoint(), 5, 1, 0, -3, 0, 0, LIM).rejection is Rejection.UNSUPPORTED_MASK
    assert parse_position_target(OffboardSetpoint(), 5, 8, 1531, -3, 0, 0, LIM).rejection is Rejection.UNSUPPORTED_FRAME
    assert parse_position_target(OffboardSetpoint(), 5, 1, 1531, math.nan, 0, 0, LIM).rejection is Rejection.NON_FINITE


def test_stream_defaults_follow_px4_link_modes_and_intervals_change():
    normal, onboard = StreamScheduler(LinkMode.NORMAL), StreamScheduler(LinkMode.ONBOARD)
    att = STREAMABLE["ATTITUDE"]
    assert normal.interval_us(att) == round(1e6 / 15) and onboard.interval_us(att) == 10000
    counts = {}
    for t in range(0, 2_000_000, 4000):  # 2 s at 250 Hz
        for name in normal.due(t):
            counts[name] = counts.get(name, 0) + 1
    assert counts["HEARTBEAT"] == 2 and 29 <= counts["ATTITUDE"] <= 31
    assert normal.set_interval(att, 20000)
    n = sum("ATTITUDE" in normal.due(t) for t in range(2_000_000, 4_000_000, 4000))
    assert 99 <= n <= 101
    assert normal.set_interval(att, -1) and normal.interval_us(att) == 0
    assert normal.set_interval(att, 0) and normal.interval_us(att) == round(1e6 / 15)
    assert not normal.set_interval(9999, 1000)


def test_stream_gap_does_not_burst():
    s = StreamScheduler(LinkMode.NORMAL)
    s.due(0)
    assert s.due(5_000_000).count("HEARTBEAT") == 1
    assert "HEARTBEAT" not in s.due(5_004_000)


def test_the_nothing_due_shortcut_changes_no_answer():
    """`due` skips its loop while no stream can be due; with the shortcut disabled before every
    call (the plain loop) the answers are the same, through random interval changes and gaps."""
    rng = np.random.default_rng(3)
    for mode in (LinkMode.NORMAL, LinkMode.ONBOARD):
        fast, plain = StreamScheduler(mode), StreamScheduler(mode)
        t = 0
        for _ in range(20000):
            t += int(rng.choice([1000, 4000, 4000, 4000, 250_000]))
            if rng.random() < 0.002:
                msg_id, interval = int(rng.choice(list(STREAMABLE.values()))), float(rng.choice([-1, 0, 5000, 300_000]))
                assert fast.set_interval(msg_id, interval) == plain.set_interval(msg_id, interval)
            plain.earliest_due_us = 0
            assert fast.due(t) == plain.due(t)


def test_lockstep_clock_follows_sensor_time_and_free_runs_without_plant():
    c = LockstepClock(wall_us=0, plant_timeout_us=500_000)
    assert c.on_sensor(1000, 10) == 1000 and c.now(20) == 1000
    assert c.now(10 + 400_000) == 1000  # plant slow but within timeout: time stands
    assert c.now(10 + 1_000_000) > 1000  # plant lost: wall time
    t = c.now(10 + 1_000_000)
    assert c.on_sensor(0, 10 + 1_000_001) >= t  # plant restarted at 0: never backwards


def test_lockstep_clock_now_equals_its_reference_on_random_sequences():
    import random

    rng = random.Random(11)
    for _ in range(50):
        start = rng.randrange(0, 10**6)
        a, b, c = LockstepClock(start, 500_000), LockstepClock(start, 500_000), LockstepClock(start, 500_000)
        cell = [start]
        read_c = c.reader(lambda: cell[0])
        wall, sensor = start, rng.randrange(0, 10**4)
        for _ in range(400):
            wall += rng.choice([0, 1, 4000, 499_999, 500_000, 500_001, 2_000_000])
            r = rng.random()
            if r < 0.4:
                sensor = rng.choice([sensor + 4000, 0, sensor])  # steady, restarted, repeated
                assert a.on_sensor(sensor, wall) == b.on_sensor(sensor, wall) == c.on_sensor(sensor, wall)
            elif r < 0.45:
                timeout = rng.choice([0, 1000, 500_000, 3_000_000])
                for clock in (a, b, c):
                    clock.set_plant_timeout_us(timeout)
            elif r < 0.47:
                a.plant_timeout_us = b.plant_timeout_us = c.plant_timeout_us = rng.choice([0, 500_000])
            cell[0] = wall
            assert a.now(wall) == b.now_reference(wall) == read_c()
            assert a._now_us == b._now_us == c._now_us


def test_realtime_clock_reader_equals_now():
    c = RealtimeClock(1234)
    cell = [1234]
    read = c.reader(lambda: cell[0])
    for w in (1234, 1235, 10**9, 5):
        cell[0] = w
        assert read() == c.now(w)
