"""The three schemes as pure controller objects (stand-in gain: LQR at hover, see helpers)."""
import math

import numpy as np
import pytest

from autopilot.control.factory import UnknownScheme, make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from autopilot.control.limits import ReferenceLimits
from autopilot.control.model_reference import integrate_period
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.model import LpvModel, scheduling_vector
from quadrotor.vehicle import BRESCIANI
from tests.control.helpers import FrozenLqrSchedule, fly_design_model, vehicle_state


class StandInDesign:
    def __init__(self):
        self.schedule = FrozenLqrSchedule()
        self.box = SchedulingBox.wide()


DESIGN = StandInDesign()
HOVER = np.array([0.0, 10.0, 0, 0, 0, 0, 0, 0.3])


def controller(scheme, **kw):
    return make_controller(scheme, DESIGN, BRESCIANI, ReferenceLimits(), 250.0, **kw)


@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_hover_at_the_setpoint_commands_hover_and_stays(scheme):
    c = controller(scheme)
    sp = AttitudeAltitudeSetpoint(psi_rad=0.3, altitude_m=10.0)
    c.reset(vehicle_state(HOVER), sp)
    for k in range(50):
        out = c.step(vehicle_state(HOVER, 4000 * k), sp)
    assert isinstance(out, ControlOutput)
    assert np.allclose(out.rotor_omega_cmd_rad_s, BRESCIANI.hover_omega_rad_s, atol=1e-6)
    assert np.allclose(out.x_ref[:8], HOVER, atol=1e-9)
    assert not out.rho_outside_box


@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_setpoint_step_is_tracked_on_the_design_model(scheme):
    c = controller(scheme)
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


def test_scheme2_error_model_is_exact_when_the_plant_is_the_design_model():
    """Plant = design model in its LPV form, rho sampled per period: e[k+1] = Phi(rho_k) e[k] exactly.

    The reference (a large manoeuvre) does not enter the error: only A_aug(rho) + B_AUG K(rho) does.
    """
    model = LpvModel(BRESCIANI)
    c = controller(2)
    sp = AttitudeAltitudeSetpoint(phi_rad=0.5, theta_rad=-0.4, psi_rad=1.0, altitude_m=12.0)
    x = HOVER.copy()
    xu = np.full(4, BRESCIANI.hover_omega_rad_s)
    c.reset(vehicle_state(x), sp)
    c.reference_model_state[:8] += [0.2, 0.1, 0.3, 0.05, -0.2, -0.04, 0.1, 0.03]  # an initial error
    k_gain = DESIGN.schedule.k
    dt, decay = c.dt_s, c.prefilter.a
    errs, preds = [], []
    for k in range(500):
        e = np.concatenate([x, xu]) - c.reference_model_state
        out = c.step(vehicle_state(x, 4000 * k), sp)
        rho = scheduling_vector(x, xu)
        a = model.a_aug(rho)
        # the linear error model, integrated with the same scheme
        ex, eu = integrate_period(a[:8, :8], a[:8, 8:], np.zeros(8), e[:8], e[8:], k_gain @ e, decay, dt)
        preds.append(np.concatenate([ex, eu]))
        x, xu = integrate_period(a[:8, :8], a[:8, 8:], model.c, x, xu, out.prefilter_input_rad_s, decay, dt)
        assert np.allclose(xu, c.prefilter.xu, atol=1e-9)
        errs.append(np.concatenate([x, xu]) - c.reference_model_state)
    errs, preds = np.array(errs), np.array(preds)
    assert np.max(np.abs(errs - preds)) < 1e-9 * max(1.0, np.max(np.abs(errs)))
    assert np.linalg.norm(errs[0]) > 0.1  # a real initial error ...
    assert np.linalg.norm(errs[-1][:8]) < 0.05 * np.linalg.norm(errs[0][:8])  # ... that decays
    assert np.max(np.abs(x[[3, 5]] - [0.5, -0.4])) < 0.02  # while the manoeuvre is flown
