"""Scheme 2's rigid-body reference model is the plant's rigid body, and the feed-forward's
rigid-body inverse inverts it."""
import math

import numpy as np
import pytest

from autopilot.control.feedforward import RigidBodyInverse
from autopilot.control.rigid_model_step import RigidModelStep
from quadrotor import frames
from quadrotor.airframe import BRESCIANI
from sitl.coefficients import PlantCoefficients
from sitl.environment import Environment
from sitl.rigid_body import rigid_body_f

RNG = np.random.default_rng(31)


def _random_state():
    x = np.array([RNG.normal(), 10.0, RNG.normal(), RNG.uniform(-1.1, 1.1), RNG.normal(), RNG.uniform(-1.1, 1.1),
                  RNG.normal(), RNG.uniform(-3, 3)])
    return x, RNG.uniform(100.0, 500.0, 4)


def test_the_reference_model_accelerates_as_the_plant_does():
    """The plant's truth model (quaternion, body rates) at the same state and rotor speeds gives the
    same vertical acceleration and body angular acceleration w' = E eta'' + E' eta'."""
    step = RigidModelStep(BRESCIANI, 0.004, 0.8)
    coeff = PlantCoefficients(BRESCIANI, Environment(ground_down_m=None))
    for _ in range(300):
        x, o = _random_state()
        zdd, phdd, thdd, psdd = step.acceleration(x.tolist(), o.tolist())
        ph, th, ps = x[3], x[5], x[7]
        pqr = frames.body_rates_from_euler_rates(ph, th, x[2], x[4], x[6])
        q = frames.quat_from_euler_zyx(ph, th, ps)
        state = [0.0, 0.0, -x[1], 0.0, 0.0, -x[0], *q, *pqr, *o]
        f = rigid_body_f(0.0, state, o.tolist(), coeff)
        # w' from the model's Euler accelerations, by differentiating w = E(eta) eta' numerically
        h = 1e-6
        x2 = x.copy()
        x2[[3, 5, 7]] += h * x[[2, 4, 6]]
        x2[[2, 4, 6]] += h * np.array([phdd, thdd, psdd])
        w_dot = (frames.body_rates_from_euler_rates(x2[3], x2[5], x2[2], x2[4], x2[6]) - pqr) / h
        assert w_dot == pytest.approx(f[10:13], rel=1e-4, abs=1e-3)
        assert zdd == pytest.approx(-f[5], rel=1e-12, abs=1e-9)


def test_the_rigid_inverse_inverts_the_reference_model():
    step = RigidModelStep(BRESCIANI, 0.004, 0.8)
    inv = RigidBodyInverse(BRESCIANI, iterations=6)
    for _ in range(200):
        x, o = _random_state()
        x[[3, 5]] *= 0.5  # keep the tilt moderate (cos phi cos theta away from 0)
        acc = step.acceleration(x.tolist(), o.tolist())
        got = inv(x.tolist(), list(acc), [0.0] * 4, o[1] + o[3] - o[0] - o[2])
        assert not inv.saturated
        assert got == pytest.approx(o, rel=1e-6)


def test_hover_is_an_equilibrium_and_the_period_integration_keeps_it():
    step = RigidModelStep(BRESCIANI, 0.004, math.exp(-0.2))
    h = BRESCIANI.hover_omega_rad_s
    z = np.array([0.0, 10.0, 0, 0, 0, 0, 0, 0.3, h, h, h, h])
    step.advance(z, [h] * 4)
    assert z == pytest.approx([0.0, 10.0, 0, 0, 0, 0, 0, 0.3, h, h, h, h], abs=1e-12)
