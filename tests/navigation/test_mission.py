"""Plan items: what this vehicle accepts at upload (and why not), the fence's shapes, the store."""
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation.mission import (Command, Frame, MissionItem, MissionStore, MissionType, check_item,
                                          fence_from_items)

LAT, LON = 473977420, 85455940


def item(command=mavlink.MAV_CMD_NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT_INT, seq=0, p=(0.0, 1.0, 0.0, math.nan),
         x=LAT, y=LON, z=10.0, mission_type=MissionType.MISSION):
    return MissionItem(seq, int(frame), int(command), 0, 1, *p, x, y, z, int(mission_type))


@pytest.mark.parametrize("it", [
    item(), item(mavlink.MAV_CMD_NAV_TAKEOFF), item(mavlink.MAV_CMD_NAV_LAND, x=0, y=0, z=0.0),
    item(mavlink.MAV_CMD_NAV_LOITER_TIME, p=(5.0, 0, 0, 0)), item(mavlink.MAV_CMD_NAV_LOITER_UNLIM),
    item(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, Frame.MISSION, x=0, y=0, z=0.0),
    item(mavlink.MAV_CMD_NAV_DELAY, Frame.MISSION, p=(2.0, -1, -1, -1)),
    item(mavlink.MAV_CMD_DO_CHANGE_SPEED, Frame.MISSION, p=(1.0, 3.0, -1.0, 0.0), z=math.nan),
    item(frame=Frame.GLOBAL, z=500.0), item(frame=Frame.GLOBAL_INT), item(frame=Frame.GLOBAL_RELATIVE_ALT),
])
def test_what_the_vehicle_flies_is_accepted(it):
    assert check_item(it, MissionType.MISSION, 50.0) is None


@pytest.mark.parametrize("it,result,words", [
    (item(mavlink.MAV_CMD_DO_JUMP, Frame.MISSION), mavlink.MAV_MISSION_UNSUPPORTED, "command 177 not supported"),
    (item(31337), mavlink.MAV_MISSION_UNSUPPORTED, "command 31337 not supported"),
    (item(mavlink.MAV_CMD_NAV_LOITER_TURNS), mavlink.MAV_MISSION_UNSUPPORTED, "command"),
    (item(frame=mavlink.MAV_FRAME_LOCAL_NED), mavlink.MAV_MISSION_UNSUPPORTED_FRAME, "frame 1"),
    (item(frame=Frame.MISSION), mavlink.MAV_MISSION_UNSUPPORTED_FRAME, "frame 2"),
    (item(x=950000000), mavlink.MAV_MISSION_INVALID_PARAM5_X, "latitude"),
    (item(y=-1850000000), mavlink.MAV_MISSION_INVALID_PARAM6_Y, "longitude"),
    (item(z=math.nan), mavlink.MAV_MISSION_INVALID_PARAM7, "altitude"),
    (item(z=60.0), mavlink.MAV_MISSION_INVALID_PARAM7, "LPV_ALT_MAX"),
    (item(p=(-1.0, 1.0, 0, 0)), mavlink.MAV_MISSION_INVALID_PARAM1, "hold"),
    (item(p=(0.0, -2.0, 0, 0)), mavlink.MAV_MISSION_INVALID_PARAM2, "acceptance"),
    (item(mavlink.MAV_CMD_NAV_DELAY, Frame.MISSION, p=(-1.0, 12, 0, 0)), mavlink.MAV_MISSION_INVALID_PARAM1, "time"),
    (item(mavlink.MAV_CMD_DO_CHANGE_SPEED, Frame.MISSION, p=(1.0, 0.0, -1, 0)), mavlink.MAV_MISSION_INVALID_PARAM2,
     "speed"),
    (item(mission_type=MissionType.FENCE), mavlink.MAV_MISSION_ERROR, "mission type"),
    (item(mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION), mavlink.MAV_MISSION_UNSUPPORTED, "not allowed"),
])
def test_what_it_does_not_fly_is_refused_with_the_result_and_a_reason(it, result, words):
    refusal = check_item(it, MissionType.MISSION, 50.0)
    assert refusal.result == result and words in refusal.reason and refusal.reason.startswith("item 0:")


def fence(cmd, p1, n=0, seq=0):
    return item(cmd, Frame.GLOBAL_INT, seq, (p1, 0, 0, 0), LAT + n * 1000, LON + n * 1000, 0.0, MissionType.FENCE)


def test_fence_items_are_checked_and_grouped_into_shapes():
    poly = [fence(Command.FENCE_POLYGON_VERTEX_INCLUSION, 3, n, n) for n in range(3)]
    excl = [fence(Command.FENCE_POLYGON_VERTEX_EXCLUSION, 4, n, 3 + n) for n in range(4)]
    circ = fence(Command.FENCE_CIRCLE_EXCLUSION, 25.0, 9, 7)
    for it in poly + excl + [circ]:
        assert check_item(it, MissionType.FENCE, 50.0) is None
    assert check_item(fence(Command.FENCE_POLYGON_VERTEX_INCLUSION, 2), MissionType.FENCE, 50.0).result == \
        mavlink.MAV_MISSION_INVALID_PARAM1
    assert check_item(fence(Command.FENCE_CIRCLE_INCLUSION, 0.0), MissionType.FENCE, 50.0) is not None
    f = fence_from_items(poly + excl + [circ])
    assert [(p.inclusion, len(p.vertices_deg)) for p in f.polygons] == [(True, 3), (False, 4)]
    assert f.polygons[0].vertices_deg[1] == pytest.approx((47.397842, 8.545694))
    assert f.circles[0].inclusion is False and f.circles[0].radius_m == 25.0 and f.return_point is None
    rally = item(mavlink.MAV_CMD_NAV_RALLY_POINT, mission_type=MissionType.RALLY)
    assert check_item(rally, MissionType.RALLY, 50.0) is None


def test_the_store_replaces_plans_whole_bumps_versions_and_tells_listeners():
    store, told = MissionStore(), []
    store.on_change(told.append)
    store.replace(MissionType.MISSION, [item(seq=0), item(seq=1)])
    store.replace(MissionType.FENCE, [fence(Command.FENCE_CIRCLE_INCLUSION, 50.0)])
    assert store.count(MissionType.MISSION) == 2 and store.version(MissionType.MISSION) == 1
    assert len(store.fence().circles) == 1 and store.rally_points() == ()
    store.clear(MissionType.ALL)
    assert [store.count(t) for t in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)] == [0, 0, 0]
    assert told == [MissionType.MISSION, MissionType.FENCE, MissionType.MISSION, MissionType.FENCE, MissionType.RALLY]
    assert store.version(MissionType.MISSION) == 2
