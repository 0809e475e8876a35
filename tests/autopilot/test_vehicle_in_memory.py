"""The vehicle shell end to end in one process (plant, HIL codec and vehicle joined by in-memory
transports; `tests/autopilot/in_memory.py`): lockstep answers, a takeoff, requested messages after
their ACK, bad plant data contained. Deterministic and seconds long; the UDP process tests cover
the same paths over real sockets."""
import math

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.faults import InputFault
from px4.modes import FlightMode
from tests.autopilot.in_memory import InMemoryFlight

NAN7 = [math.nan] * 7


def heartbeat_in(mode):
    return lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == mode.custom_mode


def test_every_sensor_sample_gets_exactly_one_lockstep_answer_with_its_time():
    f = InMemoryFlight()
    f.step(200)
    assert len(f.actuators) == f.sensors_sent - 1 == 200  # the last sample is still in flight
    times = [m.time_usec for m in f.actuators]
    assert times == [4000 * k for k in range(200)]
    assert all(m.flags & 1 and m.controls[:4] == [0.0] * 4 for m in f.actuators)  # lockstep, disarmed


def test_arm_and_takeoff_reach_the_takeoff_altitude_and_hold():
    f = InMemoryFlight(params={"MIS_TAKEOFF_ALT": 3.0})
    assert f.start_error is None
    f.step(20)
    assert f.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
    assert f.command(mavlink.MAV_CMD_NAV_TAKEOFF, *NAN7).result == mavlink.MAV_RESULT_ACCEPTED
    assert f.run_until(heartbeat_in(FlightMode.AUTO_LOITER), 250 * 15) is not None
    f.step(250 * 3)
    assert abs(f.altitude_m() - 3.0) < 0.1
    armed = [m for m in f.received if m.get_type() == "HEARTBEAT"][-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert armed and max(f.actuators[-1].controls[:4]) > 0.3


def test_requested_home_position_follows_the_ack():
    f = InMemoryFlight()
    f.step(10)
    f.received.clear()
    ack = f.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    types = [m.get_type() for m in f.received]
    i = types.index("COMMAND_ACK")
    assert "HOME_POSITION" in types[i + 1:]
    home = next(m for m in f.received[i:] if m.get_type() == "HOME_POSITION")
    assert (home.latitude, home.longitude, home.altitude) == (473977420, 85455940, 488000)


def test_corrupt_and_non_finite_plant_data_is_counted_and_still_answered():
    f = InMemoryFlight()
    f.step(5)
    f.plant_transport.inbox.append(b"\xfd\x09garbage" * 3)
    n = len(f.actuators)
    bad = mavlink.MAVLink_hil_sensor_message(f.plant.time_us, math.nan, 0, 0, 0, 0, 0, 0, 0, 0, 1013, 0, 0, 15, 0x7, 0)
    f.plant_transport.inbox.appendleft(bad.pack(mavlink.MAVLink(None, 1, 25)))
    f.step(5)
    parser = mavlink.MAVLink(None, 0, 0)
    in_flight = sum(m.get_type() == "HIL_SENSOR" for d in f.plant_transport.inbox for m in parser.parse_buffer(d))
    assert n == 5 and len(f.actuators) == f.sensors_sent + 1 - in_flight  # the injected sample was answered too
    assert f.vehicle.faults.counts[InputFault.BAD_FRAME] >= 1


def _scripted_flight(sitl_args):
    f = InMemoryFlight(sitl_args, params={"MIS_TAKEOFF_ALT": 4.0})
    f.step(20)
    f.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    f.command(mavlink.MAV_CMD_NAV_TAKEOFF, *NAN7)
    f.step(250 * 5)
    return [bytes(m.get_payload()) for m in f.actuators], f.plant.truth().pos_ned_m.tolist()


def test_lockstep_is_deterministic_to_the_bit():
    """Vehicle time is sensor time and nothing reads the wall clock on the control path: the same
    flight twice gives the same rotor commands, byte for byte (with noise and wind: seeded)."""
    args = ["--noise", "realistic", "--wind", "3,1,0", "--gust-std", "1"]
    first, second = _scripted_flight(args), _scripted_flight(args)
    assert len(first[0]) > 1000 and first == second
    assert _scripted_flight(args + ["--seed", "1"])[0] != first[0]  # and the seed matters
