import math

import numpy as np
import pytest

from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from autopilot.control.reference import CH_PHI, CH_PSI, CH_Z, ReferenceGenerator, SetpointTarget

DT = 1.0 / 250.0


def run(gen, target, seconds):
    n = int(round(seconds / DT))
    out = np.zeros((n, 4, 4))
    for k in range(n):
        gen.step(target(k * DT) if callable(target) else target)
        out[k] = [gen.p, gen.v, gen.a, gen.j]
    return out


def test_small_step_is_critically_damped_and_settles_like_s_plus_w_to_the_4th():
    lim = ReferenceLimits()
    gen = ReferenceGenerator(lim, DT)
    gen.reset(np.zeros(4), np.zeros(4))
    target = np.zeros((4, 5))
    target[CH_PHI, 0] = 0.1  # small: no limit is active
    out = run(gen, target, 3.0)
    phi = out[:, 0, CH_PHI]
    assert phi.max() <= 0.1 + 1e-9  # no overshoot
    w = lim.attitude_bandwidth_rad_s
    # e(t)/e0 = e^{-wt} (1 + wt + (wt)^2/2 + (wt)^3/6) for (s + w)^4 from rest
    t = (np.arange(phi.size) + 1) * DT
    wt = w * t
    expected = 0.1 * (1 - np.exp(-wt) * (1 + wt + wt ** 2 / 2 + wt ** 3 / 6))
    assert np.max(np.abs(phi - expected)) < 2e-3
    assert out[-1, 0, CH_PHI] == pytest.approx(0.1, abs=1e-6)


def test_large_steps_respect_rate_accel_jerk_and_tilt_limits():
    lim = ReferenceLimits(max_rate_rad_s=1.0, max_accel_rad_s2=5.0, max_jerk_rad_s3=50.0, max_tilt_rad=0.5,
                          max_climb_rate_m_s=1.0, max_vert_accel_m_s2=2.0, max_vert_jerk_m_s3=20.0)
    gen = ReferenceGenerator(lim, DT)
    gen.reset(np.array([10.0, 0, 0, 0]), np.zeros(4))
    target = np.zeros((4, 5))
    target[CH_Z, 0] = 20.0
    target[CH_PHI, 0] = 1.2  # beyond the tilt limit
    target[CH_PSI, 0] = 3.0
    gen.clamp_target(target)
    out = run(gen, target, 15.0)
    assert np.all(np.abs(out[:, 1, 1:]) <= 1.0 + 1e-12)
    assert np.all(np.abs(out[:, 2, 1:]) <= 5.0 + 1e-12)
    assert np.all(np.abs(out[:, 3, 1:]) <= 50.0 + 1e-12)
    assert np.all(np.abs(out[:, 1, CH_Z]) <= 1.0 + 1e-12)
    assert np.all(np.abs(out[:, 0, CH_PHI]) <= 0.5 + 1e-3)
    assert out[-1, 0, CH_PHI] == pytest.approx(0.5, abs=1e-4)
    assert out[-1, 0, CH_Z] == pytest.approx(20.0, abs=1e-3)
    assert out[-1, 0, CH_PSI] == pytest.approx(3.0, abs=1e-3)


def test_analytic_sinusoid_is_followed_exactly_after_the_transient():
    gen = ReferenceGenerator(ReferenceLimits(), DT)
    gen.reset(np.array([10.0, 0.2, -0.2, 0.2]), np.zeros(4))
    a, w = math.pi / 4, math.pi / 5

    def target(t):
        s, c = math.sin(w * t), math.cos(w * t)
        tg = np.zeros((4, 5))
        tg[1:, :] = a * np.array([s, w * c, -w * w * s, -w ** 3 * c, w ** 4 * s])
        tg[CH_Z, 0] = 10.0
        return tg

    out = run(gen, target, 6.0)
    t = (np.arange(out.shape[0]) + 1) * DT
    err = out[:, 0, CH_PHI] - a * np.sin(w * t)
    assert np.abs(err[0]) > 0.1
    assert np.max(np.abs(err[t > 3.0])) < 1e-5


def test_yaw_takes_the_short_way_round():
    gen = ReferenceGenerator(ReferenceLimits(), DT)
    gen.reset(np.array([0, 0, 0, math.radians(170)]), np.zeros(4))
    target = np.zeros((4, 5))
    target[CH_PSI, 0] = math.radians(-170)
    out = run(gen, target, 3.0)
    assert out[0, 1, CH_PSI] >= 0.0 and out[20, 1, CH_PSI] > 0.0  # turns positive, through 180
    assert math.cos(out[-1, 0, CH_PSI] - math.radians(-170)) == pytest.approx(1.0, abs=1e-8)


def test_setpoint_climb_rate_is_integrated_and_altitude_overrides_it():
    lim = ReferenceLimits(max_climb_rate_m_s=2.0)
    st = SetpointTarget(lim, DT)
    st.reset(5.0)
    for _ in range(250):
        tg = st.update(AttitudeAltitudeSetpoint(climb_rate_m_s=5.0))  # clamped to 2 m/s
    assert tg[CH_Z, 0] == pytest.approx(7.0)
    assert tg[CH_Z, 1] == pytest.approx(2.0)
    tg = st.update(AttitudeAltitudeSetpoint(altitude_m=3.0))
    assert tg[CH_Z, 0] == 3.0 and tg[CH_Z, 1] == 0.0
    # with an altitude, the climb rate is that altitude's rate: a feed-forward, clamped, not integrated
    tg = st.update(AttitudeAltitudeSetpoint(altitude_m=3.0, climb_rate_m_s=1.5))
    assert tg[CH_Z, 0] == 3.0 and tg[CH_Z, 1] == 1.5
    tg = st.update(AttitudeAltitudeSetpoint(altitude_m=3.0, climb_rate_m_s=-9.0))
    assert tg[CH_Z, 0] == 3.0 and tg[CH_Z, 1] == -2.0


def test_moving_altitude_with_rate_feedforward_lags_far_less():
    """A 50 Hz stream of z = 2 sin(pi t / 5): with its rate as feed-forward the generator's lag
    error shrinks several-fold (the 4th-order filter otherwise delays the target by ~4/w)."""
    lim = ReferenceLimits()
    worst = {}
    for ff in (False, True):
        gen, st = ReferenceGenerator(lim, DT), SetpointTarget(lim, DT)
        gen.reset(np.zeros(4), np.array([2.0 * math.pi / 5.0, 0.0, 0.0, 0.0]))
        st.reset(0.0)
        err = []
        for k in range(int(10.0 / DT)):
            t_hold = math.floor(k * DT / 0.02) * 0.02  # setpoints arrive at 50 Hz and are held
            z, vz = 2.0 * math.sin(math.pi * t_hold / 5.0), 2.0 * math.pi / 5.0 * math.cos(math.pi * t_hold / 5.0)
            z += vz * (k * DT - t_hold) if ff else 0.0  # the vehicle extrapolates a fresh z along vz
            gen.step(st.update(AttitudeAltitudeSetpoint(altitude_m=z, climb_rate_m_s=vz if ff else 0.0)))
            if k * DT > 3.0:
                err.append(abs(gen.p[CH_Z] - 2.0 * math.sin(math.pi * (k + 1) * DT / 5.0)))
        worst[ff] = max(err)
    assert worst[True] < worst[False] / 5.0


def test_limits_are_validated():
    with pytest.raises(ValueError):
        ReferenceLimits(max_rate_rad_s=-1.0)
    with pytest.raises(ValueError):
        ReferenceLimits(max_tilt_rad=2.0)
