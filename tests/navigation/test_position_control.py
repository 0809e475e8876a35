"""The horizontal position loop's core: the exact tilt inversion, the cascade's behaviour, its
limits and its refusal of bad input."""
import math

import numpy as np
import pytest

from autopilot.navigation.position_control import (PositionController, acceleration_from_tilt,
                                                   tilt_from_acceleration)
from autopilot.navigation.types import HorizontalTarget, PositionGains, PositionLimits
from quadrotor.frames import dcm_from_euler_zyx

G = 9.81
GAINS, LIMITS = PositionGains(), PositionLimits()


def test_tilt_gives_the_acceleration_through_the_rigid_body_thrust_direction():
    """(H7) against the rotation matrix: with the vertical thrust component m G, the thrust
    -R e3 T / m has exactly the asked horizontal acceleration, at any heading."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.uniform(-6, 6, 2)
        psi, up = rng.uniform(-math.pi, math.pi), rng.uniform(-3, 3)
        phi, theta = tilt_from_acceleration(a[0], a[1], psi, G + up)
        r = dcm_from_euler_zyx(phi, theta, psi)
        thrust_dir = -r[:, 2]
        specific_thrust = (G + up) / (math.cos(phi) * math.cos(theta))  # the LPV loop's altitude feed-forward
        acc = thrust_dir * specific_thrust
        assert acc[:2] == pytest.approx(a, abs=1e-9)
        assert -acc[2] == pytest.approx(G + up, abs=1e-9)
        assert acceleration_from_tilt(phi, theta, psi, G + up) == pytest.approx(tuple(a), abs=1e-9)
        tilt = math.acos(math.cos(phi) * math.cos(theta))
        assert math.tan(tilt) == pytest.approx(np.hypot(*a) / (G + up), rel=1e-9)


def test_at_the_target_at_rest_the_loop_asks_for_nothing():
    c = PositionController(G)
    for _ in range(100):
        cmd = c.update((3.0, -2.0), (0.0, 0.0), 0.7, HorizontalTarget((3.0, -2.0)), GAINS, LIMITS, 0.004)
    assert (cmd.phi_rad, cmd.theta_rad) == (0.0, 0.0) and cmd.acc_ne_m_s2 == (0.0, 0.0)
    assert c.integral_ne_m_s2 == [0.0, 0.0] and not cmd.saturated


@pytest.mark.parametrize("psi_deg,axis,sign", [(0, "theta", -1), (90, "phi", -1), (180, "theta", 1), (-90, "phi", 1)])
def test_a_target_to_the_north_tilts_toward_north_at_every_heading(psi_deg, axis, sign):
    """Nose down facing north, roll left facing east (north on the left), right facing west."""
    c = PositionController(G)
    cmd = c.update((0.0, 0.0), (0.0, 0.0), math.radians(psi_deg), HorizontalTarget((1.0, 0.0)), GAINS, LIMITS, 0.004)
    main, other = (cmd.theta_rad, cmd.phi_rad) if axis == "theta" else (cmd.phi_rad, cmd.theta_rad)
    assert main * sign > 0.05 and abs(other) < 1e-12
    assert cmd.acc_ne_m_s2[0] == pytest.approx(GAINS.xy_p_1_s * GAINS.vel_p_1_s * 1.0, rel=1e-6)


def test_the_tilt_and_velocity_limits_hold_and_the_integrator_does_not_wind_up():
    c = PositionController(G)
    limits = PositionLimits(math.radians(20.0), 3.0)
    for _ in range(2000):  # far away for 8 s: saturated all along
        cmd = c.update((0.0, 0.0), (0.0, 0.0), 0.3, HorizontalTarget((500.0, 300.0)), GAINS, limits, 0.004)
    assert cmd.saturated
    assert math.acos(math.cos(cmd.phi_rad) * math.cos(cmd.theta_rad)) == pytest.approx(math.radians(20.0), abs=1e-9)
    assert math.hypot(*cmd.vel_sp_ne_m_s) == pytest.approx(3.0)
    assert math.hypot(*c.integral_ne_m_s2) < 1e-9  # conditional integration: nothing accumulated


def test_the_integrator_removes_a_steady_disturbance_on_a_double_integrator():
    """A constant push (drag in wind) on a point mass that gets the demanded acceleration: the
    steady-state position error goes to zero, and the integrator holds the push."""
    c = PositionController(G)
    p, v, dt, push = np.zeros(2), np.zeros(2), 0.004, np.array([0.3, -0.2])
    for _ in range(int(60 / dt)):
        cmd = c.update(tuple(p), tuple(v), 0.0, HorizontalTarget((0.0, 0.0)), GAINS, LIMITS, dt)
        v = v + (np.array(cmd.acc_ne_m_s2) + push) * dt
        p = p + v * dt
    assert np.linalg.norm(p) < 0.01
    assert c.integral_ne_m_s2 == pytest.approx(list(-push), abs=0.01)


def test_velocity_and_acceleration_targets():
    c = PositionController(G)
    cmd = c.update((0.0, 0.0), (0.0, 0.0), 0.0, HorizontalTarget(vel_ne_m_s=(0.0, 1.0)), GAINS, LIMITS, 0.004)
    assert cmd.vel_sp_ne_m_s == (0.0, 1.0) and cmd.acc_ne_m_s2[1] == pytest.approx(GAINS.vel_p_1_s)
    c.reset()
    cmd = c.update((0.0, 0.0), (5.0, 5.0), 0.0, HorizontalTarget(acc_ne_m_s2=(1.0, 0.0)), GAINS, LIMITS, 0.004)
    assert cmd.acc_ne_m_s2 == (1.0, 0.0) and cmd.vel_sp_ne_m_s is None  # open loop: the velocity is not fed back


@pytest.mark.parametrize("bad", [dict(pos=(math.nan, 0.0)), dict(vel=(0.0, math.inf)), dict(psi=math.nan),
                                 dict(target=HorizontalTarget((math.nan, 1.0))), dict(target=HorizontalTarget()),
                                 dict(dt=0.0)])
def test_non_finite_input_is_refused_without_touching_the_state(bad):
    c = PositionController(G)
    c.update((0.0, 0.0), (0.0, 0.0), 0.0, HorizontalTarget((1.0, 1.0)), GAINS, LIMITS, 0.004)
    before = list(c.integral_ne_m_s2)
    args = dict(pos=(0.0, 0.0), vel=(0.0, 0.0), psi=0.0, target=HorizontalTarget((1.0, 1.0)), dt=0.004)
    args.update(bad)
    assert c.update(args["pos"], args["vel"], args["psi"], args["target"], GAINS, LIMITS, args["dt"]) is None
    assert c.integral_ne_m_s2 == before


def test_gains_and_limits_are_checked_on_construction():
    with pytest.raises(ValueError):
        PositionGains(xy_p_1_s=0.0)
    with pytest.raises(ValueError):
        PositionLimits(tilt_max_rad=math.pi / 2)
    assert PositionGains(vel_i_1_s2=0.0, vel_d_s=0.0).vel_i_1_s2 == 0.0


def _same_command(a, b):
    if a is None or b is None:
        return a is b
    va, vb = a.vel_sp_ne_m_s, b.vel_sp_ne_m_s
    close = lambda x, y: x == pytest.approx(y, rel=1e-12, abs=1e-12)
    return (close(a.phi_rad, b.phi_rad) and close(a.theta_rad, b.theta_rad) and close(a.acc_ne_m_s2, b.acc_ne_m_s2)
            and (va is vb is None or (va is not None and vb is not None and close(va, vb)))
            and a.saturated == b.saturated)


def test_the_compiled_update_equals_the_readable_update_on_random_input():
    """`update` (compiled, `autopilot.control.fast_position`) against `update_readable` on random
    estimates and targets of every kind, with non-finite values now and then (1e-12: libm's
    hypot against Python's)."""
    rng = np.random.default_rng(17)
    fast, slow = PositionController(G), PositionController(G)
    specials = (math.nan, math.inf, -math.inf, 1e308)
    limits = PositionLimits(math.radians(25.0), 4.0)
    for k in range(3000):
        pos, vel = tuple(rng.normal(scale=20.0, size=2)), tuple(rng.normal(scale=3.0, size=2))
        groups = [tuple(rng.normal(scale=s, size=2)) if rng.random() < 0.6 else None for s in (30.0, 3.0, 2.0)]
        if k % 17 == 0:
            pos = (specials[k % 4], pos[1])
        if k % 23 == 0 and groups[0] is not None:
            groups[0] = (groups[0][0], specials[k % 4])
        target = HorizontalTarget(*groups)
        psi, up = float(rng.uniform(-4, 4)), float(rng.normal())
        if k % 29 == 0:  # lists and numpy scalars take the readable way inside `update`
            pos, vel = [np.float64(pos[0]), pos[1]], list(vel)
        a = fast.update(pos, vel, psi, target, GAINS, limits, 0.004, up)
        b = slow.update_readable(pos, vel, psi, target, GAINS, limits, 0.004, up)
        assert _same_command(a, b), k
        assert target.finite() == target.finite_readable()
        assert fast.integral_ne_m_s2 == pytest.approx(slow.integral_ne_m_s2, rel=1e-12, abs=1e-12)
        assert fast._dv_f == pytest.approx(slow._dv_f, rel=1e-12, abs=1e-12) and fast._vel_prev == slow._vel_prev
        if k % 500 == 0:
            fast.reset()
            slow.reset()
    assert HorizontalTarget().finite() is False and HorizontalTarget((1e308, 1e308)).finite()


def test_values_struct_does_not_pack_are_converted_as_numpy_converts_them():
    """The compiled update's input goes into its buffer through `struct` (numbers); anything else
    (strings, None) through numpy's conversion as before: "1.5" is 1.5, None is NaN (refused)."""
    a, b = PositionController(G), PositionController(G)
    limits = PositionLimits()
    as_text = HorizontalTarget(("1.5", 2.0), (0.5, "-0.25"), (np.float32(0.125), 1))
    as_numbers = HorizontalTarget((1.5, 2.0), (0.5, -0.25), (0.125, 1.0))
    for k in range(5):
        got = a.update(("0.5", True), (np.float32(0.25), 0.2), 0.3, as_text, GAINS, limits, 0.004, 0)
        want = b.update((0.5, 1.0), (0.25, 0.2), 0.3, as_numbers, GAINS, limits, 0.004, 0.0)
        assert got == want and got is not None, k
    before = (a.integral_ne_m_s2, a._dv_f, a._vel_prev)
    assert a.update((0.5, 1.0), (0.1, 0.2), 0.3, HorizontalTarget((None, 1.0)), GAINS, limits, 0.004) is None
    assert (a.integral_ne_m_s2, a._dv_f, a._vel_prev) == before
