"""Sensor models and the HIL bridge, in process (pack -> parse round trips through pymavlink)."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from quadrotor import frames
from quadrotor.airframe import BRESCIANI
from sitl.hil_bridge import (
    FIELDS_ACCEL, FIELDS_BARO, FIELDS_GYRO, FIELDS_MAG, HilCodec, rotor_command_from_controls,
    vehicle_state_from_hil_state_quaternion,
)
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.sampler import RateGate
from sitl.sensors import NOISELESS, REALISTIC, Home, SensorSuite, isa_pressure_pa
from sitl.truth import vehicle_state_from_truth

HOME = Home()


def _truth():
    plant = Plant("rigid", initial=InitialCondition(n_m=12.0, e_m=-7.0, d_m=-20.0, vn_m_s=1.5, ve_m_s=-0.5, vd_m_s=0.25,
                                                    phi_rad=0.2, theta_rad=-0.1, psi_rad=1.0, p_rad_s=0.3))
    plant.step(3)
    return plant.truth()


def _roundtrip(codec, data):
    peer = mavlink.MAVLink(None, 1, 1)
    msgs = peer.parse_buffer(data)
    assert len(msgs) == 1
    return msgs[0]


def test_noiseless_sensors_read_the_truth():
    t = _truth()
    s = SensorSuite(NOISELESS)
    imu = s.imu(t)
    assert imu.accel_frd_m_s2 == pytest.approx(tuple(t.specific_force_frd_m_s2), abs=1e-12)
    assert imu.gyro_frd_rad_s == pytest.approx(tuple(t.omega_frd_rad_s), abs=1e-12)
    mag = np.array(s.mag(t).field_frd_gauss)
    R = frames.dcm_frd_to_ned(t.q_ned_frd)
    assert np.allclose(R @ mag, NOISELESS.mag_field_ned_gauss, atol=1e-12)
    baro = s.baro(t)
    assert baro.pressure_alt_m == pytest.approx(HOME.alt_msl_m - t.pos_ned_m[2])
    assert baro.abs_pressure_hpa == pytest.approx(isa_pressure_pa(baro.pressure_alt_m) / 100.0)
    gps = s.gps(t)
    assert frames.ned_from_geodetic(gps.lat_deg, gps.lon_deg, gps.alt_msl_m, HOME.lat_deg, HOME.lon_deg, HOME.alt_msl_m) == \
        pytest.approx(tuple(t.pos_ned_m), abs=1e-6)


def test_realistic_noise_is_seeded():
    t = _truth()
    a = [SensorSuite(REALISTIC, seed=5).imu(t) for _ in range(2)]
    assert a[0] == a[1]
    suite = SensorSuite(REALISTIC, seed=5)
    samples = np.array([suite.imu(t).accel_frd_m_s2 for _ in range(2000)])
    bias = samples.mean(axis=0) - t.specific_force_frd_m_s2
    assert np.allclose(samples.std(axis=0), REALISTIC.imu.accel_std_m_s2, rtol=0.1)
    assert np.any(np.abs(bias) > 1e-3)  # a constant bias was drawn
    assert SensorSuite(REALISTIC, seed=6).imu(t) != a[0]


def test_hil_sensor_units_and_whole_group_bits():
    t = _truth()
    codec = HilCodec(HOME, 500.0)
    s = SensorSuite()
    imu, mag, baro = s.imu(t), s.mag(t), s.baro(t)
    m = _roundtrip(codec, codec.hil_sensor(imu, mag, baro))
    assert m.get_type() == "HIL_SENSOR" and m.time_usec == t.time_us
    assert m.fields_updated == FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG | FIELDS_BARO
    assert (m.xacc, m.yacc, m.zacc) == pytest.approx(imu.accel_frd_m_s2, rel=1e-6)
    assert (m.xgyro, m.ygyro, m.zgyro) == pytest.approx(imu.gyro_frd_rad_s, rel=1e-6)
    assert (m.xmag, m.ymag, m.zmag) == pytest.approx(mag.field_frd_gauss, rel=1e-6)
    assert m.abs_pressure == pytest.approx(baro.abs_pressure_hpa, rel=1e-6)
    assert m.pressure_alt == pytest.approx(baro.pressure_alt_m, rel=1e-6)
    m2 = _roundtrip(codec, codec.hil_sensor(imu, None, None))
    assert m2.fields_updated == FIELDS_ACCEL | FIELDS_GYRO == 0x3F
    assert m2.abs_pressure == m.abs_pressure  # stale values repeated, not flagged


def test_hil_gps_and_state_quaternion_units_round_trip():
    t = _truth()
    codec = HilCodec(HOME, 500.0)
    gps = _roundtrip(codec, codec.hil_gps(SensorSuite().gps(t)))
    assert gps.vn == round(100 * t.vel_ned_m_s[0]) and gps.vd == round(100 * t.vel_ned_m_s[2])  # cm/s
    assert gps.alt == round(1000 * (HOME.alt_msl_m - t.pos_ned_m[2]))  # mm
    assert gps.cog == round(math.degrees(math.atan2(t.vel_ned_m_s[1], t.vel_ned_m_s[0])) % 360 * 100)
    state = vehicle_state_from_truth(t)
    m = _roundtrip(codec, codec.hil_state_quaternion(state, t.specific_force_frd_m_s2))
    back = vehicle_state_from_hil_state_quaternion(m, HOME)
    assert back.time_us == state.time_us
    assert np.allclose(back.q_ned_frd, state.q_ned_frd, atol=1e-7)
    assert np.allclose(back.omega_frd_rad_s, state.omega_frd_rad_s, atol=1e-6)
    assert np.allclose(back.pos_ned_m[:2], state.pos_ned_m[:2], atol=0.02)  # degE7 ~ 1.1 cm
    assert back.pos_ned_m[2] == pytest.approx(state.pos_ned_m[2], abs=1e-3)
    assert np.allclose(back.vel_ned_m_s, state.vel_ned_m_s, atol=0.006)
    assert m.zacc == round(t.specific_force_frd_m_s2[2] / 9.80665 * 1000)


def test_actuator_controls_map_to_rotor_speed_and_clip_bad_values():
    assert rotor_command_from_controls([0.0, 0.5, 1.0, 0.25], 500.0) == ((0.0, 250.0, 500.0, 125.0), 0)
    cmd, n = rotor_command_from_controls([math.nan, math.inf, -0.1, 1.5, 7.0], 500.0)
    assert cmd == (0.0, 500.0, 0.0, 500.0) and n == 4
    codec = HilCodec(HOME, BRESCIANI.omega_max_rad_s)
    peer = mavlink.MAVLink(None, 1, 1)
    data = peer.hil_actuator_controls_encode(123, [0.4, 0.4, math.nan, 0.4] + [0.0] * 12, 0, 1).pack(peer)
    [msg] = codec.parse(data)
    rc = codec.rotor_command(msg)
    assert rc.time_usec == 123 and rc.n_clipped == 1 and rc.flags == 1
    assert rc.rotor_omega_cmd_rad_s == pytest.approx((200.0, 200.0, 0.0, 200.0), rel=1e-6)


def test_parser_never_raises_and_does_not_glue_datagrams():
    codec = HilCodec(HOME, 500.0)
    rng = np.random.default_rng(0)
    for _ in range(300):
        for m in codec.parse(bytes(rng.integers(0, 256, int(rng.integers(0, 300)), dtype=np.uint8))):
            assert m.get_msgId() in (-1, -2, *mavlink.mavlink_map)  # bad data, unknown id, or a message
    peer = mavlink.MAVLink(None, 1, 1)
    good = peer.heartbeat_encode(2, 12, 0, 0, 4).pack(peer)
    assert [m.get_msgId() for m in codec.parse(good[:9])] == [-1]
    assert [m.get_type() for m in codec.parse(good)] == ["HEARTBEAT"]


def test_rate_gate_keeps_the_average_rate_on_the_tick_grid():
    gate = RateGate(100.0)
    fired = [t for t in range(0, 1_000_000, 4000) if gate.due(t)]
    assert len(fired) == 100 and fired[0] == 0
    late = RateGate(250.0)
    assert late.due(1_234_000) and not late.due(1_235_000) and late.due(1_236_000)
