import math

import numpy as np
import pytest

from thesis.metrics import (amplitude, channel_metrics, control_effort_rms, overshoot_pct, run_metrics,
                            saturation_fraction, settling_time)


def second_order_step(t, zeta, wn):
    wd = wn * math.sqrt(1 - zeta ** 2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * t))


def test_overshoot_of_an_underdamped_step_matches_the_textbook_formula():
    t = np.linspace(0, 10, 20001)
    zeta, wn = 0.3, 4.0
    y = second_order_step(t, zeta, wn)
    r = np.where(t > 0, 1.0, 0.0)
    r[0] = 0.0
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))  # 37.2 %
    m = channel_metrics(t, np.ones_like(t), y, amplitude_floor=1.0)  # step already applied at t = 0
    assert overshoot_pct(r, y, 1.0) == pytest.approx(expected, rel=1e-3)
    assert m.max_abs_err == pytest.approx(1.0)  # y(0) = 0, r = 1
    # 2 % settling of this step: last exit from the band, checked against a brute-force search
    outside = np.flatnonzero(np.abs(y - 1) >= 0.02)
    assert m.settling_s == pytest.approx(t[outside[-1] + 1])
    assert 2.5 < m.settling_s < 4.0 / (zeta * wn)  # the classic 4 / (zeta wn) bound
    with pytest.raises(ValueError, match="constant"):
        channel_metrics(t, np.ones_like(t), y)


def test_settling_time_of_a_known_exponential():
    t = np.linspace(0, 10, 100001)
    e = 0.5 * np.exp(-2.0 * t)
    # |e| < 0.02 * A from t = ln(0.5 / 0.02) / 2
    ts = settling_time(t, e, 0.02)
    assert ts == pytest.approx(math.log(25.0) / 2.0, abs=2e-4)
    assert settling_time(t, np.full_like(t, 0.001), 0.02) == 0.0
    assert settling_time(t, np.sin(t), 0.02) == math.inf


def test_channel_metrics_on_a_sinusoid_with_a_decaying_and_a_periodic_error():
    t = np.linspace(0, 20, 20001)
    a = math.pi / 4
    r = a * np.sin(math.pi * t / 5)
    y = r + 0.3 * np.exp(-3 * t) + 0.01 * np.sin(5 * t)  # periodic 0.01 rad < band 0.0157 rad
    m = channel_metrics(t, r, y)
    assert m.amplitude == pytest.approx(a, rel=1e-6)
    ts_expected = math.log(0.3 / (0.02 * a - 0.01)) / 3  # upper bound of the crossing
    assert 0.5 < m.settling_s <= ts_expected + 1e-3
    assert m.rms_err == pytest.approx(0.01 / math.sqrt(2), rel=0.05)
    assert m.rel_err_pct == pytest.approx(100 * 0.02, rel=0.3)
    assert m.settled


def test_yaw_error_is_wrapped():
    t = np.linspace(0, 1, 11)
    r = np.full_like(t, math.pi - 0.01)
    y = np.full_like(t, -math.pi + 0.01)
    m = channel_metrics(t, r, y, amplitude_floor=1.0, wrap=True)
    assert m.max_abs_err == pytest.approx(0.02, abs=1e-9)


def test_saturation_effort_and_run_metrics():
    u = np.full((10, 4), 213.0)
    u[2, 1] = 500.0
    u[5, 3] = 0.0
    assert saturation_fraction(u, 500.0) == pytest.approx(0.2)
    assert control_effort_rms(np.full((3, 4), 223.0), 213.0) == pytest.approx(10.0)
    t = np.linspace(0, 5, 501)
    ref = np.column_stack([np.sin(t)] * 3 + [2 * np.sin(t)])
    m = run_metrics(t, ref, ref + 0.001, u[np.arange(501) % 10], 500.0, 213.0)
    rep = m.as_report()
    assert rep["settling_s"]["worst"] == 0.0
    assert rep["rms_err"]["phi"] == pytest.approx(math.degrees(0.001))
    assert rep["rms_err"]["z"] == pytest.approx(0.001)
    with pytest.raises(ValueError):
        run_metrics(t, ref, ref[:, :3], u, 500.0, 213.0)


def test_amplitude_uses_the_departure_from_the_start_with_a_floor():
    assert amplitude(np.array([1.0, 3.0, 2.0])) == 2.0
    assert amplitude(np.zeros(5), floor=0.1) == 0.1
