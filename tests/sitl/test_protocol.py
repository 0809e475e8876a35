"""The `lpv-sitl` process over real loopback UDP, with a pymavlink peer as the autopilot."""
import math
import os
import re
import signal

import pytest

from quadrotor.airframe import BRESCIANI
from sitl.hil_bridge import FIELDS_ACCEL, FIELDS_BARO, FIELDS_GYRO, FIELDS_MAG
from sitl.sensors import Home, isa_pressure_pa

pytestmark = pytest.mark.process

HOVER_CTRL = BRESCIANI.hover_omega_rad_s / BRESCIANI.omega_max_rad_s
HOME = Home()


def summary_counts(out: str) -> dict[str, str]:
    line = [l for l in out.splitlines() if l.startswith("lpv-sitl: lockstep") or l.startswith("lpv-sitl: realtime")][-1]
    return dict(re.findall(r"(\w+)=([^\s]+)", line))


def test_first_sample_has_px4_units_bits_and_order(sitl_process, peer_factory):
    plant = sitl_process()
    peer = peer_factory(plant.address)
    peer.heartbeat()
    msgs = peer.sample()
    # no HIL_GPS yet: the receiver's first solution (t = 0) is delivered after its latency
    assert [m.get_type() for m in msgs] == ["HIL_STATE_QUATERNION", "BATTERY_STATUS", "HIL_SENSOR"]
    state, battery, sensor = msgs
    # a full 3S pack at rest: 4.2 V per cell less the avionics' draw across the cells' resistance
    assert battery.voltages[0] == pytest.approx(3 * (4.2 - 0.005 * 0.5) * 1000, abs=1)  # mV, pack voltage in cell 0
    assert list(battery.voltages[1:]) == [65535] * 9 and battery.current_battery == 50  # cA
    assert battery.battery_remaining == -1  # a power module: the autopilot estimates what is left
    assert sensor.time_usec == state.time_usec == 0
    # on the ground at rest: specific force -g along body z, no rotation
    assert (sensor.xacc, sensor.yacc) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert sensor.zacc == pytest.approx(-BRESCIANI.gravity_m_s2, rel=1e-6)
    assert (sensor.xgyro, sensor.ygyro, sensor.zgyro) == (0.0, 0.0, 0.0)
    assert math.sqrt(sensor.xmag**2 + sensor.ymag**2 + sensor.zmag**2) == pytest.approx(0.49, rel=1e-5)  # gauss
    assert sensor.zmag > 0 and sensor.xmag > 0  # northern hemisphere, level, facing north
    assert sensor.abs_pressure == pytest.approx(isa_pressure_pa(HOME.alt_msl_m) / 100.0, rel=1e-6)  # hPa
    assert 900 < sensor.abs_pressure < 1013
    assert sensor.pressure_alt == pytest.approx(HOME.alt_msl_m, abs=1e-3)
    assert sensor.temperature == pytest.approx(15.0 - 0.0065 * HOME.alt_msl_m, abs=1e-3)
    assert sensor.fields_updated == FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG | FIELDS_BARO == 0x1BFF
    gps = None
    for k in range(40):  # 0.16 s on the ground
        peer.actuators([0.0] * 4, time_usec=k * 4000)
        gps = next((m for m in peer.sample() if m.get_type() == "HIL_GPS"), None)
        if gps is not None:
            break
    assert gps is not None and gps.time_usec == 120_000  # 0.12 s of latency (a u-blox receiver's)
    assert (gps.lat, gps.lon, gps.alt) == (round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7), 488000)
    assert gps.fix_type == 3 and (gps.vn, gps.ve, gps.vd) == (0, 0, 0)
    assert list(state.attitude_quaternion) == [1.0, 0.0, 0.0, 0.0] and state.alt == 488000
    assert state.zacc == pytest.approx(-1000.0 * BRESCIANI.gravity_m_s2 / 9.80665, abs=1)  # mG


def test_lockstep_one_sample_per_actuator_message_time_advances_by_control_period(sitl_process, peer_factory):
    plant = sitl_process("--init", "alt=10")
    peer = peer_factory(plant.address)
    peer.heartbeat()
    first = peer.sample()
    assert first[-1].time_usec == 0
    times, mag_seen, baro_seen, gps_seen = [], 0, 0, 0
    n = 100
    for k in range(n):
        peer.actuators([HOVER_CTRL] * 4, time_usec=k * 4000)
        msgs = peer.sample()
        types = [m.get_type() for m in msgs]
        assert types[0] == "HIL_STATE_QUATERNION" and types[-1] == "HIL_SENSOR" and types.count("HIL_SENSOR") == 1
        gps_seen += types.count("HIL_GPS")
        s = msgs[-1]
        assert len({m.time_usec for m in msgs if m.get_type() != "BATTERY_STATUS"}) == 1
        times.append(s.time_usec)
        bits = s.fields_updated
        assert bits & 0x3F == 0x3F  # accel + gyro every tick
        assert bits & FIELDS_MAG in (0, FIELDS_MAG) and bits & FIELDS_BARO in (0, FIELDS_BARO)  # whole groups
        mag_seen += bool(bits & FIELDS_MAG)
        baro_seen += bool(bits & FIELDS_BARO)
    assert times == [4000 * (k + 1) for k in range(n)]
    # 0.4 s of flight: mag at 100 Hz, baro at 50 Hz, GPS at 10 Hz (on a 4 ms tick grid; delivered
    # 0.12 s late, so the solutions of 0, 0.1 and 0.2 s)
    assert (mag_seen, baro_seen, gps_seen) == (40, 20, 3)
    # nothing more without an actuator message
    assert peer.quiet(0.3) == []
    # hovering at the hover rotor speed from 10 m: still at 10 m, level
    state = msgs[0]
    assert state.alt == pytest.approx(498000, abs=2) and state.vz == 0
    assert s.zacc == pytest.approx(-BRESCIANI.gravity_m_s2, rel=1e-4)


def _flight(sitl_process, peer_factory, *args):
    plant = sitl_process(*args)
    peer = peer_factory(plant.address)
    peer.heartbeat()
    log = [(m.get_type(), bytes(m.get_payload())) for m in peer.sample()]
    for k in range(60):
        c = HOVER_CTRL * (1.0 + 0.05 * math.sin(0.2 * k))
        peer.actuators([c, c * 1.01, c, c * 0.99])
        log += [(m.get_type(), bytes(m.get_payload())) for m in peer.sample()]
    plant.stop()
    return log


def test_same_inputs_give_bit_identical_outputs(sitl_process, peer_factory):
    args = ("--noise", "realistic", "--seed", "7", "--init", "alt=5", "--wind", "1,0,0", "--gust-std", "0.5")
    a = _flight(sitl_process, peer_factory, *args)
    b = _flight(sitl_process, peer_factory, *args)
    assert len(a) >= 120 and a == b
    c = _flight(sitl_process, peer_factory, *args[:3], "8", *args[4:])  # another seed: other noise
    assert len(c) == len(a) and c != a


def test_garbage_wrong_types_and_nan_controls_do_not_crash(sitl_process, peer_factory):
    plant = sitl_process()
    peer = peer_factory(plant.address)
    rng_bytes = os.urandom(4000)
    for i in range(40):  # garbage datagrams, some starting with a MAVLink 2 marker
        chunk = rng_bytes[i * 100:(i + 1) * 100]
        peer.send_raw((b"\xfd" + chunk) if i % 2 else chunk)
    peer.send_raw(b"")
    peer.send(peer.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))  # answered UNSUPPORTED
    peer.send(peer.mav.param_request_list_encode(1, 1))
    peer.heartbeat()
    assert peer.sample()[-1].time_usec == 0
    for controls in ([math.nan] * 4, [math.inf, -math.inf, -1.0, 2.0], [0.5, math.nan, 0.5, 0.5]):
        peer.actuators(controls)
        s = peer.sample()[-1]
        assert all(math.isfinite(v) for v in (s.xacc, s.yacc, s.zacc, s.xgyro, s.ygyro, s.zgyro))
    # a truncated actuator frame, then a good one in the next datagram still gets its answer
    good = peer.mav.hil_actuator_controls_encode(0, [0.0] * 16, 0, 1).pack(peer.mav)
    peer.send_raw(good[:20])
    peer.send_raw(good)
    assert peer.sample()[-1].time_usec == 4 * 4000
    assert plant.alive()
    code, out = plant.stop(signal.SIGINT)
    counts = summary_counts(out)
    assert code == 0
    assert counts["clipped"] == "9" and counts["actuator_msgs"] == "4"
    assert int(counts["bad"]) >= 1 and int(counts["ignored"]) >= 1


def test_a_new_autopilot_restarts_the_session(sitl_process, peer_factory):
    plant = sitl_process("--init", "alt=3")
    a = peer_factory(plant.address)
    a.heartbeat()
    a.sample()
    for _ in range(10):
        a.actuators([0.6] * 4)
        last = a.sample()
    assert last[-1].time_usec == 40000
    b = peer_factory(plant.address)  # new address: new session, flight restarts at t = 0
    b.heartbeat()
    first_b = b.sample()
    assert first_b[-1].time_usec == 0 and first_b[0].alt == 491000
    a.actuators([0.6] * 4)  # the old peer is no longer served
    assert a.quiet(0.3) == []
    b.actuators([HOVER_CTRL] * 4)
    assert b.sample()[-1].time_usec == 4000
    code, out = plant.stop()
    counts = summary_counts(out)
    assert code == 0 and counts["sessions"] == "2" and counts["foreign"] == "1"


def test_no_reset_on_reconnect_keeps_the_flight_going(sitl_process, peer_factory):
    plant = sitl_process("--no-reset-on-reconnect")
    a = peer_factory(plant.address)
    a.heartbeat()
    a.sample()
    for _ in range(5):
        a.actuators([0.0] * 4)
        a.sample()
    b = peer_factory(plant.address)
    b.heartbeat()
    assert b.sample()[-1].time_usec == 20000


def test_realtime_mode_streams_sensors_and_holds_the_command(sitl_process, peer_factory):
    plant = sitl_process("--mode", "realtime")
    peer = peer_factory(plant.address)
    peer.heartbeat()
    peer.actuators([0.8] * 4)  # well above hover: climbs
    times, alts = [], []
    for _ in range(200):
        for m in peer.sample():
            if m.get_type() == "HIL_STATE_QUATERNION":
                alts.append(m.alt)
        times.append(m.time_usec)
    assert all(t2 > t1 for t1, t2 in zip(times, times[1:]))
    assert all(t % 4000 == 0 for t in times)  # IMU at 250 Hz on the 1 kHz physics grid
    assert alts[-1] > alts[0] + 10  # [mm]: the held command lifts it
    code, out = plant.stop(signal.SIGINT)
    counts = summary_counts(out)
    assert code == 0 and float(counts["rtf"]) > 0
