"""Behaviour of the plant physics (both models), without any transport."""
import math

import numpy as np
import pytest

from quadrotor import frames
from quadrotor.airframe import BRESCIANI
from sitl.environment import Environment, Wind
from sitl.initial import InitialCondition, parse_initial_condition
from sitl.plant import Plant

HOVER = BRESCIANI.hover_omega_rad_s
NO_GROUND = Environment(ground_down_m=None)


def euler(plant):
    return np.array(frames.euler_zyx_from_quat(plant.truth().q_ned_frd))


@pytest.mark.parametrize("model", ["rigid", "thesis"])
def test_hover_at_hover_speed_stays_put(model):
    plant = Plant(model, initial=InitialCondition(d_m=-10.0))
    assert plant.command == pytest.approx([HOVER] * 4)
    plant.advance([HOVER] * 4, 3000)
    t = plant.truth()
    assert t.time_us == 3_000_000
    assert np.allclose(t.pos_ned_m, [0, 0, -10], atol=1e-9)
    assert np.allclose(t.vel_ned_m_s, 0.0, atol=1e-9)
    assert np.allclose(t.q_ned_frd, [1, 0, 0, 0], atol=1e-12)
    # an ideal accelerometer in hover reads -g along body z (FRD)
    assert np.allclose(t.specific_force_frd_m_s2, [0, 0, -BRESCIANI.gravity_m_s2], atol=1e-9)


def _free_rotation_plant():
    # aerodynamic coefficients negligible: no external torque, rotors held at constant speed
    vehicle = BRESCIANI.replace(thrust_coeff_n_s2=1e-22, drag_coeff_n_m_s2=1e-22)
    ic = InitialCondition(d_m=-1000.0, p_rad_s=1.0, q_rad_s=-2.0, r_rad_s=0.5, phi_rad=0.3, rotor_omega_rad_s=300.0)
    plant = Plant("rigid", vehicle=vehicle, environment=NO_GROUND, initial=ic)
    rotors = [300.0, 100.0, 300.0, 100.0]  # Or = -400 rad/s
    plant.x[plant.model.rotor] = rotors
    plant.set_command(rotors)
    return plant, vehicle


def _momenta(plant, vehicle):
    t = plant.truth()
    R = frames.dcm_frd_to_ned(t.q_ned_frd)
    inertia = vehicle.inertia_diag_kg_m2
    o = t.rotor_omega_rad_s
    h = np.array([0.0, 0.0, vehicle.j_tp_n_m_s2 * (o[1] + o[3] - o[0] - o[2])])
    body = inertia * t.omega_frd_rad_s
    energy = 0.5 * t.omega_frd_rad_s @ body
    return R @ (body + h), R @ body, energy


def test_free_rotation_conserves_total_angular_momentum_and_energy():
    plant, vehicle = _free_rotation_plant()
    total0, body0, energy0 = _momenta(plant, vehicle)
    for _ in range(10):
        plant.step(200)
        total, _, energy = _momenta(plant, vehicle)
        assert np.allclose(total, total0, rtol=0, atol=1e-9 * np.linalg.norm(total0))
        assert energy == pytest.approx(energy0, rel=1e-9)
    _, body, _ = _momenta(plant, vehicle)
    # the rotor momentum matters: the body's own momentum alone is not conserved
    assert np.linalg.norm(body - body0) > 1e-3 * np.linalg.norm(body0)


def _response(model, rotor_delta, duration_steps=200):
    plant = Plant(model, initial=InitialCondition(d_m=-10.0))
    plant.advance(np.full(4, HOVER) + np.asarray(rotor_delta, float), duration_steps)
    return plant


@pytest.mark.parametrize("model", ["rigid", "thesis"])
def test_roll_command_rolls_right_side_down_and_drifts_right(model):
    plant = _response(model, [0, -2, 0, 2])  # rotor 4 (left) faster than rotor 2 (right)
    t = plant.truth()
    phi, theta, psi = euler(plant)
    assert phi > 1e-2 and abs(theta) < 1e-3 * phi and abs(psi) < 1e-3 * phi
    right_axis_ned = frames.dcm_frd_to_ned(t.q_ned_frd)[:, 1]
    assert right_axis_ned[2] > 0  # the right arm points down
    assert t.omega_frd_rad_s[0] > 0 and t.vel_ned_m_s[1] > 0  # rolls right, drifts east


@pytest.mark.parametrize("model", ["rigid", "thesis"])
def test_pitch_command_rotor1_faster_pitches_nose_up_and_drifts_back(model):
    plant = _response(model, [2, 0, -2, 0])
    t = plant.truth()
    phi, theta, psi = euler(plant)
    assert theta > 1e-2 and abs(phi) < 1e-3 * theta
    nose_ned = frames.dcm_frd_to_ned(t.q_ned_frd)[:, 0]
    assert nose_ned[2] < 0  # the nose points up
    assert t.vel_ned_m_s[0] < 0  # thrust tilted back: moves south


@pytest.mark.parametrize("model", ["rigid", "thesis"])
def test_yaw_command_ccw_rotors_faster_yaws_clockwise_from_above(model):
    plant = _response(model, [3, -3, 3, -3])
    _, _, psi = euler(plant)
    assert psi > 1e-3 and plant.truth().omega_frd_rad_s[2] > 0


@pytest.mark.parametrize("model", ["rigid", "thesis"])
def test_more_thrust_climbs(model):
    t = _response(model, [5, 5, 5, 5]).truth()
    assert t.vel_ned_m_s[2] < -0.05 and t.altitude_m > 10.0


def test_models_agree_for_small_angles():
    plants = {m: Plant(m, initial=InitialCondition(d_m=-10.0, p_rad_s=0.01, q_rad_s=-0.006)) for m in ("rigid", "thesis")}
    for k in range(250):  # 1 s of slowly varying, slightly asymmetric commands (Or != 0)
        t = k / 250.0
        cmd = HOVER + 0.02 * np.array([1.5 * math.sin(3 * t) + 2, -2, 0.5 - 1.5 * math.sin(3 * t), math.cos(5 * t)])
        for p in plants.values():
            p.advance(cmd, 4)
    r, s = plants["rigid"].truth(), plants["thesis"].truth()
    angles_r, angles_s = np.array(frames.euler_zyx_from_quat(r.q_ned_frd)), np.array(frames.euler_zyx_from_quat(s.q_ned_frd))
    scale = np.max(np.abs(angles_r))
    assert scale > 0.01  # it did move; the models differ at second order in the angles
    assert np.max(np.abs(angles_r - angles_s)) < 0.02 * scale
    assert np.max(np.abs(r.omega_frd_rad_s - s.omega_frd_rad_s)) < 0.05 * np.max(np.abs(r.omega_frd_rad_s))
    assert np.allclose(r.pos_ned_m, s.pos_ned_m, atol=1e-3)


@pytest.mark.parametrize("model", ["rigid", "thesis"])
def test_ground_holds_the_vehicle_at_rest_with_zero_thrust(model):
    plant = Plant(model)  # on the ground, rotors stopped
    assert plant.command == [0.0] * 4
    plant.advance([0.0] * 4, 2000)
    t = plant.truth()
    assert np.array_equal(t.pos_ned_m, [0.0, 0.0, 0.0]) and np.array_equal(t.vel_ned_m_s, [0.0, 0.0, 0.0])
    assert np.allclose(t.specific_force_frd_m_s2, [0, 0, -BRESCIANI.gravity_m_s2])
    # below hover thrust it stays down, above it lifts off
    plant.advance([0.9 * HOVER] * 4, 500)
    assert plant.truth().pos_ned_m[2] == 0.0
    plant.advance([1.1 * HOVER] * 4, 500)
    assert plant.truth().pos_ned_m[2] < -0.05


def test_a_drop_ends_at_rest_on_the_ground_without_tunnelling_or_bouncing():
    plant = Plant("rigid", initial=InitialCondition(d_m=-2.0, vn_m_s=1.0, r_rad_s=1.0, rotor_omega_rad_s=0.0))
    downs = []
    for _ in range(300):
        plant.advance([0.0] * 4, 10)
        downs.append(plant.truth().pos_ned_m[2])
    assert max(downs) <= 0.0
    t = plant.truth()
    assert t.pos_ned_m[2] == 0.0
    assert np.allclose(t.vel_ned_m_s, 0.0, atol=1e-6) and np.allclose(t.omega_frd_rad_s, 0.0, atol=1e-6)


def test_quaternion_stays_unit_while_tumbling():
    plant = Plant("rigid", environment=NO_GROUND, initial=InitialCondition(p_rad_s=7.0, q_rad_s=-5.0, r_rad_s=3.0))
    rng = np.random.default_rng(1)
    for _ in range(100):
        plant.advance(rng.uniform(0, 500, 4), 20)
        q = plant.truth().q_ned_frd
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12 and q[0] >= 0.0


def test_rotor_lag_and_saturation():
    plant = Plant("rigid", initial=InitialCondition(d_m=-100.0, rotor_omega_rad_s=0.0))
    tau = BRESCIANI.motor_tau_s
    plant.advance([400.0, 400.0, 400.0, 400.0], int(round(tau * plant.physics_hz)))
    assert plant.truth().rotor_omega_rad_s == pytest.approx([400 * (1 - math.exp(-1))] * 4, rel=1e-6)
    plant.advance([1e4, -50.0, 250.0, 1e4], 1000)
    assert plant.command == [BRESCIANI.omega_max_rad_s, 0.0, 250.0, BRESCIANI.omega_max_rad_s]
    assert plant.truth().rotor_omega_rad_s == pytest.approx([500.0, 0.0, 250.0, 500.0], abs=1e-6)
    with pytest.raises(ValueError):
        plant.set_command([float("nan"), 0, 0, 0])


def test_zero_motor_time_constant_follows_the_command_at_once():
    plant = Plant("rigid", vehicle=BRESCIANI.replace(motor_tau_s=0.0), initial=InitialCondition(d_m=-10.0))
    plant.advance([300.0, 200.0, 100.0, 50.0], 1)
    assert list(plant.truth().rotor_omega_rad_s) == [300.0, 200.0, 100.0, 50.0]


def test_rk4_is_fourth_order():
    def final(hz):
        p = Plant("rigid", environment=NO_GROUND, physics_hz=hz, initial=InitialCondition(p_rad_s=2.0, q_rad_s=1.0, r_rad_s=-1.5, rotor_omega_rad_s=250.0))
        p.advance([260.0, 240.0, 255.0, 245.0], int(hz))  # 1 s
        return np.array(p.x)
    ref = final(4000)
    e1, e2 = np.linalg.norm(final(250) - ref), np.linalg.norm(final(500) - ref)
    assert 10.0 < e1 / e2 < 22.0


def test_drag_and_wind_push_the_vehicle_downwind():
    env = Environment(ground_down_m=None, drag_n_s_m=0.3, wind=Wind(steady_ned_m_s=(0.0, 3.0, 0.0)))
    plant = Plant("rigid", environment=env, initial=InitialCondition(d_m=-10.0))
    plant.advance([HOVER] * 4, 5000)
    t = plant.truth()
    assert t.vel_ned_m_s[1] > 1.0 and abs(t.vel_ned_m_s[0]) < 1e-9


def test_gusts_are_seeded_and_have_the_requested_spread():
    a, b, c = Wind(gust_std_m_s=1.0, seed=3), Wind(gust_std_m_s=1.0, seed=3), Wind(gust_std_m_s=1.0, seed=4)
    ts = np.arange(0, 600, 0.05)
    wa = np.array([a.velocity_ned_m_s(t) for t in ts])
    assert np.array_equal(wa, np.array([b.velocity_ned_m_s(t) for t in ts]))
    assert not np.array_equal(wa, np.array([c.velocity_ned_m_s(t) for t in ts]))
    assert np.allclose(wa.std(axis=0), 1.0, atol=0.25)


def test_initial_condition_parsing():
    ic = parse_initial_condition("alt=10, phi=0.1,omega=200")
    assert (ic.d_m, ic.phi_rad, ic.rotor_omega_rad_s) == (-10.0, 0.1, 200.0)
    assert parse_initial_condition("alt=3").rotor_speed(BRESCIANI, 0.0) == pytest.approx(HOVER)
    for bad in ("alt", "foo=1", "phi=x", "phi=nan"):
        with pytest.raises(ValueError):
            parse_initial_condition(bad)
