"""The in-process path: plant + controller object, no sockets."""
import math

import numpy as np
import pytest

from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from quadrotor.state import VehicleState
from quadrotor import frames
from quadrotor.airframe import BRESCIANI
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.simulate import simulate, substeps_per_period
from sitl.truth import vehicle_state_from_truth

HOVER = BRESCIANI.hover_omega_rad_s


class AltitudeRollPD:
    """A small PD loop on altitude and attitude through the mixer: enough to show closed-loop coupling."""

    def __init__(self):
        self.resets = 0
        self.seen_times = []

    def reset(self, state, setpoint):
        self.resets += 1

    def step(self, state: VehicleState, sp: AttitudeAltitudeSetpoint) -> ControlOutput:
        self.seen_times.append(state.time_us)
        phi, theta, psi = frames.euler_zyx_from_quat(state.q_ned_frd)
        alt, climb = -state.pos_ned_m[2], -state.vel_ned_m_s[2]
        m, g = BRESCIANI.mass_kg, BRESCIANI.gravity_m_s2
        thrust = m * (g + 4.0 * (sp.altitude_m - alt) - 3.0 * climb) / (math.cos(phi) * math.cos(theta))
        ixx, iyy, izz = BRESCIANI.inertia_diag_kg_m2
        w = state.omega_frd_rad_s
        tau = [ixx * (36 * (sp.phi_rad - phi) - 12 * w[0]), iyy * (36 * (sp.theta_rad - theta) - 12 * w[1]),
               izz * (9 * (sp.psi_rad - psi) - 6 * w[2])]
        sq = np.clip(BRESCIANI.omega_sq_from_wrench([thrust, *tau]), 0.0, None)
        u = np.sqrt(sq)
        return ControlOutput(u, u, rho=np.zeros(8), rho_outside_box=bool(abs(phi) > 1.0), x_ref=np.arange(12.0))


def test_closed_loop_reaches_setpoint_and_logs_every_period():
    plant = Plant("rigid", initial=InitialCondition(d_m=-1.0))
    ctl = AltitudeRollPD()
    sp = lambda t: AttitudeAltitudeSetpoint(phi_rad=0.2 if t >= 0.5 else 0.0, altitude_m=2.0)
    log = simulate(plant, ctl, sp, duration_s=4.0, control_hz=250)
    assert len(log) == 1000 and ctl.resets == 1
    assert np.array_equal(log.time_us, np.arange(1000) * 4000)
    assert ctl.seen_times == list(log.time_us)
    assert log.final.time_us == 4_000_000
    assert log.altitude_m[-1] == pytest.approx(2.0, abs=0.05)
    assert log.euler_rad[-1, 0] == pytest.approx(0.2, abs=0.01)
    assert log.setpoint[0, 0] == 0.0 and log.setpoint[-1, 0] == 0.2 and log.setpoint[-1, 3] == 2.0
    assert log.rotor_omega_cmd_rad_s.shape == (1000, 4) and log.rho.shape == (1000, 8) and log.x_ref.shape == (1000, 12)
    assert np.all(log.rotor_omega_cmd_rad_s <= BRESCIANI.omega_max_rad_s)
    # the rotor speeds lag the commands (motor time constant)
    assert not np.allclose(log.rotor_omega_rad_s, log.rotor_omega_cmd_rad_s)


def test_open_loop_equals_driving_the_plant_by_hand():
    class Constant:
        def reset(self, s, sp): pass
        def step(self, s, sp):
            return ControlOutput(np.array([HOVER + 1, HOVER, HOVER - 1, HOVER]), np.zeros(4), np.zeros(8), False)
    a = Plant("rigid", initial=InitialCondition(d_m=-5.0))
    log = simulate(a, Constant(), AttitudeAltitudeSetpoint(), 0.5)
    b = Plant("rigid", initial=InitialCondition(d_m=-5.0))
    b.advance([HOVER + 1, HOVER, HOVER - 1, HOVER], 500)
    assert a.x == b.x and np.array_equal(log.final.pos_ned_m, b.truth().pos_ned_m)


def test_bad_rates_and_nan_commands_fail_clearly():
    with pytest.raises(ValueError, match="integer multiple"):
        substeps_per_period(1000, 300)

    class Nan:
        def reset(self, s, sp): pass
        def step(self, s, sp):
            return ControlOutput(np.full(4, np.nan), np.zeros(4), np.zeros(8), False)
    with pytest.raises(ValueError, match="controller output at t"):
        simulate(Plant(), Nan(), AttitudeAltitudeSetpoint(), 0.1)


def test_vehicle_state_from_truth_copies_the_truth():
    t = Plant("rigid", initial=InitialCondition(d_m=-3.0, phi_rad=0.1, p_rad_s=0.2)).truth()
    s = vehicle_state_from_truth(t)
    assert s.time_us == t.time_us and np.array_equal(s.q_ned_frd, t.q_ned_frd)
    assert np.array_equal(s.pos_ned_m, [0, 0, -3.0]) and s.omega_frd_rad_s[0] == pytest.approx(0.2)
    s.pos_ned_m[0] = 99.0
    assert t.pos_ned_m[0] == 0.0
