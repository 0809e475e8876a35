"""The compiled scheme-1 step (`autopilot.control.fast_controller`) equals the plain-float
`FeedbackFeedforward` it replaces, step after step, on random states and setpoints (both designs,
both feed-forward models, setpoint and trajectory modes, non-finite and unusual inputs), and keeps
the controller's attributes meaning what they meant."""
import math

import numpy as np
import pytest

from autopilot.control import fast_kernel
from autopilot.control.factory import make_controller
from autopilot.control.factory import SCHEMES
from autopilot.control.fast_controller import COMPILED
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from autopilot.control.reference import ReferenceGenerator
from quadrotor import frames
from quadrotor.airframe import BRESCIANI
from quadrotor.state import VehicleState
from tests.control.helpers import default_design, thesis_design
from thesis.scenario import thesis_scenario

DESIGNS = {"default": default_design(), "thesis": thesis_design()}
FIELDS = ("rotor_omega_cmd_rad_s", "prefilter_input_rad_s", "rho", "x_ref", "integrator_state")
REL = 1e-9


def _pair(design, scheme=1, **kw):
    fast = make_controller(scheme, design, BRESCIANI, ReferenceLimits(), 250.0, **kw)
    slow = make_controller(scheme, design, BRESCIANI, ReferenceLimits(), 250.0, fast=False, **kw)
    assert type(fast) is COMPILED[scheme] and type(slow) is SCHEMES[scheme] and isinstance(fast, SCHEMES[scheme])
    return fast, slow


def _state(k: int, rng) -> VehicleState:
    eta = rng.uniform(-0.9, 0.9, 3) * [1, 1, 3.5]
    return VehicleState(k * 4000, frames.quat_from_euler_zyx(*eta), rng.normal(scale=0.8, size=3),
                        np.array([rng.normal(), rng.normal(), -10.0 + rng.normal()]), rng.normal(scale=0.5, size=3))


def _setpoint(k: int, rng) -> AttitudeAltitudeSetpoint:
    phi, theta = rng.uniform(-1.4, 1.4, 2)  # beyond the tilt limit sometimes
    psi = rng.uniform(-7, 7)
    kind = k % 6
    if kind == 0:
        return AttitudeAltitudeSetpoint(phi, theta, psi, float(rng.uniform(0, 20)), float(rng.normal()))
    if kind == 1:
        return AttitudeAltitudeSetpoint(phi, theta, psi, None, float(rng.normal(scale=5)))
    if kind == 2:
        return AttitudeAltitudeSetpoint(phi, theta, psi, 11.0, 0.0, tuple(rng.normal(size=3)))
    if kind == 3:
        att = tuple(tuple(row) for row in rng.normal(size=(3, 5)))
        return AttitudeAltitudeSetpoint(phi, theta, psi, 12.0, 0.0, None, att, tuple(rng.normal(size=5)))
    if kind == 4:
        return AttitudeAltitudeSetpoint(phi, theta, psi, None, 0.5, None, None, tuple(rng.normal(size=5)))
    return AttitudeAltitudeSetpoint(phi, theta, psi, 9.0, 0.3)


def _assert_same(a, b, k):
    for field in FIELDS:
        got, ref = np.asarray(getattr(a, field), float), np.asarray(getattr(b, field), float)
        assert got.shape == ref.shape and got == pytest.approx(ref, rel=REL, abs=REL), (k, field)
    assert a.rho_outside_box == b.rho_outside_box and a.integrators_frozen == b.integrators_frozen, k


def _assert_same_state(fast, slow):
    for name in ("x", "x_ref", "u_ref", "acc_ref", "w_ref"):
        assert getattr(fast, name) == pytest.approx(getattr(slow, name), rel=REL, abs=REL), name
    assert fast.prefilter.xu == pytest.approx(slow.prefilter.xu, rel=REL, abs=REL)
    assert fast.integral.xi == pytest.approx(slow.integral.xi, rel=REL, abs=REL)
    for name in ("p", "v", "a", "j"):
        assert getattr(fast.generator, name) == pytest.approx(getattr(slow.generator, name), rel=REL, abs=REL)
    for name in ("steps", "invalid_input_count", "invalid_setpoint_count", "last_input_valid"):
        assert getattr(fast, name) == getattr(slow, name), name
    assert fast.integral.frozen_steps == slow.integral.frozen_steps
    assert fast.polytope.clip_count == slow.polytope.clip_count
    assert fast.setpoint_target.altitude_m == pytest.approx(slow.setpoint_target.altitude_m, rel=REL, abs=REL)
    assert fast._saturated == slow._saturated and fast.inverse.saturated == slow.inverse.saturated
    for name in ("reference_model_state", "reference_input"):
        if hasattr(slow, name):
            assert getattr(fast, name) == pytest.approx(getattr(slow, name), rel=REL, abs=REL), name


@pytest.mark.parametrize("name", sorted(DESIGNS))
@pytest.mark.parametrize("scheme, feedforward", [(1, "rigid"), (1, "design"), (2, "rigid"), (3, "rigid"),
                                                 (3, "design")])
def test_the_compiled_step_equals_the_plain_step_on_random_states_and_setpoints(name, scheme, feedforward):
    fast, slow = _pair(DESIGNS[name], scheme, feedforward=feedforward)
    rng = np.random.default_rng(7)
    s0, sp0 = _state(0, rng), _setpoint(0, rng)
    fast.reset(s0, sp0)
    slow.reset(s0, sp0)
    outside = frozen = 0
    for k in range(1, 1500):
        s, sp = _state(k, rng), _setpoint(k, rng)
        if k % 97 == 0:  # a non-finite measurement is held
            s = VehicleState(s.time_us, np.array([math.nan, 0, 0, 0]), s.omega_frd_rad_s, s.pos_ned_m, s.vel_ned_m_s)
        if k % 89 == 0:  # a non-finite setpoint: the last good one is held
            sp = AttitudeAltitudeSetpoint(math.nan, 0.0, 0.0, math.inf)
        if k % 83 == 0:
            sp = AttitudeAltitudeSetpoint(0.1, 0.0, 0.0, 10.0, 0.0, (0.0, math.nan, 0.0))
        hold = (k // 50) % 4 == 1
        fast.hold_integrators(hold)
        slow.hold_integrators(hold)
        a, b = fast.step(s, sp), slow.step(s, sp)
        _assert_same(a, b, k)
        outside += a.rho_outside_box
        frozen += a.integrators_frozen
        if k % 250 == 0:
            _assert_same_state(fast, slow)
        if k == 700:  # re-arming resets both
            fast.reset(s, sp)
            slow.reset(s, sp)
    _assert_same_state(fast, slow)
    assert 0 < outside < 1499 and fast.invalid_input_count >= 15 and fast.invalid_setpoint_count >= 30
    if DESIGNS[name].model.n_int:
        assert 50 < frozen < 1499


def test_scheme_2_with_the_design_model_reference_stays_plain():
    c = make_controller(2, DESIGNS["default"], BRESCIANI, ReferenceLimits(), 250.0, feedforward="design")
    assert type(c) is SCHEMES[2]


@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_the_compiled_step_equals_the_plain_step_on_a_trajectory(scheme):
    design = DESIGNS["default"]
    fast, slow = _pair(design, scheme, trajectory=thesis_scenario(1).trajectory())
    rng = np.random.default_rng(11)
    s0 = _state(0, rng)
    fast.reset(s0, AttitudeAltitudeSetpoint())
    slow.reset(s0, AttitudeAltitudeSetpoint())
    for k in range(1, 800):
        s = _state(k, rng)
        if k % 101 == 0:  # the trajectory's time then runs on the step count
            s = VehicleState(s.time_us, s.q_ned_frd, np.array([math.inf, 0, 0]), s.pos_ned_m, s.vel_ned_m_s)
        _assert_same(fast.step(s, AttitudeAltitudeSetpoint()), slow.step(s, AttitudeAltitudeSetpoint()), k)
    _assert_same_state(fast, slow)


def test_inputs_the_kernel_does_not_take_go_the_plain_way_with_the_same_result():
    fast, slow = _pair(DESIGNS["default"])
    rng = np.random.default_rng(5)
    s0 = _state(0, rng)
    sp = AttitudeAltitudeSetpoint(0.1, 0.0, 0.2, 10.0)
    fast.reset(s0, sp)
    slow.reset(s0, sp)
    for k in range(1, 60):
        s = _state(k, rng)
        if k % 3 == 0:  # lists instead of float64 arrays, a float32 quaternion, a wrong length
            s = VehicleState(s.time_us, s.q_ned_frd.tolist(), tuple(s.omega_frd_rad_s), list(s.pos_ned_m), s.vel_ned_m_s)
        elif k % 3 == 1:
            s = VehicleState(s.time_us, s.q_ned_frd.astype(np.float32), s.omega_frd_rad_s, s.pos_ned_m, s.vel_ned_m_s)
        if k == 10:
            s = VehicleState(s.time_us, np.zeros(5), s.omega_frd_rad_s, s.pos_ned_m, s.vel_ned_m_s)
        spk = sp if k % 4 else AttitudeAltitudeSetpoint(0.1, 0.0, "north", 10.0)  # not a number: held
        _assert_same(fast.step(s, spk), slow.step(s, spk), k)
    _assert_same_state(fast, slow)
    assert fast.invalid_setpoint_count == 14 and fast.invalid_input_count == slow.invalid_input_count >= 1


def test_the_state_backed_attributes_read_and_write_the_kernel_state():
    fast, _ = _pair(DESIGNS["default"])
    s = _state(0, np.random.default_rng(1))
    fast.reset(s, AttitudeAltitudeSetpoint(altitude_m=10.0))
    assert fast.integral.xi == [0.0, 0.0] and fast.steps == 0 and fast.last_input_valid
    fast.integral.xi = [0.25, -0.125]
    assert fast._S[fast_kernel.XI:fast_kernel.XI + 2].tolist() == [0.25, -0.125]
    e = fast.aug_error([0.0] * 8, [0.0] * 4, [0.0] * 8, [0.0] * 4)
    assert e[-2:].tolist() == [0.25, -0.125]
    assert np.shares_memory(fast.x, fast._S) and np.shares_memory(fast.prefilter.xu, fast._S)
    # the state-backed generator steps like the plain one
    gen, ref = fast.generator, ReferenceGenerator(ReferenceLimits(), fast.dt_s)
    ref.reset(np.array(gen.p), np.array(gen.v))
    target = np.array([[12.0, 0.5, 0, 0, 0], [0.3, 0, 0, 0, 0], [-0.2, 0, 0, 0, 0], [3.0, 0, 0, 0, 0]])
    for _ in range(50):
        gen.step(target)
        ref.step(target)
    for name in ("p", "v", "a", "j"):
        assert getattr(gen, name) == pytest.approx(getattr(ref, name), rel=1e-12, abs=1e-12)
    out = fast.step(s, AttitudeAltitudeSetpoint(altitude_m=10.0))
    assert fast.steps == 1 and out.integrator_state == tuple(fast.integral.xi)


def test_a_too_short_body_rate_feed_forward_raises_as_before():
    fast, slow = _pair(DESIGNS["default"])
    s = _state(0, np.random.default_rng(2))
    sp = AttitudeAltitudeSetpoint(altitude_m=10.0)
    fast.reset(s, sp)
    slow.reset(s, sp)
    bad = AttitudeAltitudeSetpoint(altitude_m=10.0, body_rate_ff_rad_s=(0.1, 0.2))
    with pytest.raises(ValueError):
        slow.step(s, bad)
    with pytest.raises(ValueError):
        fast.step(s, bad)


def test_normalised_controls_of_arrays_lists_and_specials():
    from autopilot.control_step import normalised_controls

    ref = lambda om: [0.0 if v != v else min(1.0, max(0.0, v / 800.0)) for v in np.asarray(om, float).tolist()]
    for om in (np.array([0.0, 400.0, 900.0, -5.0]), [math.nan, math.inf, -math.inf, 200], np.array([1, 2, 3, 4]),
               np.array([400.0, 1.0, 2.0, 3.0], dtype=np.float32)):
        got = normalised_controls(om, 800.0)
        assert got == ref(om) and all(type(v) is float for v in got)


def _vertex_gains_from_tables(kr, sym, n_v, n_u, n_aug):
    n_g, n_r = int(sym[0]), int(sym[1])
    idx = sym[2:2 + n_v]
    t_src = sym[2 + n_v:2 + n_v + n_g * n_aug].reshape(n_g, n_aug)
    t_sgn = sym[2 + n_v + n_g * n_aug:2 + n_v + 2 * n_g * n_aug].reshape(n_g, n_aug)
    p_src = sym[2 + n_v + 2 * n_g * n_aug:].reshape(n_g, n_u)
    out = np.empty((n_v, n_u, n_aug))
    for i in range(n_v):
        g, r = divmod(int(idx[i]), n_r)
        k_r = kr[r].reshape(n_u, n_aug)
        t = np.zeros((n_aug, n_aug))
        t[t_src[g], np.arange(n_aug)] = t_sgn[g]  # T[y, x] with (T' e)[x] = sgn e[y]
        out[i] = (k_r @ t.T)[p_src[g]]
    return out


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_the_gain_tables_give_back_every_vertex_gain(name):
    from autopilot.control.fast_controller import GAIN_SYMMETRY_TOL, gain_tables

    design = DESIGNS[name]
    sched = design.new_schedule()
    k = sched.vertex_gains
    kr, sym = gain_tables(sched, design.box.parameterisation, design.model.integrator_channels)
    assert int(sym[0]) == 4 and kr.shape[0] == k.shape[0] // 4  # three maps and the identity; quartered
    back = _vertex_gains_from_tables(kr, sym, *k.shape)
    assert np.abs(back - k).max() <= GAIN_SYMMETRY_TOL * np.abs(k).max()
    # gains that are not symmetric: every vertex stands for itself
    rng = np.random.default_rng(0)
    lopsided = type(sched)(sched.polytope, k * (1.0 + 1e-6 * rng.standard_normal(k.shape)))
    kr, sym = gain_tables(lopsided, design.box.parameterisation, design.model.integrator_channels)
    assert sym[0] == 1 and np.array_equal(_vertex_gains_from_tables(kr, sym, *k.shape), lopsided.vertex_gains)


def test_the_compiled_step_without_symmetry_tables_equals_the_plain_step_too():
    fast, slow = _pair(DESIGNS["default"])
    fast._use_tables(*fast_kernel.identity_tables(fast.schedule.vertex_gains))
    rng = np.random.default_rng(9)
    s0, sp0 = _state(0, rng), _setpoint(0, rng)
    fast.reset(s0, sp0)
    slow.reset(s0, sp0)
    for k in range(1, 300):
        s, sp = _state(k, rng), _setpoint(k, rng)
        _assert_same(fast.step(s, sp), slow.step(s, sp), k)


def test_normalised_controls_of_four_equal_the_loop_on_random_values():
    from autopilot.control_step import normalised_controls

    def ref(om):  # the loop the four are unrolled from
        out = []
        for v in np.asarray(om, float).tolist():
            c = v / 800.0 if v == v else 0.0
            out.append(0.0 if c < 0.0 else 1.0 if c > 1.0 else c)
        return out

    rng = np.random.default_rng(3)
    specials = (math.nan, math.inf, -math.inf, -0.0, 0.0, 800.0)
    for k in range(2000):
        om = rng.normal(loc=400.0, scale=500.0, size=4 if k % 5 else 5)
        om[k % om.size] = specials[k % 6] if k % 2 else om[k % om.size]
        got = normalised_controls(om, 800.0)
        assert repr(got) == repr(ref(om)), k
        for other in (om.astype(">f8"), np.repeat(om, 2)[::2]):  # not the float64 fast path (or strided)
            assert repr(normalised_controls(other, 800.0)) == repr(ref(other.ravel())), k


def test_setpoint_values_struct_does_not_pack_are_read_as_float_reads_them():
    """The common setpoint goes into the kernel's buffer through `struct` (numbers); one with a
    value struct refuses (text) takes `_pack` (float() of each value): bit for bit the same
    steps as the same setpoint in floats, and numpy scalars and ints pack as their floats."""
    a, _ = _pair(DESIGNS["default"])
    b, _ = _pair(DESIGNS["default"])
    rng = np.random.default_rng(8)
    s0 = _state(0, rng)
    a.reset(s0, AttitudeAltitudeSetpoint(0.1, 0.0, 0.2, 10.0))
    b.reset(s0, AttitudeAltitudeSetpoint(0.1, 0.0, 0.2, 10.0))
    for k in range(1, 40):
        s = _state(k, rng)
        phi, psi, alt = float(rng.normal(scale=0.2)), float(rng.normal()), (None if k % 3 == 0 else 10.0 + k % 2)
        odd = (repr(phi), np.float32(0.125), np.float64(psi), alt if alt is None else int(alt), True)[k % 5]
        fields = [phi, 0.125, psi, alt, 1.0]
        plain = list(fields)
        fields[k % 5] = odd
        if k % 5 == 3 and alt is None:
            fields[3] = None
        out_a = a.step(s, AttitudeAltitudeSetpoint(*fields))
        out_b = b.step(s, AttitudeAltitudeSetpoint(*plain))
        for field in FIELDS:
            got, want = np.asarray(getattr(out_a, field), float), np.asarray(getattr(out_b, field), float)
            assert np.array_equal(got, want), (k, field)
        assert out_a.integrator_state == out_b.integrator_state and a.invalid_setpoint_count == 0


@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_a_command_that_overflows_is_held_at_the_last_values_by_both_forms(scheme):
    """A finite but enormous estimate makes the law's sum overflow (inf - inf = nan): both forms
    fly the values they kept (w_ref; scheme 3's inverse its last input) instead of a NaN command."""
    fast, slow = _pair(DESIGNS["default"], scheme)
    rng = np.random.default_rng(5)
    s0, sp = _state(0, rng), AttitudeAltitudeSetpoint(0.1, -0.1, 0.2, 10.0, 0.0)
    fast.reset(s0, sp)
    slow.reset(s0, sp)
    for k in range(1, 200):
        s = _state(k, rng)
        if k % 20 == 0:
            s = VehicleState(s.time_us, s.q_ned_frd, np.array([1e306, -1e306, 1e306]),
                             np.array([1e307, -1e307, -1e307]), np.array([-1e306, 1e306, 1e306]))
        a, b = fast.step(s, sp), slow.step(s, sp)
        for field in FIELDS:  # NaN where the overflow left one (scheme 3's reference), in both
            np.testing.assert_allclose(np.asarray(getattr(a, field), float), np.asarray(getattr(b, field), float),
                                       rtol=REL, atol=REL, equal_nan=True, err_msg=f"{k} {field}")
        assert np.all(np.isfinite(a.rotor_omega_cmd_rad_s)) and np.all(np.isfinite(a.prefilter_input_rad_s)), k
    _assert_same_state(fast, slow)
