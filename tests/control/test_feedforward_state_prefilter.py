import math

import numpy as np
import pytest

from autopilot.control.feedforward import DesignModelInverse
from autopilot.control.prefilter import DiscretePrefilter
from autopilot.control.state import design_state_from_vehicle_state
from autopilot.lpv.model import design_vector_field
from quadrotor.airframe import BRESCIANI
from tests.control.helpers import vehicle_state


def test_inverse_reproduces_the_wanted_accelerations_of_the_design_model():
    rng = np.random.default_rng(3)
    inv = DesignModelInverse(BRESCIANI, iterations=6)
    out = np.zeros(4)
    for _ in range(200):
        x = np.zeros(8)
        x[[3, 5, 7]] = rng.uniform(-0.9, 0.9, 3)
        x[[2, 4, 6]] = rng.uniform(-2.0, 2.0, 3)
        acc = np.array([rng.uniform(-3, 3), *rng.uniform(-20, 20, 3)])
        u = inv(x, acc, out)
        if inv.saturated:
            continue
        f = design_vector_field(x, u, BRESCIANI)
        assert np.allclose(f[[0, 2, 4, 6]], acc, atol=1e-6)


def test_inverse_at_hover_is_the_hover_speed_and_clips_infeasible_demands():
    inv = DesignModelInverse(BRESCIANI)
    u = inv(np.zeros(8), np.zeros(4), np.zeros(4))
    assert np.allclose(u, BRESCIANI.hover_omega_rad_s)
    u = inv(np.zeros(8), np.array([200.0, 0, 0, 0]), np.zeros(4))
    assert inv.saturated and np.allclose(u, BRESCIANI.omega_max_rad_s)


def test_design_state_round_trips_and_altitude_is_up():
    x = np.array([0.5, 12.0, 0.3, 0.4, -0.2, -0.3, 0.7, 2.5])
    s = vehicle_state(x)
    assert s.pos_ned_m[2] == -12.0
    assert np.allclose(design_state_from_vehicle_state(s), x, atol=1e-12)


def test_design_state_of_a_broken_quaternion_is_nan_not_an_exception():
    s = vehicle_state(np.zeros(8))
    bad = type(s)(time_us=0, q_ned_frd=np.zeros(4), omega_frd_rad_s=s.omega_frd_rad_s,
                  pos_ned_m=s.pos_ned_m, vel_ned_m_s=s.vel_ned_m_s)
    assert np.all(np.isnan(design_state_from_vehicle_state(bad)))


def test_prefilter_inverse_reaches_the_wanted_state_in_one_period():
    pf = DiscretePrefilter(100.0, 0.004, 500.0)
    pf.reset(np.full(4, 200.0))
    target = np.array([250.0, 180.0, 300.0, 220.0])
    w = pf.input_for(target, pf.xu, np.zeros(4))
    assert np.allclose(pf.advance(w), target)
    assert pf.a == pytest.approx(math.exp(-0.4))


def test_rigid_inverse_reproduces_the_rigid_body_accelerations():
    """The rotor speeds of RigidBodyInverse, fed to the truth model (sitl rigid body), give the
    wanted Euler-angle accelerations (eta'' = d/dt T(eta) w, by a central difference)."""
    from autopilot.control.feedforward import RigidBodyInverse
    from quadrotor import frames
    from sitl.coefficients import PlantCoefficients
    from sitl.rigid_body import rigid_body_f

    pc = PlantCoefficients(BRESCIANI)
    rng = np.random.default_rng(5)
    inv = RigidBodyInverse(BRESCIANI, iterations=8)
    out = np.zeros(4)
    checked = 0
    for _ in range(100):
        eta = rng.uniform(-0.9, 0.9, 3)
        eta_d = rng.uniform(-1.5, 1.5, 3)
        acc = np.array([rng.uniform(-3, 3), *rng.uniform(-10, 10, 3)])
        x = np.array([0.0, 0.0, eta_d[0], eta[0], eta_d[1], eta[1], eta_d[2], eta[2]])
        u = inv(x, acc, out).copy()
        if inv.saturated:
            continue
        w = frames.body_rates_from_euler_rates(eta[0], eta[1], *eta_d)
        q = frames.quat_from_euler_zyx(*eta)
        f = rigid_body_f(0.0, [0, 0, -10, 0, 0, 0, *q, *w, *u], list(u), pc)
        w_dot = np.array(f[10:13])
        h = 1e-5
        rates = [frames.euler_rates_from_body_rates(*(eta + s * h * eta_d)[:2], *(w + s * h * w_dot)) for s in (1, -1)]
        eta_dd = (rates[0] - rates[1]) / (2 * h)
        assert np.allclose(eta_dd, acc[1:], atol=1e-5)
        cc = math.cos(eta[0]) * math.cos(eta[1])
        assert -f[5] == pytest.approx(acc[0], abs=1e-9) or abs(cc) < 0.05  # z'' = -v_d'
        checked += 1
    assert checked > 50


def test_motor_lag_compensation_puts_a_first_order_motor_on_the_feed_forward():
    from autopilot.control.motor_lag import MotorLagCompensator

    tau, dt = 0.02, 0.004
    comp = MotorLagCompensator(tau, dt, 500.0)
    beta = math.exp(-dt / tau)
    t = np.arange(200) * dt
    u_ref = 250.0 + 60.0 * np.sin(3.0 * t)[:, None] * np.array([1.0, -1.0, 0.5, -0.5])
    rotor = u_ref[0].copy()
    for k in range(len(t) - 1):
        cmd = np.array(comp.command(u_ref[k + 1], u_ref[k + 1], u_ref[k]))  # xu on its feed-forward
        rotor = beta * rotor + (1 - beta) * cmd
        assert np.allclose(rotor, u_ref[k + 1], atol=1e-9)
    assert np.allclose(MotorLagCompensator(0.0, dt, 500.0).command(u_ref[1], u_ref[1], u_ref[0]), u_ref[1])


def test_in_place_design_model_step_equals_the_lpv_model():
    from autopilot.control.design_model_step import DesignModelStep
    from autopilot.control.readable import integrate_period
    from autopilot.lpv.model import LpvModel

    model = LpvModel(BRESCIANI)
    rng = np.random.default_rng(9)
    step = DesignModelStep(BRESCIANI, 0.004, math.exp(-0.4))
    for _ in range(20):
        rho = np.concatenate([rng.uniform(100, 500, 4), [rng.uniform(0.25, 1.0)], rng.uniform(-0.5, 0.5, 3)])
        a = model.a_aug(rho)
        z = np.concatenate([rng.normal(size=8), rng.uniform(100, 500, 4)])
        w = rng.uniform(100, 500, 4)
        x_ref, xu_ref = integrate_period(a[:8, :8], a[:8, 8:], model.c, z[:8], z[8:], w, math.exp(-0.4), 0.004)
        step.schedule(rho)
        step.advance(z, w)
        assert np.allclose(z, np.concatenate([x_ref, xu_ref]), rtol=1e-12, atol=1e-9)
        y = rng.normal(size=4)
        v = step.input_for(y, np.zeros(4))
        assert np.allclose(a[[0, 2, 4, 6], 8:] @ v, y, atol=1e-9)
