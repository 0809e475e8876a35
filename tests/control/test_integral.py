"""Integral action and its anti-windup: frozen while saturated or held, clamped, reset at arming,
the yaw error wrapped; in the controller and on the in-process plant."""
import math

import numpy as np
import pytest

from autopilot.control.factory import make_controller
from autopilot.control.integral import IntegralAction, IntegratorLimits
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from quadrotor.airframe import BRESCIANI
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.simulate import simulate
from tests.control.helpers import default_design, vehicle_state

DESIGN = default_design()
HOVER = np.array([0.0, 10.0, 0, 0, 0, 0, 0, 0.3])


def test_integrates_the_position_errors_of_its_channels_and_clamps():
    integ = IntegralAction(("z", "psi"), 0.01, IntegratorLimits(z_max_m_s=0.05, angle_max_rad_s=1.0))
    e = [9.0, 1.0, 9.0, 9.0, 9.0, 9.0, 9.0, -0.5]  # z error 1 m, psi error -0.5 rad; the rest ignored
    assert integ.update(e, held=False, saturated=False) == pytest.approx([0.01, -0.005])
    for _ in range(10):
        integ.update(e, held=False, saturated=False)
    assert integ.xi == pytest.approx([0.05, -0.055])  # z clamped at 0.05 m s, psi not yet
    integ.reset()
    assert integ.xi == [0.0, 0.0]
    with pytest.raises(ValueError):
        IntegralAction(("x",), 0.01)
    with pytest.raises(ValueError):
        IntegratorLimits(z_max_m_s=-1.0)


@pytest.mark.parametrize("held, saturated", [(True, False), (False, True), (True, True)])
def test_frozen_while_held_or_after_a_saturated_command(held, saturated):
    integ = IntegralAction(("z",), 0.01)
    integ.update([0, 1.0, 0, 0, 0, 0, 0, 0], held=False, saturated=False)
    for _ in range(20):
        integ.update([0, 1.0, 0, 0, 0, 0, 0, 0], held=held, saturated=saturated)
        assert integ.frozen
    assert integ.xi == pytest.approx([0.01]) and integ.frozen_steps == 20


def _controller(scheme=1):
    return make_controller(scheme, DESIGN, BRESCIANI, ReferenceLimits(), 250.0)


def test_the_controller_holds_its_integrators_while_told_and_resets_them_at_arming():
    c = _controller()
    sp = AttitudeAltitudeSetpoint(psi_rad=0.3, altitude_m=10.0)
    c.reset(vehicle_state(HOVER), sp)
    low = HOVER + np.array([0, -0.2, 0, 0, 0, 0, 0, 0])  # 20 cm below the setpoint
    c.hold_integrators(True)
    for k in range(50):
        out = c.step(vehicle_state(low, 4000 * k), sp)
        assert out.integrators_frozen and out.integrator_state == (0.0, 0.0)
    c.hold_integrators(False)
    out = c.step(vehicle_state(low, 4000 * 50), sp)
    assert not out.integrators_frozen and out.integrator_state[0] == pytest.approx(-0.2 * c.dt_s, rel=0.05)
    c.reset(vehicle_state(HOVER), sp)
    assert c.integral.xi == [0.0, 0.0]


def test_the_yaw_error_is_wrapped_before_it_is_integrated():
    c = _controller()
    x = HOVER.copy()
    x[7] = math.pi - 0.01
    sp = AttitudeAltitudeSetpoint(psi_rad=-math.pi + 0.01, altitude_m=10.0)
    c.reset(vehicle_state(x), AttitudeAltitudeSetpoint(psi_rad=float(x[7]), altitude_m=10.0))
    c.step(vehicle_state(x), sp)  # the reference starts on the state: 0.02 rad to go, across +-pi
    xi_psi = [c.step(vehicle_state(x, 4000 * k), sp).integrator_state[1] for k in range(1, 30)]
    assert all(abs(v) < 0.02 * 30 * c.dt_s for v in xi_psi) and xi_psi[-1] < 0.0  # x lags the reference


def test_saturated_rotors_freeze_the_integrators_in_flight():
    """Hover with OMEGA_MAX just above the plant's hover speed (a 1.3x heavier vehicle) and an
    altitude step: the rotors saturate during the climb, the integrators are frozen for those
    periods and the climb does not overshoot by more than with the integrators off."""
    ctl_vehicle = BRESCIANI.replace(omega_max_rad_s=300.0)
    plant_vehicle = ctl_vehicle.replace(mass_kg=1.3 * BRESCIANI.mass_kg)

    def fly(limits):
        plant = Plant(model="rigid", vehicle=plant_vehicle, initial=InitialCondition(d_m=-10.0))
        c = make_controller(1, DESIGN, ctl_vehicle, ReferenceLimits(), 250.0, integrator_limits=limits)
        log = simulate(plant, c, lambda t: AttitudeAltitudeSetpoint(altitude_m=10.0 if t < 1.0 else 15.0), 6.0)
        return log, c

    log, c = fly(IntegratorLimits())
    saturated = np.any(log.rotor_omega_cmd_rad_s >= 300.0 - 1e-9, axis=1)
    assert saturated.mean() > 0.02 and c.integral.frozen_steps >= saturated.sum() - 1
    overshoot = log.altitude_m.max() - 15.0
    log_off, _ = fly(IntegratorLimits(z_max_m_s=0.0, angle_max_rad_s=0.0))  # clamped to zero: no integral action
    assert overshoot < max(0.08, 1.5 * (log_off.altitude_m.max() - 15.0))
    assert abs(log.altitude_m[-1] - 15.0) < 0.04


def test_on_the_ground_the_held_integrators_do_not_wind_up():
    """Armed on the ground with a setpoint 0.3 m below it for 3 s (the error cannot be removed),
    then 2 m, on a 1.3x heavier vehicle: held while landed, the altitude integrator is 0 when the
    step comes, the climb does not overshoot (4 cm) and stays within 5 cm from 1.5 s after the
    step (the integrator then takes up the missing thrust)."""
    plant = Plant(model="rigid", vehicle=BRESCIANI.replace(mass_kg=1.3 * BRESCIANI.mass_kg),
                  initial=InitialCondition(d_m=0.0))
    c = _controller()
    xi_at_step = []
    step = c.step

    def landed_step(state, setpoint):  # the commander's land detector: on the ground below 0.3 m
        c.hold_integrators(-float(state.pos_ned_m[2]) < 0.3)
        out = step(state, setpoint)
        if abs(state.time_us * 1e-6 - 3.0) < 2e-3:
            xi_at_step.append(out.integrator_state[0])
        return out

    c.step = landed_step
    log = simulate(plant, c, lambda t: AttitudeAltitudeSetpoint(altitude_m=-0.3 if t < 3.0 else 2.0), 8.0)
    assert xi_at_step and abs(xi_at_step[0]) < 1e-9
    t = log.time_s - log.time_s[0]
    assert log.altitude_m.max() < 2.04
    assert np.all(np.abs(log.altitude_m[t >= 4.5] - 2.0) < 0.05)
