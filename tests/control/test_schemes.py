"""The three schemes as pure controller objects, with the certified default LMI design."""
import math

import numpy as np
import pytest
import scipy.linalg

from autopilot.control.factory import UnknownScheme, make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from autopilot.control.limits import ReferenceLimits
from autopilot.control.readable import integrate_period
from autopilot.lpv.model import B_AUG, LpvModel, scheduling_vector
from quadrotor.airframe import BRESCIANI
from tests.control.helpers import default_design, fly_design_model, vehicle_state

DESIGN = default_design()
HOVER = np.array([0.0, 10.0, 0, 0, 0, 0, 0, 0.3])
H = BRESCIANI.hover_omega_rad_s


def controller(scheme, **kw):
    return make_controller(scheme, DESIGN, BRESCIANI, ReferenceLimits(), 250.0, **kw)


def test_the_design_is_the_certified_one():
    assert DESIGN.report.verified
    assert DESIGN.region.alpha is not None and DESIGN.region.alpha > 0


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
    rho_a = np.array([H, H, H, H, 1.0, 0.0, 0.0, 0.0])
    rho_b = np.array([400.0, 150.0, 300.0, 120.0, 0.5, 0.4, -0.3, 0.2])
    ka = a.schedule.gain(rho_a).copy()
    b.schedule.gain(rho_b)
    assert np.array_equal(a.schedule.gain(rho_a), ka)  # b's evaluation did not touch a's buffers
    assert not np.allclose(b.schedule.gain(rho_b), ka)


def _zoh_closed_loop_rate(rho, dt):
    """Predicted decay rate of the discrete loop e[k+1] = (Phi + Gamma K(rho)) e[k] (ZOH of w)."""
    a = DESIGN.model.a_aug(rho)
    big = np.zeros((16, 16))
    big[:12, :12], big[:12, 12:] = a, B_AUG
    ez = scipy.linalg.expm(big * dt)
    k = DESIGN.new_schedule().gain(rho)
    return -math.log(np.max(np.abs(np.linalg.eigvals(ez[:12, :12] + ez[:12, 12:] @ k)))) / dt


@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_tracking_error_of_the_frozen_linear_plant_decays_at_the_certified_rate(scheme):
    """Plant: the augmented design model frozen at hover, x_aug' = A_aug(rho0) x_aug + B_AUG w + c_aug
    (w held over the period). From a small initial error the error to the hover setpoint must decay
    like C e^{-alpha t} with alpha the design region's (the half-plane LMI), at the rate that the
    discretised closed loop A_aug(rho0) + B_AUG K(rho0) predicts (10 %): a gain from another region
    or a scaled gain gives another rate and fails."""
    alpha = DESIGN.region.alpha
    rho0 = np.array([H, H, H, H, 1.0, 0.0, 0.0, 0.0])
    a = DESIGN.model.a_aug(rho0)
    a8, b8, c8 = a[:8, :8], a[:8, 8:], DESIGN.model.c
    c = controller(scheme)
    dt, decay = c.dt_s, c.prefilter.a
    predicted = _zoh_closed_loop_rate(rho0, dt)
    assert predicted >= alpha
    sp = AttitudeAltitudeSetpoint(psi_rad=0.3, altitude_m=10.0)
    target = np.concatenate([HOVER, np.full(4, H)])
    c.reset(vehicle_state(HOVER), sp)
    x = HOVER + np.array([2e-3, 1e-3, 3e-3, 2e-3, -2e-3, 1e-3, 1e-3, 2e-3])  # the plant starts off the setpoint
    xu = np.full(4, H)
    # windows scale with 1/alpha: the slowest certified mode must dominate the late window
    t_end = 10.0 / alpha
    n = int(round(t_end / dt))
    err = np.zeros(n)
    for k in range(n):
        out = c.step(vehicle_state(x, 4000 * k), sp)
        x, xu = integrate_period(a8, b8, c8, x, xu, out.prefilter_input_rad_s, decay, dt)
        err[k] = np.linalg.norm(np.concatenate([x, xu]) - target)
    t = (np.arange(n) + 1) * dt
    assert err[-1] < 1e-3 * err[0] or err[-1] < 1e-8  # to zero
    # envelope: after a transient of 2/alpha, ||e(t)|| <= C e^{-alpha t} with C fitted there
    t0 = 2.0 / alpha
    tail = t >= t0
    c_fit = err[tail][0] * math.exp(alpha * t0)
    assert np.all(err[tail] <= 1.05 * c_fit * np.exp(-alpha * t[tail]))
    # the measured rate over [5, 9] / alpha is the predicted one
    i_a, i_b = int(round(5.0 / alpha / dt)) - 1, int(round(9.0 / alpha / dt)) - 1
    measured = -math.log(err[i_b] / err[i_a]) / (4.0 / alpha)
    if scheme == 2:
        # scheme 2's reference model starts on the measured state, so the plant-to-model error is
        # ~0 from the start (its exactness is tested separately) and what decays here is the
        # reference model's own approach to the setpoint: it must not be slower than certified
        assert measured >= 0.9 * predicted
    else:
        assert measured == pytest.approx(predicted, rel=0.10)


def test_scheme2_error_model_is_exact_when_the_plant_is_the_design_model():
    """Plant = design model in its LPV form, rho sampled per period: e[k+1] = Phi(rho_k) e[k] exactly.

    The reference (a large manoeuvre) does not enter the error: only A_aug(rho) + B_AUG K(rho) does.
    The controller inverts the design model (`feedforward="design"`, no rigid-body correction).
    """
    model = LpvModel(BRESCIANI)
    c = controller(2, feedforward="design")
    gains = DESIGN.new_schedule()
    sp = AttitudeAltitudeSetpoint(phi_rad=0.5, theta_rad=-0.4, psi_rad=1.0, altitude_m=12.0)
    x = HOVER.copy()
    xu = np.full(4, H)
    c.reset(vehicle_state(x), sp)
    c.reference_model_state[:8] += [0.02, 0.01, 0.03, 0.005, -0.02, -0.004, 0.01, 0.003]  # an initial error
    dt, decay = c.dt_s, c.prefilter.a
    errs, preds = [], []
    for k in range(500):
        e = np.concatenate([x, xu]) - c.reference_model_state
        out = c.step(vehicle_state(x, 4000 * k), sp)
        rho = scheduling_vector(x, xu)
        a = model.a_aug(rho)
        # the linear error model, integrated with the same scheme
        ex, eu = integrate_period(a[:8, :8], a[:8, 8:], np.zeros(8), e[:8], e[8:], gains.feedback(rho, e),
                                  decay, dt)
        preds.append(np.concatenate([ex, eu]))
        x, xu = integrate_period(a[:8, :8], a[:8, 8:], model.c, x, xu, out.prefilter_input_rad_s, decay, dt)
        assert np.allclose(xu, c.prefilter.xu, atol=1e-9)
        errs.append(np.concatenate([x, xu]) - c.reference_model_state)
    errs, preds = np.array(errs), np.array(preds)
    assert np.max(np.abs(errs - preds)) < 1e-8 * max(1.0, np.max(np.abs(errs)))
    assert np.linalg.norm(errs[0]) > 0.01  # a real initial error ...
    assert np.linalg.norm(errs[-1][:8]) < 0.05 * np.linalg.norm(errs[0][:8])  # ... that decays
    assert np.max(np.abs(x[[3, 5]] - [0.5, -0.4])) < 0.02  # while the manoeuvre is flown
