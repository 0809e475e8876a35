"""The mission protocol (upload, download, clear, current, progress) on the real mission store and
commander, with fake links: the exchanges MAVSDK, QGroundControl and MAVProxy make."""
import math
import random

from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.types import Observation
from autopilot.mavlink import router
from autopilot.mavlink.mission_protocol import RETRY_US, TIMEOUT_US
from autopilot.mavlink.mission_protocol import item_from_message
from autopilot.navigation.mission import MissionType
from px4.modes import FlightMode
from tests.mavlink.fakes import HOME, Env, wire

GCS = (255, 190)


def item(seq, n_deg=0.0, command=mavlink.MAV_CMD_NAV_WAYPOINT, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
         mission_type=0, z=10.0, p1=0.0):
    return wire(mavlink.MAVLink_mission_item_int_message(
        1, 1, seq, frame, command, int(seq == 0), 1, p1, 1.0, 0.0, math.nan,
        int(round((HOME.lat_deg + n_deg) * 1e7)), int(round(HOME.lon_deg * 1e7)), z, mission_type))


def route(env, link, msg):
    router.route(env.ctx, link, msg)
    return link.sent[-1] if link.sent else None


def upload(env, link, items, mission_type=0):
    """As a ground station: MISSION_COUNT, then each requested item; the final MISSION_ACK."""
    last = route(env, link, wire(mavlink.MAVLink_mission_count_message(1, 1, len(items), mission_type)))
    for _ in range(len(items) + 1):
        if last.get_type() != "MISSION_REQUEST_INT":
            return last
        assert (last.target_system, last.target_component) == GCS and last.mission_type == mission_type
        last = route(env, link, items[last.seq])
    return last


def test_an_upload_requests_every_item_stores_the_plan_and_acks():
    env = Env()
    link = env.links[0]
    ack = upload(env, link, [item(i, 1e-4 * i) for i in range(4)])
    assert ack.get_type() == "MISSION_ACK" and ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == 0
    assert [m.seq for m in link.sent if m.get_type() == "MISSION_REQUEST_INT"] == [0, 1, 2, 3]
    stored = env.store.mission()
    assert [it.seq for it in stored] == [0, 1, 2, 3] and stored[2].lat_deg == HOME.lat_deg + 2e-4
    assert env.gcs.statustexts[-1][1] == "Mission accepted: 4 items"


def test_the_download_gives_back_what_was_uploaded_in_both_forms_and_empty_plans_count_0():
    env = Env()
    link = env.links[0]
    upload(env, link, [item(0), item(1, 1e-4, mavlink.MAV_CMD_NAV_LAND, z=0.0)])
    for mission_type, count in ((0, 2), (1, 0), (2, 0)):  # QGroundControl reads all three on connect
        cnt = route(env, link, wire(mavlink.MAVLink_mission_request_list_message(1, 1, mission_type)))
        assert cnt.get_type() == "MISSION_COUNT" and (cnt.count, cnt.mission_type) == (count, mission_type)
    got = route(env, link, wire(mavlink.MAVLink_mission_request_int_message(1, 1, 1, 0)))
    assert got.get_type() == "MISSION_ITEM_INT" and got.command == mavlink.MAV_CMD_NAV_LAND
    assert got.x == int(round((HOME.lat_deg + 1e-4) * 1e7)) and got.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert (got.target_system, got.target_component) == GCS and got.current == 0
    flt = route(env, link, wire(mavlink.MAVLink_mission_request_message(1, 1, 0, 0)))  # the float form
    assert flt.get_type() == "MISSION_ITEM" and abs(flt.x - HOME.lat_deg) < 1e-6 and flt.current == 1
    bad = route(env, link, wire(mavlink.MAVLink_mission_request_int_message(1, 1, 5, 0)))
    assert bad.get_type() == "MISSION_ACK" and bad.type == mavlink.MAV_MISSION_INVALID_SEQUENCE


def test_a_float_upload_is_stored_like_an_int_one():
    env = Env()
    link = env.links[0]
    route(env, link, wire(mavlink.MAVLink_mission_count_message(1, 1, 1, 0)))
    ack = route(env, link, wire(mavlink.MAVLink_mission_item_message(
        1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_WAYPOINT, 1, 1, 0, 2.0, 0, 0,
        HOME.lat_deg, HOME.lon_deg, 5.0, 0)))
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    (it,) = env.store.mission()  # within MISSION_ITEM's float32 (~1e-6 deg)
    assert abs(it.x - 473977420) < 20 and abs(it.y - 85455940) < 20 and it.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT


def test_an_unsupported_item_ends_the_upload_with_its_result_and_keeps_the_old_plan():
    env = Env()
    link = env.links[0]
    upload(env, link, [item(0)])
    ack = upload(env, link, [item(0, 1e-4), item(1, command=mavlink.MAV_CMD_DO_JUMP, frame=mavlink.MAV_FRAME_MISSION)])
    assert ack.type == mavlink.MAV_MISSION_UNSUPPORTED
    assert env.gcs.statustexts[-1][1] == "Mission refused: item 1: command 177 not supported"
    assert env.store.mission()[0].lat_deg == HOME.lat_deg and env.store.count(MissionType.MISSION) == 1
    ack = upload(env, link, [item(0, frame=mavlink.MAV_FRAME_LOCAL_NED)])
    assert ack.type == mavlink.MAV_MISSION_UNSUPPORTED_FRAME and not env.missions.uploading


def test_fence_and_rally_uploads_are_stored_for_the_geofence():
    env = Env()
    link = env.links[0]
    poly = [item(i, 1e-4 * i, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_FRAME_GLOBAL_INT, 1, 0.0,
                 p1=3.0) for i in range(3)]
    assert upload(env, link, poly, mission_type=1).type == mavlink.MAV_MISSION_ACCEPTED
    rally = [item(0, 0, mavlink.MAV_CMD_NAV_RALLY_POINT, mission_type=2)]
    assert upload(env, link, rally, mission_type=2).type == mavlink.MAV_MISSION_ACCEPTED
    assert len(env.store.fence().polygons[0].vertices_deg) == 3 and len(env.store.rally_points()) == 1
    assert env.store.count(MissionType.MISSION) == 0
    wrong = upload(env, link, [item(0, mission_type=1)], mission_type=1)  # a waypoint in a fence upload
    assert wrong.type == mavlink.MAV_MISSION_UNSUPPORTED


def test_lost_messages_are_recovered_and_a_silent_partner_times_out():
    env = Env()
    link = env.links[0]
    route(env, link, wire(mavlink.MAVLink_mission_count_message(1, 1, 2, 0)))
    route(env, link, wire(mavlink.MAVLink_mission_count_message(1, 1, 2, 0)))  # our request was lost: asked again
    assert [m.seq for m in link.sent if m.get_type() == "MISSION_REQUEST_INT"] == [0, 0]
    route(env, link, item(0))
    env.wall.t_us += RETRY_US + 1
    env.missions.service(0)
    assert [m.seq for m in link.sent if m.get_type() == "MISSION_REQUEST_INT"][-1] == 1  # repeated after RETRY_US
    route(env, link, item(0))  # a duplicate of what we have: ignored
    ack = route(env, link, item(1, 1e-4))
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    again = route(env, link, item(1, 1e-4))  # our ACK was lost: the last item again gets the ACK again
    assert again.get_type() == "MISSION_ACK" and again.type == mavlink.MAV_MISSION_ACCEPTED
    route(env, link, wire(mavlink.MAVLink_mission_count_message(1, 1, 3, 0)))
    env.wall.t_us += TIMEOUT_US + 1
    env.missions.service(0)
    assert not env.missions.uploading and env.gcs.statustexts[-1][1] == "Mission upload timed out"
    assert env.store.count(MissionType.MISSION) == 2


def test_one_upload_at_a_time_and_count_0_or_clear_all_empty_a_plan():
    env = Env()
    a, b = env.links
    upload(env, a, [item(0)])
    route(env, a, wire(mavlink.MAVLink_mission_count_message(1, 1, 2, 0)))
    busy = route(env, b, wire(mavlink.MAVLink_mission_count_message(1, 1, 1, 0), src_system=254))
    assert busy.get_type() == "MISSION_ACK" and busy.type == mavlink.MAV_MISSION_ERROR
    ack = route(env, a, wire(mavlink.MAVLink_mission_clear_all_message(1, 1, 0)))  # ends our own upload too
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and env.store.count(MissionType.MISSION) == 0
    upload(env, a, [item(0)])
    assert route(env, a, wire(mavlink.MAVLink_mission_count_message(1, 1, 0, 0))).type == mavlink.MAV_MISSION_ACCEPTED
    assert env.store.count(MissionType.MISSION) == 0
    assert route(env, a, wire(mavlink.MAVLink_mission_count_message(1, 1, 10_000, 0))).type == mavlink.MAV_MISSION_NO_SPACE


def test_progress_messages_current_and_reached():
    env = Env()
    link = env.links[0]
    upload(env, link, [item(0), item(1, 1e-4), item(2, 2e-4)])
    env.missions.service(0)
    (cur,) = [m for m in link.sent if m.get_type() == "MISSION_CURRENT"]
    assert (cur.seq, cur.total, cur.mission_state, cur.mission_mode) == (0, 3, mavlink.MISSION_STATE_NOT_STARTED, 2)
    route(env, link, wire(mavlink.MAVLink_mission_set_current_message(1, 1, 2)))
    env.missions.service(1000)  # changed: sent at once
    assert [m.seq for m in link.sent if m.get_type() == "MISSION_CURRENT"] == [0, 2]
    route(env, link, wire(mavlink.MAVLink_mission_set_current_message(1, 1, 7)))
    assert env.gcs.statustexts[-1][1] == "Mission: no item 7"
    env.commander.observe(Observation(plant_alive=True, estimator_valid=True, gains_verified=True,
                                      controller_ready=True, horizontal_ok=True, origin=HOME))
    assert env.commander.set_mode(FlightMode.AUTO_MISSION).accepted
    runner = env.commander.navigator.mission
    runner.item_done()  # the navigator reports item 2 reached (the last one)
    env.missions.service(2000)
    sent = [m.get_type() for m in link.sent]
    assert "MISSION_ITEM_REACHED" in sent
    cur = [m for m in link.sent if m.get_type() == "MISSION_CURRENT"][-1]
    assert cur.mission_state == mavlink.MISSION_STATE_COMPLETE and cur.mission_mode == 1
    n = len(link.sent)
    env.missions.service(2000 + 500_000)
    assert len(link.sent) == n  # unchanged and within the second: nothing
    env.missions.service(2000 + 1_000_000)
    assert [m.get_type() for m in link.sent[n:]] == ["MISSION_CURRENT", "MISSION_ITEM_REACHED"]  # repeated once


def test_mission_current_follows_every_change_of_what_it_reports():
    """`service` recomputes MISSION_CURRENT's fields only when what they are read from changed; on
    a random life of the mission (uploads, set-current, items done, started, mode changes, time
    passing) every tick sends MISSION_CURRENT exactly when the freshly computed fields differ
    from the last ones sent or a second passed, with those fields."""
    rng = random.Random(11)
    env = Env(links=1)
    link = env.links[0]
    runner = env.commander.navigator.mission
    modes = [FlightMode.AUTO_MISSION, FlightMode.AUTO_LOITER, FlightMode.POSCTL, FlightMode.AUTO_MISSION]
    now, last_key, last_sent_us, changes = 0, None, None, 0
    for _ in range(4000):
        r = rng.random()
        if r < 0.03:
            n = rng.randrange(0, 5)
            env.store.replace(MissionType.MISSION, [item_from_message(item(i, 1e-4 * i)) for i in range(n)])
        elif r < 0.06:
            runner.set_current(rng.randrange(0, 5))
        elif r < 0.09 and runner.count:
            runner.item_done()
        elif r < 0.11:
            runner.started = not runner.started
        elif r < 0.14:
            env.commander._mode = rng.choice(modes)  # white box: the mode the key reads
        now += rng.choice([4000, 4000, 250_000])
        n_sent = len(link.sent)
        key = env.missions.current_key()
        env.missions.service(now)
        current = [m for m in link.sent[n_sent:] if m.get_type() == "MISSION_CURRENT"]
        due = key != last_key or now - last_sent_us >= 1_000_000
        assert len(current) == int(due)
        if due:
            m = current[0]
            assert (m.seq, m.total, m.mission_state, m.mission_mode) == key
            changes += key != last_key
            last_key, last_sent_us = key, now
    assert changes > 100
