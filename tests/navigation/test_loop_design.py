"""The outer loop's design check: the margin arithmetic on loops with known answers, the shipped
gains' margins and step response, and the inner loop's measured response against its model."""
import math

import numpy as np
import pytest

from autopilot.navigation.loop_design import inner_model_response, loop_response, margins, step_response
from autopilot.navigation.types import PositionGains
from quadrotor.airframe import BRESCIANI

W = np.logspace(-3, 2.5, 20000)


def test_margins_of_loops_with_known_answers():
    m = margins(W, 1.0 / (1j * W))  # integrator: crossover 1 rad/s, 90 deg, no phase crossing
    assert m.crossover_rad_s == pytest.approx(1.0, rel=1e-3) and m.phase_margin_deg == pytest.approx(90.0, abs=0.01)
    assert math.isinf(m.gain_margin_db) and math.isinf(m.gain_reduction_db)
    for k in (0.5, 1.0):  # k / (s (s + 1)^2): phase -180 deg at 1 rad/s where |L| = k / 2
        m = margins(W, k / (1j * W * (1j * W + 1) ** 2))
        assert m.gain_margin_db == pytest.approx(20 * math.log10(2.0 / k), abs=0.02)
    with pytest.raises(ValueError):
        margins(W, 0.1 * np.ones_like(W))  # never crosses 1


def test_the_shipped_gains_have_the_documented_margins_and_step_response():
    """docs/control_schemes.md: PM >= 45 deg, gain margin >= 10 dB, gain-reduction margin >= 15 dB,
    peak sensitivity <= 1.7 with one period of delay; a 2 m step overshoots by < 5 %."""
    gains = PositionGains()
    m = margins(W, loop_response(W, inner_model_response(W), gains, 1.0 / 250.0))
    assert m.phase_margin_deg >= 45.0 and m.gain_margin_db >= 10.0 and m.gain_reduction_db >= 15.0
    assert m.peak_sensitivity <= 1.7 and 1.5 < m.crossover_rad_s < 3.0
    t, y = step_response(gains)
    assert 0.0 < (y.max() - 1.0) * 100.0 < 5.0 and abs(y[-1] - 1.0) < 0.01
    # PX4's own defaults on this inner loop (slower than PX4's attitude loop) would have ~30 deg
    px4 = margins(W, loop_response(W, inner_model_response(W), PositionGains(0.95, 1.8, 0.4, 0.2, 5.0), 1.0 / 250.0))
    assert px4.phase_margin_deg < 35.0


def test_the_inner_loop_measured_from_the_closed_lpv_loop_is_the_model():
    """Near the crossover and the upper phase crossing the measured response is (L4) within 0.5 deg
    and 0.5 %: the margins computed on the model are the measured ones."""
    from autopilot.lpv.design import load_or_synthesize
    from thesis.position_study import measure_inner_response

    w = np.array([2.2, 6.0])
    g = measure_inner_response(load_or_synthesize(BRESCIANI), w, periods=3, settle_s=2.0)
    model = inner_model_response(w)
    assert np.abs(np.abs(g) / np.abs(model) - 1.0).max() < 0.005
    assert np.abs(np.degrees(np.angle(g / model))).max() < 0.5
