"""The design model's LPV embedding, its parameterisations and the box polytope are exact."""
import math

import numpy as np
import pytest

from autopilot.lpv import model as m
from autopilot.lpv.box import BoxError, SchedulingBox
from autopilot.lpv.options import DesignOptions, OptionsError, PrefilterMode
from autopilot.lpv.parameterisation import (H_MEAN_DIFF, Parameterisation, params_from_rho, params_from_rho_values,
                                            thesis_rho)
from autopilot.lpv.polytope import Polytope
from quadrotor.airframe import BRESCIANI

BOXES = [SchedulingBox.thesis(), SchedulingBox.wide(), SchedulingBox.flight()]
OPTIONS = [DesignOptions.thesis(), DesignOptions(), DesignOptions(integrators=("z", "phi", "theta", "psi"),
                                                                  prefilter=PrefilterMode.FILTER)]


def _random_points_in_box(box, n, rng):
    """Random design states and rotor speeds whose parameters lie inside the box (rejection)."""
    lo, hi = box.lower_array, box.upper_array
    xs, us = [], []
    while len(xs) < n:
        p = rng.uniform(lo, hi)
        rho = thesis_rho(box.parameterisation, p)
        o, cc, rates = rho[:4], rho[4], rho[5:]
        if box.parameterisation is Parameterisation.THRUST_GAIN:
            p[0] = cc * p[1]  # the physical set: cc_mean = cc * mean
        if not (np.all(p >= lo) and np.all(p <= hi)):
            continue
        ph = rng.uniform(-1.0, 1.0) * math.acos(cc)  # cos(phi) >= cc, then theta from cc
        th = math.copysign(math.acos(min(1.0, cc / math.cos(ph))), rng.uniform(-1, 1))
        x = np.array([rng.uniform(-3, 3), rng.uniform(-5, 20), rates[0], ph, rates[1], th, rates[2],
                      rng.uniform(-math.pi, math.pi)])
        assert np.allclose(params_from_rho(box.parameterisation, m.scheduling_vector(x, o)), p)
        xs.append(x)
        us.append(o)
    return np.array(xs), np.array(us)


@pytest.mark.parametrize("box", BOXES, ids=lambda b: b.name)
def test_lpv_form_reproduces_nonlinear_field(box):
    model = m.LpvModel(BRESCIANI, box.parameterisation)
    rng = np.random.default_rng(10)
    x, u = _random_points_in_box(box, 3000, rng)
    worst = 0.0
    for xi, ui in zip(x, u):
        f = m.design_vector_field(xi, ui, BRESCIANI)
        g = model.vector_field_lpv(xi, ui)
        worst = max(worst, float(np.max(np.abs(f - g) / (1.0 + np.abs(f)))))
    assert worst < 1e-12


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: o.describe())
@pytest.mark.parametrize("box", BOXES, ids=lambda b: b.name)
def test_augmented_model_is_the_prefiltered_design_model_with_integrators(box, options):
    """A_big(p) [x; xu; xi] + B w + c = [f(x, xu); pole (w - xu); x_c] for the integrated channels."""
    model = m.LpvModel(BRESCIANI, box.parameterisation, options)
    pole = 100.0 if options.prefilter is PrefilterMode.FILTER else 1.0 / BRESCIANI.motor_tau_s
    assert model.n_aug == 12 + len(options.integrators) and model.prefilter_pole_rad_s == pole
    rng = np.random.default_rng(11)
    x, u = _random_points_in_box(box, 100, rng)
    for xi, ui in zip(x, u):
        w = rng.uniform(100, 500, 4)
        integ = rng.normal(size=len(options.integrators))
        p = params_from_rho(box.parameterisation, m.scheduling_vector(xi, ui))
        d = model.a_aug(p) @ np.concatenate([xi, ui, integ]) + model.b_aug @ w + model.c_aug
        assert np.allclose(d[: m.N_X], m.design_vector_field(xi, ui, BRESCIANI), rtol=1e-12, atol=1e-10)
        assert np.allclose(d[m.N_X: m.N_AUG], pole * (w - ui))
        assert np.allclose(d[m.N_AUG:], [xi[m.CHANNEL_POSITION[c]] for c in options.integrators])


def test_the_thrust_gain_parameters_of_rho():
    """mean and differentials are H^-1 O; cc_mean = cc mean; the fast form equals the numpy form;
    the rotor speeds and tilt come back from the parameters."""
    rng = np.random.default_rng(14)
    for _ in range(500):
        rho = np.concatenate([rng.uniform(0, 500, 4), [rng.uniform(0.1, 1)], rng.normal(size=3)])
        p = params_from_rho(Parameterisation.THRUST_GAIN, rho)
        assert params_from_rho_values(Parameterisation.THRUST_GAIN, rho.tolist()) == pytest.approx(p, rel=1e-14,
                                                                                                   abs=1e-12)
        assert np.allclose(H_MEAN_DIFF @ p[1:5], rho[:4]) and p[0] == pytest.approx(rho[4] * p[1])
        assert np.allclose(thesis_rho(Parameterisation.THRUST_GAIN, p), rho)
        assert params_from_rho_values(Parameterisation.ROTOR, rho.tolist()) == rho.tolist()
    o = np.array([300.0, 280.0, 296.0, 310.0])
    md = params_from_rho(Parameterisation.THRUST_GAIN, np.concatenate([o, [1.0, 0, 0, 0]]))[1:5]
    assert md == pytest.approx([296.5, 15.0, 2.0, 1.5])  # (O4 - O2)/2, (O1 - O3)/2, (O1 + O3 - O2 - O4)/4


def test_field_signs():
    hover = np.full(4, BRESCIANI.hover_omega_rad_s)
    x0 = np.zeros(8)
    assert np.allclose(m.design_vector_field(x0, hover, BRESCIANI), 0.0, atol=1e-12)
    f = m.design_vector_field(x0, hover + [0, 0, 0, 5.0], BRESCIANI)
    assert f[m.IPHI_DOT] > 0 and f[m.IZ_DOT] > 0


@pytest.mark.parametrize("box", BOXES, ids=lambda b: b.name)
def test_polytope_weights_interpolate_exactly(box):
    model = m.LpvModel(BRESCIANI, box.parameterisation, DesignOptions())
    poly = Polytope(box)
    assert poly.vertices.shape == (2 ** len(box.lower), len(box.lower))
    a_vertices = np.array([model.a_aug(v) for v in poly.vertices])
    rng = np.random.default_rng(12)
    for _ in range(200):
        p = rng.uniform(poly.lower, poly.upper)
        w = poly.weights(p)
        assert np.all(w >= 0.0)
        assert w.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.allclose(np.tensordot(w, a_vertices, axes=1), model.a_aug(p), atol=1e-9)
        assert np.allclose(w @ poly.vertices, p)


def test_the_flight_box_holds_the_flown_ranges_and_the_thesis_box_does_not():
    """The ranges measured over scenarios 1-3 with every mismatch (docs/lpv_design.md §1)."""
    flown = {"cc_mean": (85.0, 324.0), "mean": (140.0, 479.0), "d_roll": (-1.2, 3.2), "d_pitch": (-2.9, 7.9),
             "d_yaw": (-16.0, 31.0), "cphi_ctheta": (0.249, 1.0), "phi_dot": (-0.99, 1.03),
             "theta_dot": (-1.01, 1.70), "psi_dot": (-1.23, 1.34)}
    box = SchedulingBox.flight()
    for name, lo, hi in zip(box.names, box.lower, box.upper):
        assert lo < flown[name][0] and flown[name][1] <= hi, name
    assert SchedulingBox.thesis().upper[5] < flown["phi_dot"][1]


def test_bad_boxes_and_options_are_refused():
    with pytest.raises(BoxError):
        SchedulingBox("x", Parameterisation.ROTOR, (0.0,) * 9, (1.0,) * 9)
    with pytest.raises(BoxError):
        SchedulingBox.by_name("huge")
    with pytest.raises(OptionsError):
        DesignOptions(integrators=("psi", "z"))
    with pytest.raises(OptionsError):
        DesignOptions(integrators=("x",))
    with pytest.raises(OptionsError):  # the motor as prefilter needs a motor lag
        m.LpvModel(BRESCIANI.replace(motor_tau_s=0.0), options=DesignOptions())
    assert DesignOptions.from_bits(9, 1) == DesignOptions()
    assert DesignOptions.from_bits(0, 0) == DesignOptions.thesis()
    assert issubclass(BoxError, ValueError) and issubclass(OptionsError, ValueError)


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


@pytest.mark.parametrize("box", [SchedulingBox.thesis(), SchedulingBox.flight()], ids=lambda b: b.name)
def test_gain_schedule_interpolates_vertex_gains(box):
    from autopilot.lpv.schedule import GainSchedule

    poly = Polytope(box)
    n_v, n_p = poly.n_vertices, poly.n_params
    rng = np.random.default_rng(13)
    gains = rng.normal(size=(n_v, 4, 14))
    sched = GainSchedule(poly, gains)
    for i in (0, 37, n_v - 1):
        assert np.allclose(sched.gain(poly.vertices[i]), gains[i])
        assert not sched.last_outside
    for _ in range(100):
        p = rng.uniform(poly.lower, poly.upper)
        expect = np.tensordot(poly.weights(p), gains, axes=1)
        assert np.allclose(sched.weights(p), poly.weights(p))
        assert np.allclose(sched.gain(p), expect)
        e = rng.normal(size=14)
        assert np.allclose(sched.feedback(p, e), expect @ e)
    far = poly.upper + 1.0
    assert np.allclose(sched.gain(far), gains[n_v - 1]) and sched.last_outside
    assert np.all(np.isfinite(sched.gain(np.full(n_p, np.nan)))) and sched.last_outside
    with pytest.raises(ValueError):
        sched.gain(np.zeros(n_p - 1))  # a vector of the wrong parameterisation
    with pytest.raises(ValueError):
        GainSchedule(poly, np.full((n_v, 4, 14), np.nan))
