import math

import numpy as np
import pytest

from autopilot.lpv import model as m
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.polytope import Polytope
from quadrotor.airframe import BRESCIANI


def _random_points_in_box(box, n, rng):
    """Random design states and rotor speeds whose rho lies inside the box."""
    a, r = box.max_angle_rad, box.max_rate_rad_s
    x = np.zeros((n, m.N_X))
    x[:, m.IZ_DOT] = rng.uniform(-3, 3, n)
    x[:, m.IZ] = rng.uniform(-5, 20, n)
    for i_rate, i_ang in ((m.IPHI_DOT, m.IPHI), (m.ITHETA_DOT, m.ITHETA), (m.IPSI_DOT, m.IPSI)):
        x[:, i_rate] = rng.uniform(-r, r, n)
        x[:, i_ang] = rng.uniform(-a, a, n)
    x[:, m.IPSI] = rng.uniform(-math.pi, math.pi, n)
    u = rng.uniform(box.omega_min_rad_s, box.omega_max_rad_s, (n, 4))
    return x, u


@pytest.mark.parametrize("box", [SchedulingBox.thesis(), SchedulingBox.wide()])
def test_lpv_form_reproduces_nonlinear_field(box):
    model = m.LpvModel(BRESCIANI)
    rng = np.random.default_rng(10)
    x, u = _random_points_in_box(box, 3000, rng)
    worst = 0.0
    for xi, ui in zip(x, u):
        f = m.design_vector_field(xi, ui, BRESCIANI)
        g = model.vector_field_lpv(xi, ui)
        worst = max(worst, float(np.max(np.abs(f - g) / (1.0 + np.abs(f)))))
    assert worst < 1e-12


def test_augmented_model_is_prefiltered_design_model():
    model = m.LpvModel(BRESCIANI)
    rng = np.random.default_rng(11)
    x, u = _random_points_in_box(SchedulingBox.thesis(), 200, rng)
    for xi, ui in zip(x, u):
        w = rng.uniform(100, 500, 4)
        rho = m.scheduling_vector(xi, ui)
        xa = np.concatenate([xi, ui])
        d = model.a_aug(rho) @ xa + m.B_AUG @ w + model.c_aug
        assert np.allclose(d[: m.N_X], m.design_vector_field(xi, ui, BRESCIANI), rtol=1e-12, atol=1e-10)
        assert np.allclose(d[m.N_X :], 100.0 * (w - ui))


def test_field_signs():
    hover = np.full(4, BRESCIANI.hover_omega_rad_s)
    x0 = np.zeros(8)
    assert np.allclose(m.design_vector_field(x0, hover, BRESCIANI), 0.0, atol=1e-12)
    f = m.design_vector_field(x0, hover + [0, 0, 0, 5.0], BRESCIANI)
    assert f[m.IPHI_DOT] > 0 and f[m.IZ_DOT] > 0


@pytest.mark.parametrize("box", [SchedulingBox.thesis(), SchedulingBox.wide()])
def test_polytope_weights_interpolate_exactly(box):
    model = m.LpvModel(BRESCIANI)
    poly = Polytope(box)
    assert poly.vertices.shape == (256, 8)
    a_vertices = np.array([model.a_aug(v) for v in poly.vertices])
    rng = np.random.default_rng(12)
    for _ in range(300):
        rho = rng.uniform(poly.lower, poly.upper)
        w = poly.weights(rho)
        assert np.all(w >= 0.0)
        assert w.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.allclose(np.tensordot(w, a_vertices, axes=1), model.a_aug(rho), atol=1e-9)
        assert np.allclose(w @ poly.vertices, rho)


def test_clip_counts_leaving_the_box():
    poly = Polytope(SchedulingBox.thesis())
    inside = 0.5 * (poly.lower + poly.upper)
    r, out = poly.clip(inside)
    assert not out and np.array_equal(r, inside) and poly.clip_count == 0
    far = inside.copy()
    far[5] = 3.0
    r, out = poly.clip(far)
    assert out and r[5] == poly.upper[5] and poly.clip_count == 1
    r, out = poly.clip(np.full(8, np.nan))
    assert out and np.all(np.isfinite(r)) and poly.clip_count == 2


def test_gain_schedule_interpolates_vertex_gains():
    from autopilot.lpv.schedule import GainSchedule

    poly = Polytope(SchedulingBox.thesis())
    rng = np.random.default_rng(13)
    gains = rng.normal(size=(256, 4, 12))
    sched = GainSchedule(poly, gains)
    for i in (0, 37, 255):
        assert np.allclose(sched.gain(poly.vertices[i]), gains[i])
        assert not sched.last_outside
    for _ in range(100):
        rho = rng.uniform(poly.lower, poly.upper)
        expect = np.tensordot(poly.weights(rho), gains, axes=1)
        assert np.allclose(sched.weights(rho), poly.weights(rho))
        assert np.allclose(sched.gain(rho), expect)
        e = rng.normal(size=12)
        assert np.allclose(sched.feedback(rho, e), expect @ e)
    far = poly.upper + 1.0
    assert np.allclose(sched.gain(far), gains[255]) and sched.last_outside
    assert np.all(np.isfinite(sched.gain(np.full(8, np.nan)))) and sched.last_outside
    with pytest.raises(ValueError):
        GainSchedule(poly, np.full((256, 4, 12), np.nan))
