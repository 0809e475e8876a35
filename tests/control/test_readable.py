"""Every fast plain-float operation of the control step equals its readable numpy form on random
inputs, and a whole scheme-1 step equals the step composed of those forms (for the default
design: thrust-gain parameters, integrators, the motor as prefilter; and for the thesis')."""
import math

import numpy as np
import pytest

from autopilot.control import readable
from autopilot.control.factory import make_controller
from autopilot.control.integral import IntegralAction, IntegratorLimits
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from autopilot.control.lpv_controller import LpvController
from autopilot.control.motor_lag import MotorLagCompensator
from autopilot.control.prefilter import DiscretePrefilter
from autopilot.control.rigid_model_step import RigidModelStep
from autopilot.control.state import scheduling_values
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.design import DESIGN_PRESETS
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


def test_motor_prefilter_advance_equals_its_numpy_form():
    pf = DiscretePrefilter(50.0, 0.004, 500.0, clip_input=True)
    for _ in range(500):
        xu = RNG.uniform(0.0, 500.0, 4)
        w = RNG.uniform(-2000.0, 2500.0, 4)
        pf.xu[:] = xu
        got = pf.advance(w.tolist())
        ref_xu, ref_c = readable.motor_prefilter_advance(xu, w, pf.a, 500.0)
        assert got == pytest.approx(ref_xu, rel=1e-15, abs=1e-12)
        assert pf.last_command == pytest.approx(ref_c, rel=1e-15, abs=1e-12)


def test_integral_update_equals_its_numpy_form():
    lim = IntegratorLimits(z_max_m_s=0.3, angle_max_rad_s=0.05)
    for channels in (("z", "psi"), ("z", "phi", "theta", "psi"), ("theta",)):
        integ = IntegralAction(channels, 0.004, lim)
        xi = np.zeros(len(channels))
        xi_max = np.array([lim.for_channel(c) for c in channels])
        clamped = 0
        for k in range(400):
            e = RNG.normal(scale=20.0, size=8)
            if k % 13 == 0:
                e[RNG.integers(8)] = math.nan
            held, sat = bool(k % 5 == 0), bool(k % 7 == 0)
            got = list(integ.update(e.tolist(), held, sat))
            xi = readable.integral_update(xi, e, integ.positions, 0.004, xi_max, held or sat)
            assert got == pytest.approx(xi, rel=1e-15, abs=1e-15) and integ.frozen == (held or sat)
            clamped += int(np.any(np.abs(xi) == xi_max))
        assert clamped > 0  # the clamps were reached


def test_rigid_model_step_equals_its_numpy_form():
    step = RigidModelStep(BRESCIANI, 0.004, math.exp(-0.004 / 0.02))
    for _ in range(300):
        x = RNG.normal(size=8) * [2, 5, 1, 0.8, 1, 0.8, 1, 3]
        o = RNG.uniform(50, 500, 4)
        assert step.acceleration(x.tolist(), o.tolist()) == pytest.approx(
            readable.rigid_acceleration(x, o, BRESCIANI), rel=1e-12, abs=1e-9)
        w = RNG.uniform(0, 500, 4)
        z = np.concatenate([x, o])
        step.advance(z, w.tolist())
        xn, un = readable.integrate_rigid_period(x, o, w, step.decay, 0.004, BRESCIANI)
        assert z == pytest.approx(np.concatenate([xn, un]), rel=1e-12, abs=1e-12)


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
    ctrl = make_controller(1, _design("default"), BRESCIANI, ReferenceLimits(), 250.0)
    for _ in range(300):
        x, x_ref = RNG.normal(size=(2, 8)) * 4.0
        xu, u_ref = RNG.uniform(0, 500, (2, 4))
        ctrl.integral.xi = RNG.normal(size=2).tolist()
        got = ctrl.aug_error(x.tolist(), xu.tolist(), x_ref.tolist(), u_ref.tolist()).copy()
        assert got == pytest.approx(readable.aug_error(x, xu, x_ref, u_ref, ctrl.integral.xi), rel=1e-15, abs=1e-15)


def _design(name: str):
    from autopilot.lpv.design import load_or_synthesize

    box, options = DESIGN_PRESETS[name]
    return load_or_synthesize(BRESCIANI, box, options=options)


def _state(k: int, rng) -> VehicleState:
    eta = rng.uniform(-0.8, 0.8, 3)
    return VehicleState(k * 4000, frames.quat_from_euler_zyx(*eta), rng.normal(scale=0.8, size=3),
                        np.array([0.0, 0.0, -10.0 + rng.normal()]), rng.normal(scale=0.5, size=3))


@pytest.mark.parametrize("name", sorted(DESIGN_PRESETS))
def test_a_whole_scheme1_step_equals_the_step_composed_of_the_readable_forms(name):
    design = _design(name)
    fast = make_controller(1, design, BRESCIANI, ReferenceLimits(), 250.0)
    sched = design.new_schedule()
    slow = readable.ReadableFeedbackFeedforward(sched, sched.polytope, fast.model, BRESCIANI, ReferenceLimits(), 250.0)
    assert isinstance(fast, LpvController) and type(fast).step is not type(slow).step
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    sp = AttitudeAltitudeSetpoint(0.3, -0.2, 0.5, 11.0, 0.2, (0.1, -0.2, 0.3))
    fast.reset(_state(0, rng_a), sp)
    slow.reset(_state(0, rng_b), sp)
    outside = frozen = 0
    for k in range(1, 400):
        s_a, s_b = _state(k, rng_a), _state(k, rng_b)
        if k == 200:  # a non-finite measurement is held, in both
            s_a = s_b = VehicleState(k * 4000, np.array([math.nan, 0, 0, 0]), s_a.omega_frd_rad_s, s_a.pos_ned_m,
                                     s_a.vel_ned_m_s)
        landed = 100 <= k < 120  # the integrators held for a while
        fast.hold_integrators(landed)
        slow.hold_integrators(landed)
        a, b = fast.step(s_a, sp), slow.step(s_b, sp)
        for field in ("rotor_omega_cmd_rad_s", "prefilter_input_rad_s", "rho", "x_ref", "integrator_state"):
            assert np.asarray(getattr(a, field)) == pytest.approx(np.asarray(getattr(b, field)), rel=1e-9,
                                                                  abs=1e-9), (k, field)
        assert a.rho_outside_box == b.rho_outside_box and a.integrators_frozen == b.integrators_frozen
        outside += a.rho_outside_box
        frozen += a.integrators_frozen
    assert 0 < outside < 399  # the random states leave the box sometimes, and come back
    if design.model.n_int:
        assert len(a.integrator_state) == design.model.n_int
        assert 20 <= frozen < 399  # held, and frozen after saturated commands, not always
