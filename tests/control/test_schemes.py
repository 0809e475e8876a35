"""The three schemes as pure controller objects, with the certified LMI designs (the default
integral design and the thesis'), and the certificate they carry."""
import math

import numpy as np
import pytest
import scipy.linalg

from autopilot.control.factory import UnknownScheme, make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from autopilot.control.limits import ReferenceLimits
from autopilot.control.readable import integrate_period
from autopilot.lpv.model import N_AUG, scheduling_vector
from autopilot.lpv.parameterisation import params_from_rho
from autopilot.lpv.verify import discrete_radius
from quadrotor.airframe import BRESCIANI
from tests.control.helpers import default_design, fly_design_model, thesis_design, vehicle_state

DESIGN = default_design()
THESIS = thesis_design()
DESIGNS = {"default": DESIGN, "thesis": THESIS}
HOVER = np.array([0.0, 10.0, 0, 0, 0, 0, 0, 0.3])
H = BRESCIANI.hover_omega_rad_s
RHO0 = np.array([H, H, H, H, 1.0, 0.0, 0.0, 0.0])


def controller(scheme, design=DESIGN, **kw):
    return make_controller(scheme, design, BRESCIANI, ReferenceLimits(), 250.0, **kw)


def test_the_designs_are_the_certified_ones():
    assert DESIGN.report.verified and THESIS.report.verified
    assert DESIGN.region.alpha is not None and DESIGN.region.alpha > 0
    assert DESIGN.model.integrator_channels == ("z", "psi") and DESIGN.model.prefilter_pole_rad_s == 50.0
    assert THESIS.model.n_int == 0 and THESIS.model.prefilter_pole_rad_s == 100.0


@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_hover_at_the_setpoint_commands_hover_and_stays(scheme):
    c = controller(scheme)
    sp = AttitudeAltitudeSetpoint(psi_rad=0.3, altitude_m=10.0)
    c.reset(vehicle_state(HOVER), sp)
    for k in range(50):
        out = c.step(vehicle_state(HOVER, 4000 * k), sp)
    assert isinstance(out, ControlOutput)
    assert np.allclose(out.rotor_omega_cmd_rad_s, H, atol=1e-6)
    assert np.allclose(out.x_ref[:8], HOVER, atol=1e-9)
    assert not out.rho_outside_box


@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_setpoint_step_is_tracked_on_the_design_model(scheme):
    c = controller(scheme, feedforward="design")
    sp = AttitudeAltitudeSetpoint(phi_rad=0.3, theta_rad=-0.2, psi_rad=0.8, altitude_m=11.0)
    xs, refs, cmds = fly_design_model(c, HOVER, 3.0, sp)
    assert np.allclose(xs[-1], [0, 11.0, 0, 0.3, 0, -0.2, 0, 0.8], atol=2e-3)
    assert np.max(np.abs(xs[:, 3] - refs[:, 3])) < math.radians(1.0)  # follows its smooth reference
    assert np.all((cmds > 0) & (cmds < BRESCIANI.omega_max_rad_s))


@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_non_finite_input_never_raises_and_holds_the_last_good_state(scheme):
    c = controller(scheme)
    sp = AttitudeAltitudeSetpoint(psi_rad=0.3, altitude_m=10.0)
    good = vehicle_state(HOVER)
    c.reset(good, sp)
    ref_out = c.step(good, sp)
    bad = type(good)(time_us=4000, q_ned_frd=np.array([np.nan, 0, 0, 0]), omega_frd_rad_s=np.array([np.inf, 0, 0]),
                     pos_ned_m=good.pos_ned_m, vel_ned_m_s=good.vel_ned_m_s)
    bad_sp = AttitudeAltitudeSetpoint(phi_rad=math.nan, altitude_m=math.inf)
    out = c.step(bad, bad_sp)
    assert np.all(np.isfinite(out.rotor_omega_cmd_rad_s)) and np.all(np.isfinite(out.prefilter_input_rad_s))
    assert np.allclose(out.rotor_omega_cmd_rad_s, ref_out.rotor_omega_cmd_rad_s, atol=1e-6)
    assert c.invalid_input_count == 1 and c.invalid_setpoint_count == 1 and not c.last_input_valid
    c.step(good, sp)
    assert c.last_input_valid


def test_factory_rejects_unknown_schemes():
    with pytest.raises(UnknownScheme):
        controller(4)
    assert issubclass(UnknownScheme, ValueError)


def test_two_controllers_never_share_schedule_buffers():
    a, b = controller(1), controller(1)
    assert a.schedule is not b.schedule and a.schedule is not DESIGN.schedule
    kind = DESIGN.box.parameterisation
    rho_a = params_from_rho(kind, RHO0)
    rho_b = params_from_rho(kind, np.array([300.0, 250.0, 290.0, 260.0, 0.5, 0.4, -0.3, 0.2]))
    ka = a.schedule.gain(rho_a).copy()
    b.schedule.gain(rho_b)
    assert np.array_equal(a.schedule.gain(rho_a), ka)  # b's evaluation did not touch a's buffers
    assert not np.allclose(b.schedule.gain(rho_b), ka)


def _zoh_closed_loop_rate(design, rho, dt):
    """Predicted decay rate of the discrete loop e[k+1] = (Phi + Gamma K(p)) e[k] as the controller
    runs it (ZOH of w, the integrators forward Euler)."""
    p = params_from_rho(design.box.parameterisation, rho)
    k = design.new_schedule().gain(p)
    radius = discrete_radius(design.model.a_aug(p), design.model.b_aug, k, dt, design.model.integrator_positions)
    return -math.log(radius) / dt


def _plant_input(c, out):
    """What the frozen plant's rotor model receives: the command (the motor as prefilter) or the
    prefilter input (the thesis' filter is part of the augmented plant)."""
    return out.rotor_omega_cmd_rad_s if c.motor_prefilter else out.prefilter_input_rad_s


@pytest.mark.parametrize("name", sorted(DESIGNS))
@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_tracking_error_of_the_frozen_linear_plant_decays_at_the_certified_rate(scheme, name):
    """Plant: the design model frozen at hover, x' = A(rho0) x + B(rho0) u + c, its rotor state
    the prefilter's (w held over the period; with the motor as prefilter the rotor follows the
    command). From a small initial error, the certificate's Lyapunov function of the full error
    e = [x - x_sp; u - u_hover; xi], V = e' X^-1 e, must fall in every period at the certified rate
    2 alpha (2 % for the zero-order hold), and over [2, 9] / alpha at the rate the discretised
    closed loop (integrators included) predicts (10 %): a gain from another region, a scaled gain
    or an integrator run another way gives another rate and fails. (||e|| itself is not monotone:
    the slowest certified modes are a complex pair.)"""
    design = DESIGNS[name]
    alpha = design.region.alpha
    a = design.model.a_aug(params_from_rho(design.box.parameterisation, RHO0))
    a8, b8, c8 = a[:8, :8], a[:8, 8:12], design.model.c
    c = controller(scheme, design)
    dt, decay = c.dt_s, c.prefilter.a
    predicted = _zoh_closed_loop_rate(design, RHO0, dt)
    assert predicted >= alpha
    sp = AttitudeAltitudeSetpoint(psi_rad=0.3, altitude_m=10.0)
    target = np.concatenate([HOVER, np.full(4, H), np.zeros(design.model.n_int)])
    p_lyap = np.linalg.inv(design.x_lyap)
    c.reset(vehicle_state(HOVER), sp)
    x = HOVER + np.array([2e-3, 1e-3, 3e-3, 2e-3, -2e-3, 1e-3, 1e-3, 2e-3])  # the plant starts off the setpoint
    xu = np.full(4, H)
    n = int(round(10.0 / alpha / dt))  # windows scale with 1/alpha
    v = np.zeros(n)
    for k in range(n):
        out = c.step(vehicle_state(x, 4000 * k), sp)
        x, xu = integrate_period(a8, b8, c8, x, xu, _plant_input(c, out), decay, dt)
        e = np.concatenate([x, xu, out.integrator_state]) - target
        v[k] = e @ p_lyap @ e
    assert v[-1] < 1e-6 * v[0] or v[-1] < 1e-16  # to zero
    i_a, i_b = int(round(2.0 / alpha / dt)), int(round(9.0 / alpha / dt))
    measured = -math.log(v[i_b] / v[i_a]) / (2.0 * (i_b - i_a) * dt)
    if scheme == 2:
        # scheme 2's reference model starts on the measured state, so the plant-to-model error is
        # ~0 from the start (its exactness is tested separately) and what decays here is the
        # reference model's own approach to the setpoint: it must not be slower than certified
        assert measured >= 0.9 * predicted
    else:
        per_step = -np.diff(np.log(v)) / (2.0 * dt)
        assert per_step.min() >= 0.98 * alpha
        assert measured == pytest.approx(predicted, rel=0.10)


def test_the_common_lyapunov_function_decays_under_arbitrarily_fast_switching():
    """The certificate itself, checked on the linear error system e' = A_cl(p(t)) e with p(t)
    jumping every 4 ms to a random vertex or interior point of the box (exact: e(t + dt) =
    expm(A_cl dt) e): V = e' X^-1 e must decay at least as e^{-2 alpha t} at every instant, for
    every run; a design whose vertices are not all certified (one gain flipped) must not."""
    rng = np.random.default_rng(7)
    model, poly, gains = DESIGN.model, DESIGN.polytope, DESIGN.vertex_gains
    alpha = DESIGN.region.alpha
    p_lyap = np.linalg.inv(DESIGN.x_lyap)
    dt = 0.004

    def worst_excess(vertex_gains, runs=4, steps=200):
        worst = -np.inf
        for _ in range(runs):
            e = rng.standard_normal(model.n_aug) * DESIGN.state_scaling ** -1
            v0 = e @ p_lyap @ e
            for k in range(1, steps + 1):
                p = poly.vertices[rng.integers(poly.n_vertices)] if rng.random() < 0.5 else \
                    rng.uniform(poly.lower, poly.upper)
                kp = np.tensordot(poly.weights(p), vertex_gains, axes=1)
                e = scipy.linalg.expm((model.a_aug(p) + model.b_aug @ kp) * dt) @ e
                worst = max(worst, math.log((e @ p_lyap @ e) / v0) + 2.0 * alpha * (1.0 - 1e-6) * k * dt)
        return worst

    assert worst_excess(gains) <= 0.0
    bad = gains.copy()
    bad[:, :, N_AUG:] *= -3.0  # every integrator gain of the wrong sign
    assert worst_excess(bad, runs=2) > 0.0


@pytest.mark.parametrize("name, settles", [("default", True), ("thesis", False)])
def test_a_constant_disturbance_leaves_no_altitude_or_yaw_error_with_integrators(name, settles):
    """Scheme 1 on the frozen linear plant with a constant input disturbance (the plant 10 %
    heavier than the model: -0.1 g on z''; a yaw torque bias on psi''): the integral design drives
    the altitude and yaw errors to zero, the thesis' design keeps a steady error."""
    design = DESIGNS[name]
    a = design.model.a_aug(params_from_rho(design.box.parameterisation, RHO0))
    a8, b8 = a[:8, :8], a[:8, 8:12]
    c_plant = design.model.c.copy()
    c_plant[0] -= 0.1 * BRESCIANI.gravity_m_s2
    c_plant[6] += 0.05  # rad/s²
    c = controller(1, design)
    sp = AttitudeAltitudeSetpoint(psi_rad=0.3, altitude_m=10.0)
    c.reset(vehicle_state(HOVER), sp)
    x, xu = HOVER.copy(), np.full(4, H)
    for k in range(int(15.0 / c.dt_s)):
        out = c.step(vehicle_state(x, 4000 * k), sp)
        x, xu = integrate_period(a8, b8, c_plant, x, xu, _plant_input(c, out), c.prefilter.a, c.dt_s)
    e_z, e_psi = abs(x[1] - HOVER[1]), abs(x[7] - HOVER[7])
    if settles:
        assert e_z < 1e-5 and e_psi < 1e-5
    else:
        assert e_z > 1e-3 and e_psi > 1e-4


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_scheme2_error_model_is_exact_when_the_plant_is_the_design_model(name):
    """Plant = design model in its LPV form, rho sampled per period: e[k+1] = Phi(p_k) e[k] exactly,
    the integrators xi[k+1] = xi[k] + dt (x - x̂)_c[k] included.

    The reference (a large manoeuvre) does not enter the error: only A_big(p) + B K(p) does.
    The controller inverts the design model (`feedforward="design"`: the design-model reference).
    """
    design = DESIGNS[name]
    model = design.model
    c = controller(2, design, feedforward="design")
    gains = design.new_schedule()
    sp = AttitudeAltitudeSetpoint(phi_rad=0.5, theta_rad=-0.4, psi_rad=1.0, altitude_m=12.0)
    x = HOVER.copy()
    xu = np.full(4, H)
    c.reset(vehicle_state(x), sp)
    c.reference_model_state[:8] += [0.02, 0.01, 0.03, 0.005, -0.02, -0.004, 0.01, 0.003]  # an initial error
    dt, decay = c.dt_s, c.prefilter.a
    xi = np.zeros(model.n_int)
    errs, preds = [], []
    for k in range(500):
        e = np.concatenate([x, xu]) - c.reference_model_state
        out = c.step(vehicle_state(x, 4000 * k), sp)
        rho = scheduling_vector(x, xu)
        p = params_from_rho(design.box.parameterisation, rho)
        a = model.a_aug(p)
        # the linear error model, integrated with the same scheme
        fb = gains.feedback(p, np.concatenate([e, xi]))
        ex, eu = integrate_period(a[:8, :8], a[:8, 8:12], np.zeros(8), e[:8], e[8:], fb, decay, dt)
        preds.append(np.concatenate([ex, eu]))
        xi = xi + dt * e[list(model.integrator_positions)]
        assert np.allclose(out.integrator_state, xi, rtol=1e-9, atol=1e-12)
        x, xu = integrate_period(a[:8, :8], a[:8, 8:12], model.c, x, xu, _plant_input(c, out), decay, dt)
        assert np.allclose(xu, c.prefilter.xu, atol=1e-9)
        errs.append(np.concatenate([x, xu]) - c.reference_model_state)
    errs, preds = np.array(errs), np.array(preds)
    assert np.max(np.abs(errs - preds)) < 1e-8 * max(1.0, np.max(np.abs(errs)))
    assert np.linalg.norm(errs[0]) > 0.01  # a real initial error ...
    assert np.linalg.norm(errs[-1][:8]) < 0.05 * np.linalg.norm(errs[0][:8])  # ... that decays
    assert np.max(np.abs(x[[3, 5]] - [0.5, -0.4])) < 0.02  # while the manoeuvre is flown


def test_the_frozen_loops_with_another_motor():
    """With the motor as prefilter, the loop whose real motor has the modelled time constant is
    the verified one (same spectral radius at every vertex); with a real motor from 0 (ideal) to
    2.5x the modelled one every frozen vertex loop stays stable (not certified: a necessary
    condition; flights tolerate up to ~45 ms, docs/lpv_design.md §5), and far beyond it does not."""
    from autopilot.lpv.verify import motor_mismatch_radius

    model, poly, gains = DESIGN.model, DESIGN.polytope, DESIGN.vertex_gains
    tau, dt = BRESCIANI.motor_tau_s, 1.0 / 250.0
    nominal = discrete_radius(np.array([model.a_aug(v) for v in poly.vertices]), model.b_aug, gains, dt,
                              model.integrator_positions)
    assert max(motor_mismatch_radius(model, v, k, dt, tau) for v, k in zip(poly.vertices, gains)) == \
        pytest.approx(nominal, abs=1e-9)
    for plant_tau in (0.0, 0.5 * tau, 2.5 * tau):
        assert max(motor_mismatch_radius(model, v, k, dt, plant_tau) for v, k in zip(poly.vertices[::7], gains[::7])) < 1.0
    assert max(motor_mismatch_radius(model, v, k, dt, 1.0) for v, k in zip(poly.vertices[::7], gains[::7])) > 1.0
