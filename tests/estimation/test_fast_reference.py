"""The numba kernels (`ekf_fast`) equal the readable numpy reference (`ekf_core`) on random inputs,
and a whole filter run on either gives the same estimate."""
import math

import numpy as np
import pytest

from autopilot.estimation import ekf_core, ekf_fast
from autopilot.estimation.ekf import Ekf, _var_bounds
from autopilot.estimation.ekf_config import EkfConfig
from tests.estimation import synth

RNG = np.random.default_rng(20261215)
BOUNDS = _var_bounds()


def _random_state():
    x = np.zeros(16)
    q = RNG.normal(size=4)
    x[0:4] = q / np.linalg.norm(q)
    x[4:7] = RNG.normal(0.0, 5.0, 3)
    x[7:10] = RNG.normal(0.0, 50.0, 3)
    x[10:13] = RNG.normal(0.0, 0.02, 3)
    x[13:16] = RNG.normal(0.0, 0.1, 3)
    a = RNG.normal(size=(15, 15)) * RNG.uniform(1e-3, 0.3, 15)
    p = a @ a.T + 1e-6 * np.eye(15)
    return x, p


def _row():
    return np.array([1e6, RNG.uniform(0.001, 0.02), *RNG.normal(0.0, 2.0, 3), *RNG.normal(0.0, 8.0, 3)])


@pytest.mark.parametrize("trial", range(50))
def test_predict_equals_reference(trial):
    x, p = _random_state()
    row, noise = _row(), RNG.uniform(1e-4, 0.5, 4)
    xa, pa, xb, pb = x.copy(), p.copy(), x.copy(), p.copy()
    ekf_core.predict(xa, pa, row, noise, BOUNDS)
    ekf_fast.predict(xb, pb, row, noise, BOUNDS)
    assert np.allclose(xa, xb, rtol=1e-12, atol=1e-12)
    assert np.allclose(pa, pb, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("trial", range(50))
def test_fusion_and_innovation_variance_equal_reference(trial):
    x, p = _random_state()
    idx = RNG.choice(15, size=3, replace=False).astype(np.int64)
    h = RNG.normal(size=3)
    r = RNG.uniform(1e-3, 1.0)
    s_ref = ekf_core.innovation_variance(p, idx, h, r)
    s_fast = ekf_fast.innovation_variance(p, idx, h, r)
    assert s_fast == pytest.approx(s_ref, rel=1e-12)
    innov = RNG.normal(0.0, math.sqrt(s_ref))
    xa, pa, xb, pb = x.copy(), p.copy(), x.copy(), p.copy()
    ok_a = ekf_core.fuse(xa, pa, idx, h, innov, s_ref, BOUNDS)
    ok_b = ekf_fast.fuse(xb, pb, idx, h, innov, s_ref, BOUNDS)
    assert ok_a == ok_b
    assert np.allclose(xa, xb, rtol=1e-11, atol=1e-12)
    assert np.allclose(pa, pb, rtol=1e-9, atol=1e-14)


def test_fusion_refusing_a_negative_variance_changes_nothing_in_either():
    x, p = _random_state()
    idx, h = np.array([3, 0, 0], dtype=np.int64), np.array([1.0, 0.0, 0.0])
    s = 0.5 * p[3, 3]  # an innovation variance below the state's own: the update would go negative
    for k in (ekf_core, ekf_fast):
        xx, pp = x.copy(), p.copy()
        assert not k.fuse(xx, pp, idx, h, 0.1, s, BOUNDS)
        assert np.array_equal(xx, x) and np.array_equal(pp, p)


def test_propagate_equals_reference():
    x, _ = _random_state()
    buf = np.array([_row() for _ in range(40)])
    a, b = np.empty(16), np.empty(16)
    ekf_core.propagate(a, x, buf, 33, 20)  # wraps around the ring
    ekf_fast.propagate(b, x, buf, 33, 20)
    assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_whole_filter_fast_equals_reference():
    noise = synth.Noise(gyro_std=0.002, accel_std=0.05, gyro_bias=(0.01, 0.0, -0.01), mag_std=0.002, baro_std=0.1,
                        gps_pos_std=0.5, gps_vel_std=0.1)
    motion = synth.coordinated_turn(math.radians(30.0), 8.0, after_s=3.0)
    cfg = EkfConfig(req_gps_healthy_s=1.0)
    runs = [synth.fly(Ekf(cfg, fast=fast), motion, 8.0, noise=noise, seed=3) for fast in (True, False)]
    fast, ref = runs
    assert len(fast.estimate) == len(ref.estimate) == 2000
    for a, b in zip(fast.estimate[300:], ref.estimate[300:]):
        assert np.allclose(a.q_ned_frd, b.q_ned_frd, atol=1e-9)
        assert np.allclose(a.vel_ned_m_s, b.vel_ned_m_s, atol=1e-8)
        assert np.allclose(a.pos_ned_m, b.pos_ned_m, atol=1e-7)
