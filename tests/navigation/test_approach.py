"""The automatic modes' moving setpoint: within its limits, onto the target, never past it."""
import math

import numpy as np
import pytest

from autopilot.navigation.approach import Approach, ApproachLimits, stopping_point

LIM = ApproachLimits(speed_xy_m_s=5.0, speed_up_m_s=3.0, speed_down_m_s=1.5, acc_xy_m_s2=3.0, acc_up_m_s2=4.0,
                     acc_down_m_s2=3.0)
DT = 0.004


def fly(a, target, seconds, lim=LIM):
    rows = []
    for _ in range(int(seconds / DT)):
        s = a.step(target, lim, DT)
        rows.append((*s.pos_ned_m, *s.vel_ned_m_s, *s.acc_ned_m_s2))
    return np.array(rows)


def test_random_approaches_keep_the_limits_arrive_and_never_overshoot():
    rng = np.random.default_rng(7)
    for _ in range(25):
        start, target = rng.uniform(-20, 20, 3), rng.uniform(-20, 20, 3)
        r = fly(Approach(start), tuple(target), 40.0)
        p, v, acc = r[:, :3], r[:, 3:6], r[:, 6:]
        assert np.hypot(v[:, 0], v[:, 1]).max() <= LIM.speed_xy_m_s + 1e-9
        assert (-v[:, 2]).max() <= LIM.speed_up_m_s + 1e-9 and v[:, 2].max() <= LIM.speed_down_m_s + 1e-9
        assert np.hypot(acc[:, 0], acc[:, 1]).max() <= LIM.acc_xy_m_s2 + 1e-9
        assert (-acc[:, 2]).max() <= LIM.acc_up_m_s2 + 1e-9 and acc[:, 2].max() <= LIM.acc_down_m_s2 + 1e-9
        dist = np.linalg.norm(p - target, axis=1)
        assert np.all(np.diff(dist) <= 1e-9)  # from rest: straight at it, never moving away
        assert dist[-1] < 1e-3


def test_the_feed_forward_is_the_derivative_of_the_setpoint():
    r = fly(Approach((0.0, 0.0, -2.0)), (12.0, -5.0, -6.0), 8.0)
    p, v, acc = r[:, :3], r[:, 3:6], r[:, 6:]
    assert np.allclose(np.diff(p, axis=0), 0.5 * (v[1:] + v[:-1]) * DT, atol=1e-12)
    assert np.allclose(np.diff(v, axis=0), acc[1:] * DT, atol=1e-12)


def test_from_motion_it_stops_where_stopping_point_says_and_comes_to_rest():
    v0 = (4.0, -2.0, 0.0)
    stop = stopping_point((0.0, 0.0, -5.0), v0, LIM)
    a = Approach((0.0, 0.0, -5.0), v0)
    r = fly(a, stop, 20.0)
    speed = np.hypot(r[:, 3], r[:, 4])
    assert speed[0] < 4.5 and np.all(np.diff(speed[: int(0.5 / DT)]) < 0)  # braking from the start
    assert np.linalg.norm(r[-1, :3] - stop) < 1e-3 and speed[-1] < 1e-3
    travelled = np.linalg.norm(np.array(stop[:2]))
    assert travelled == pytest.approx(np.hypot(4.0, 2.0) ** 2 / (2 * 0.5 * LIM.acc_xy_m_s2), rel=1e-9)


def test_a_non_finite_target_holds_the_point():
    a = Approach((1.0, 2.0, -3.0), (1.0, 0.0, 0.0))
    s = a.step((math.nan, 0.0, 0.0), LIM, DT)
    assert s.pos_ned_m == (1.0, 2.0, -3.0) and s.acc_ned_m_s2 == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        Approach((0.0, math.nan, 0.0))
    with pytest.raises(ValueError):
        ApproachLimits(speed_xy_m_s=0.0)


def test_advance_equals_the_readable_step_to_the_bit_on_random_input():
    """`step` / `advance` (scalars) against `step_readable` (the lists of (A1)-(A5)): the same
    floats, signed zeros and NaN included (compared by repr), over short random flights."""
    rng = np.random.default_rng(11)
    specials = (math.nan, math.inf, -math.inf, -0.0, 0.0)
    for k in range(3000):
        p = rng.normal(scale=10.0, size=3)
        v = rng.normal(scale=3.0, size=3) * (rng.random() < 0.8)
        if k % 7 == 0:
            v = rng.normal(scale=1e-4, size=3)  # slow: the arrival snap applies near the target
        scale = 10.0 ** rng.uniform(-5.0, 1.5)
        target = [float(x) for x in p + rng.normal(scale=scale, size=3)]
        if k % 11 == 0:
            target = [float(x) for x in p]  # on the point
        if k % 13 == 0:
            target[k % 3] = specials[k % 5]
        lim = ApproachLimits(*(float(x) for x in rng.uniform(0.2, 8.0, 6)))
        dt = (DT, DT, DT, 0.0, -DT, math.nan, math.inf, 0.02)[k % 8]
        fast, slow = Approach(p, v), Approach(p, v)
        for _ in range(4):
            s_fast = fast.step(tuple(target), lim, dt)
            s_slow = slow.step_readable(tuple(target), lim, dt)
            assert repr(s_fast) == repr(s_slow), k
            assert repr((fast.p, fast.v, fast.a)) == repr((slow.p, slow.v, slow.a)), k
            assert all(type(x) is float for x in (*fast.p, *fast.v, *fast.a))
        fast.advance(target, lim, DT)  # a list target, no sample
        slow.step_readable(target, lim, DT)
        assert repr((fast.p, fast.v, fast.a)) == repr((slow.p, slow.v, slow.a)), k


def test_a_point_at_rest_on_its_target_stays_as_the_readable_step_leaves_it():
    for target in ((1.0, -2.0, -3.0), (0.0, -0.0, 5.0), (math.nan, 0.0, 0.0), (math.inf, 1.0, 2.0)):
        fast, slow = Approach((1.0, -2.0, -3.0), (1e-4, 0.0, 0.0)), Approach((1.0, -2.0, -3.0), (1e-4, 0.0, 0.0))
        for dt in (DT, DT, math.nan, 0.0, DT, -1.0, DT):
            assert repr(fast.step(target, LIM, dt)) == repr(slow.step_readable(target, LIM, dt)), (target, dt)
            assert repr((fast.p, fast.v, fast.a)) == repr((slow.p, slow.v, slow.a))
        fast.a[2] = 0.5  # set in place: not at rest any more
        slow.a[2] = 0.5
        assert repr(fast.step(target, LIM, DT)) == repr(slow.step_readable(target, LIM, DT))
