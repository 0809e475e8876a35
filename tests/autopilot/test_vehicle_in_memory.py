"""The vehicle shell end to end in one process (plant, HIL codec and vehicle joined by in-memory
transports; `tests/autopilot/in_memory.py`): lockstep answers, a takeoff, requested messages after
their ACK, bad plant data contained. Deterministic and seconds long; the UDP process tests cover
the same paths over real sockets."""
import dataclasses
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
    assert f.arm().result == mavlink.MAV_RESULT_ACCEPTED
    assert f.command(mavlink.MAV_CMD_NAV_TAKEOFF, *NAN7).result == mavlink.MAV_RESULT_ACCEPTED
    assert f.run_until(heartbeat_in(FlightMode.AUTO_LOITER), 250 * 15) is not None
    f.step(250 * 3)
    assert abs(f.altitude_m() - 3.0) < 0.1
    armed = [m for m in f.received if m.get_type() == "HEARTBEAT"][-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert armed and max(f.actuators[-1].controls[:4]) > 0.3


def test_requested_home_position_follows_the_ack():
    f = InMemoryFlight(params={"LPV_EST": 0})  # home is the first truth sample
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
    assert f.arm().result == mavlink.MAV_RESULT_ACCEPTED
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


def test_sys_status_reports_ready_only_once_the_estimator_has_converged_and_uses_gps():
    """The bits MAVSDK's health_all_ok and QGroundControl's "Ready to fly" read: the pre-arm bit
    waits for the EKF's convergence, the GPS bit (MAVSDK's global and local position) for the EKF
    to use GPS, and HOME_POSITION for its origin."""
    f = InMemoryFlight(["--noise", "realistic"])
    prearm, gps = mavlink.MAV_SYS_STATUS_PREARM_CHECK, mavlink.MAV_SYS_STATUS_SENSOR_GPS
    seen = []
    for _ in range(250 * 15):
        f.step()
        for m in f.received:
            if m.get_type() == "SYS_STATUS":
                seen.append((f.vehicle.now_us(), m))
        f.received.clear()
    first_prearm = next(t for t, m in seen if m.onboard_control_sensors_health & prearm)
    first_gps = next(t for t, m in seen if m.onboard_control_sensors_health & gps)
    converged_at = 1_000_000  # the EKF needs about a second at rest, GPS checks about ten
    assert seen[0][1].onboard_control_sensors_present & (prearm | gps) == prearm | gps
    assert not seen[0][1].onboard_control_sensors_health & (prearm | gps)
    assert converged_at <= first_prearm < first_gps
    assert f.vehicle.flight.estimator.origin is not None
    f.received.clear()
    ack = f.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED


# ---- the per-step observation (Vehicle.observe) against its readable reference ----------------
def _reference_observation(v, now_us):
    """Vehicle.observe's observation as first written: every value read afresh (the parameters,
    the estimator's health, the design check) and built by the dataclass's constructor."""
    from autopilot.commander.types import Observation
    from autopilot.gains import DesignKey
    from quadrotor.frames import euler_zyx_from_quat_wxyz
    s, h = v.flight.estimator.state, v.flight.estimator.health()
    last = h.last_update_us
    alive = last is not None and now_us - last <= int(v.params["LPV_PLANT_TO"] * 1e6)
    if s is None:
        alt = climb = phi = theta = psi = 0.0
        pos_ne = vel_ne = (0.0, 0.0)
        failing = valid = horizontal_ok = False
    else:
        n, e, d = s.pos_ned_m.tolist()
        vn, ve, vd = s.vel_ned_m_s.tolist()
        alt, climb, pos_ne, vel_ne = -d, -vd, (n, e), (vn, ve)
        phi, theta, psi = euler_zyx_from_quat_wxyz(*s.q_ned_frd.tolist())
        failing = not (h.attitude_ok and h.velocity_vert_ok and h.position_vert_ok) or h.pos_vert_ratio > 1.0
        valid = alive and h.converged
        horizontal_ok = alive and h.position_horiz_ok and h.velocity_horiz_ok
    step = v.plant.plant_step_us
    rate_ok = step is None or abs(step - 1e6 / v.params["LPV_RATE_HZ"]) <= 1.0
    imu = v.plant.imu_monitor.health
    failed_motor, motor_loss = v.rotors.failure() if v.commander.armed else (None, 0.0)
    obs = Observation(alt, climb, psi, alive, valid, v.flight.designs.verified_for(DesignKey.from_params(v.params)),
                      v.control.controller is not None, rate_ok, failing, phi, theta, pos_ne, vel_ne, horizontal_ok,
                      v.flight.estimator.origin, battery=v.battery.current(now_us).state, failed_motor=failed_motor,
                      motor_loss=motor_loss, imu_fault=None if imu.ok else imu.describe(),
                      thrust_of_hover=v.rotors.thrust_of_hover())
    return obs, [f.name for f in dataclasses.fields(Observation)]


def _spy_observations(f):
    """Check every observation the vehicle hands its commander against the reference."""
    v = f.vehicle
    real = v.observe
    checked = []

    def spy(now_us):
        want, names = _reference_observation(v, now_us)
        real(now_us)
        got = v.commander.observation
        assert list(vars(got)) == names  # every field, in field order (repr, astuple alike)
        assert got == want and repr(got) == repr(want), (got, want)
        checked.append(now_us)
    v.observe = spy
    return checked


def test_observation_equals_the_reference_through_a_flight_and_parameter_changes():
    f = InMemoryFlight(params={"MIS_TAKEOFF_ALT": 2.0})
    checked = _spy_observations(f)
    f.step(20)
    assert f.arm().result == mavlink.MAV_RESULT_ACCEPTED
    assert f.command(mavlink.MAV_CMD_NAV_TAKEOFF, *NAN7).result == mavlink.MAV_RESULT_ACCEPTED
    f.step(250)
    assert f.params.set("LPV_PLANT_TO", 0.05).ok  # a runtime change: the cached timeout follows
    f.step(50)
    v = f.vehicle
    obs = v.commander.observation
    assert obs.gains_verified and obs.controller_ready and obs.plant_alive and obs.plant_rate_ok
    assert len(checked) > 500


def test_observation_follows_the_plant_timeout_and_the_plant_step():
    f = InMemoryFlight()
    checked = _spy_observations(f)
    f.step(300)
    v = f.vehicle
    last = v.estimator_health().last_update_us
    assert v.commander.observation.plant_alive
    v.observe(last + 60_000)  # 60 ms without data: alive under the default 0.5 s
    assert v.commander.observation.plant_alive and v.plant_alive(last + 60_000)
    assert f.params.set("LPV_PLANT_TO", 0.05).ok
    v.observe(last + 60_000)  # ... stale under 50 ms
    assert not v.commander.observation.plant_alive and not v.plant_alive(last + 60_000)
    assert f.params.set("LPV_PLANT_TO", 10.0).ok
    v.observe(last + 60_000)
    assert v.commander.observation.plant_alive
    v.plant.plant_step_us += 2  # a plant stepping 2 µs off the LPV period
    v.observe(last)
    assert not v.commander.observation.plant_rate_ok and not v.plant_rate_ok()
    v.plant.plant_step_us -= 2
    v.observe(last)
    assert v.commander.observation.plant_rate_ok and v.plant_rate_ok()
    # the 300 steps' passes (every third: PX4's 10 ms between commander passes), then the 5 above
    steps, direct = checked[:-5], checked[-5:]
    assert len(steps) == 100 and {b - a for a, b in zip(steps, steps[1:])} == {12_000}
    assert direct == [last + 60_000] * 3 + [last] * 2


def test_a_command_is_judged_on_an_observation_of_its_own_moment():
    # the commander's passes are 12 ms apart; a COMMAND_LONG or SET_MODE gets one first
    f = InMemoryFlight()
    checked = _spy_observations(f)
    f.step(301)  # the last step was a pass (steps 0, 3, ..., 300)
    v = f.vehicle
    assert checked[-1] == v.now_us()
    f.step()
    n = len(checked)
    ack = f.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, max_steps=1)  # disarm while disarmed
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    # the step ran no scheduled pass (4 ms after the last), the command got its own
    assert len(checked) == n + 1 and checked[-1] == v.now_us()
    f.send(f.gcs.heartbeat_encode(6, 8, 0, 0, 0))  # not a request: no pass
    f.step(2)
    assert len(checked) == n + 1
    f.step()  # the schedule goes on from the command's pass
    assert len(checked) == n + 2 and checked[-1] - checked[-2] == 12_000


def test_gains_verified_follows_the_design_manager():
    f = InMemoryFlight()
    flight = f.vehicle.flight
    assert flight.gains_verified()
    designs = flight.designs
    active = designs.active_design
    designs.active_design = None  # the design manager drops its design: the cached answer does not stick
    assert not flight.gains_verified()
    designs.active_design = active
    assert flight.gains_verified()
    key = designs.active_key
    designs.active_key = dataclasses.replace(key, alpha=key.alpha + 1.0)  # another key is active
    assert not flight.gains_verified()
    designs.active_key = key
    assert flight.gains_verified()
