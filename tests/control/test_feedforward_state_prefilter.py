import math

import numpy as np
import pytest

from autopilot.control.feedforward import DesignModelInverse
from autopilot.control.prefilter import DiscretePrefilter
from autopilot.control.state import design_state_from_vehicle_state
from autopilot.lpv.model import design_vector_field
from quadrotor.vehicle import BRESCIANI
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
