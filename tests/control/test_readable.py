"""Every fast plain-float operation of the control step equals its readable numpy form on random
inputs, and a whole scheme-1 step equals the step composed of those forms."""
import math

import numpy as np
import pytest

from autopilot.control import readable
from autopilot.control.factory import make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from autopilot.control.lpv_controller import LpvController
from autopilot.control.motor_lag import MotorLagCompensator
from autopilot.control.prefilter import DiscretePrefilter
from autopilot.control.state import scheduling_values
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.model import scheduling_vector
from autopilot.lpv.polytope import Polytope
from quadrotor import frames
from quadrotor.state import VehicleState
from quadrotor.airframe import BRESCIANI

RNG = np.random.default_rng(20261215)
SPECIALS = (math.nan, math.inf, -math.inf)


def test_prefilter_advance_equals_its_numpy_form():
    pf = DiscretePrefilter(100.0, 0.004, 500.0)
    for _ in range(500):
        xu = RNG.uniform(0.0, 500.0, 4)
        w = RNG.uniform(-2000.0, 2500.0, 4)
        pf.xu[:] = xu
        assert pf.advance(w.tolist()) == pytest.approx(readable.prefilter_advance(xu, w, pf.a, 500.0), rel=1e-15,
                                                        abs=1e-12)


def test_motor_lag_command_equals_its_numpy_form():
    comp = MotorLagCompensator(0.02, 0.004, 500.0)
    for _ in range(500):
        xu, un, uc = RNG.uniform(-50.0, 550.0, (3, 4))
        ref = readable.motor_lag_command(xu, un, uc, comp.lead, 500.0)
        assert comp.command(xu.tolist(), un.tolist(), uc.tolist()) == pytest.approx(ref, rel=1e-15, abs=1e-12)


def test_scheduling_values_equal_the_scheduling_vector():
    for _ in range(500):
        x = RNG.normal(size=8)
        xu = RNG.uniform(0.0, 500.0, 4)
        assert scheduling_values(x.tolist(), xu.tolist()) == pytest.approx(scheduling_vector(x, xu), rel=1e-15)


def test_box_clip_equals_its_numpy_form_including_non_finite_entries():
    poly = Polytope(SchedulingBox.thesis())
    outside_steps = 0
    for k in range(1000):
        rho = RNG.uniform(poly.lower - 0.3 * (poly.upper - poly.lower), poly.upper + 0.3 * (poly.upper - poly.lower))
        if k % 7 == 0:
            rho[RNG.integers(8)] = SPECIALS[k % 3]
        got, out = poly.clip(rho.tolist())
        ref, ref_out = readable.clip_to_box(rho, poly.lower, poly.upper)
        assert out == ref_out and np.array_equal(got, ref)
        outside_steps += out
    assert poly.clip_count == outside_steps > 100


def test_aug_error_equals_its_numpy_form():
    ctrl = make_controller(1, _design(), BRESCIANI, ReferenceLimits(), 250.0)
    for _ in range(300):
        x, x_ref = RNG.normal(size=(2, 8)) * 4.0
        xu, u_ref = RNG.uniform(0, 500, (2, 4))
        got = ctrl.aug_error(x.tolist(), xu.tolist(), x_ref.tolist(), u_ref.tolist()).copy()
        assert got == pytest.approx(readable.aug_error(x, xu, x_ref, u_ref), rel=1e-15, abs=1e-15)


def _design():
    from autopilot.lpv.design import load_or_synthesize

    return load_or_synthesize(BRESCIANI)


def _state(k: int, rng) -> VehicleState:
    eta = rng.uniform(-0.8, 0.8, 3)
    return VehicleState(k * 4000, frames.quat_from_euler_zyx(*eta), rng.normal(scale=0.8, size=3),
                        np.array([0.0, 0.0, -10.0 + rng.normal()]), rng.normal(scale=0.5, size=3))


def test_a_whole_scheme1_step_equals_the_step_composed_of_the_readable_forms():
    design = _design()
    fast = make_controller(1, design, BRESCIANI, ReferenceLimits(), 250.0)
    slow = readable.ReadableFeedbackFeedforward(design.new_schedule(), design.new_schedule().polytope,
                                                fast.model, BRESCIANI, ReferenceLimits(), 250.0)
    assert isinstance(fast, LpvController) and type(fast).step is not type(slow).step
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    sp = AttitudeAltitudeSetpoint(0.3, -0.2, 0.5, 11.0, 0.2, (0.1, -0.2, 0.3))
    fast.reset(_state(0, rng_a), sp)
    slow.reset(_state(0, rng_b), sp)
    outside = 0
    for k in range(1, 400):
        s_a, s_b = _state(k, rng_a), _state(k, rng_b)
        if k == 200:  # a non-finite measurement is held, in both
            s_a = s_b = VehicleState(k * 4000, np.array([math.nan, 0, 0, 0]), s_a.omega_frd_rad_s, s_a.pos_ned_m,
                                     s_a.vel_ned_m_s)
        a, b = fast.step(s_a, sp), slow.step(s_b, sp)
        for name in ("rotor_omega_cmd_rad_s", "prefilter_input_rad_s", "rho", "x_ref"):
            assert np.asarray(getattr(a, name)) == pytest.approx(np.asarray(getattr(b, name)), rel=1e-9, abs=1e-9), \
                (k, name)
        assert a.rho_outside_box == b.rho_outside_box
        outside += a.rho_outside_box
    assert 0 < outside < 399  # the random states leave the box sometimes, and come back
