import math

import numpy as np
import pytest

from quadrotor import frames
from quadrotor.airframe import BRESCIANI, VehicleParams, parse_param_overrides


def test_hover_speed_matches_design():
    assert BRESCIANI.hover_omega_rad_s == pytest.approx(212.7, abs=0.1)
    w = BRESCIANI.wrench_from_omega(np.full(4, BRESCIANI.hover_omega_rad_s))
    assert w[0] == pytest.approx(BRESCIANI.mass_kg * BRESCIANI.gravity_m_s2)
    assert np.allclose(w[1:], 0.0)


def test_mixer_signs_follow_frd():
    base = np.full(4, 200.0)
    # rotor 4 (left) faster: right side goes down = positive roll torque
    assert BRESCIANI.wrench_from_omega(base + [0, 0, 0, 10])[1] > 0
    # rotor 1 (front) faster: nose up = positive pitch torque
    assert BRESCIANI.wrench_from_omega(base + [10, 0, 0, 0])[2] > 0
    # CCW rotors (1, 3) faster: body reacts clockwise seen from above = positive yaw about +z down
    assert BRESCIANI.wrench_from_omega(base + [10, 0, 10, 0])[3] > 0
    assert np.allclose(BRESCIANI.mixer @ BRESCIANI.mixer_inv, np.eye(4))


def test_params_are_validated_and_replaceable():
    with pytest.raises(ValueError):
        VehicleParams(mass_kg=float("nan"))
    with pytest.raises(KeyError):
        BRESCIANI.replace(nope=1.0)
    heavy = BRESCIANI.replace(**parse_param_overrides(["m=1.2"]))
    assert heavy.mass_kg == 1.2 and BRESCIANI.mass_kg == 1.0
    with pytest.raises(ValueError):
        parse_param_overrides(["mass"])


def test_quaternion_euler_round_trip_and_dcm():
    rng = np.random.default_rng(1)
    for _ in range(500):
        phi, psi = rng.uniform(-math.pi, math.pi, 2)
        theta = rng.uniform(-1.5, 1.5)
        q = frames.quat_from_euler_zyx(phi, theta, psi)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        assert np.allclose(frames.euler_zyx_from_quat(q), (phi, theta, psi), atol=1e-9)
        assert np.allclose(frames.dcm_frd_to_ned(q), frames.dcm_from_euler_zyx(phi, theta, psi), atol=1e-12)


def test_euler_rate_maps_are_inverse():
    rng = np.random.default_rng(2)
    for _ in range(200):
        phi, theta = rng.uniform(-1.2, 1.2, 2)
        pqr = rng.normal(size=3)
        eul = frames.euler_rates_from_body_rates(phi, theta, *pqr)
        assert np.allclose(frames.body_rates_from_euler_rates(phi, theta, *eul), pqr)
