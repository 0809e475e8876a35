"""The navigator through the commander (pure, on a fake clock), flying a kinematic vehicle that
does exactly what the guidance asks: holds, goto, return, missions and the loss of position."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.commander import Commander
from autopilot.commander.types import Failsafe, GuidanceKind, LandedState, Observation, Verdict
from autopilot.navigation.mission import Frame, MissionItem, MissionStore, MissionType
from autopilot.navigation.mission_runner import MissionState
from autopilot.params.store import ParamStore
from px4.modes import FlightMode
from quadrotor.frames import GeodeticOrigin

HOME = GeodeticOrigin(47.397742, 8.545594, 488.0)
DT = 0.004


class Clock:
    def __init__(self):
        self.t_us = 0

    def __call__(self):
        return self.t_us


class Kinematic:
    """Position = the guidance's horizontal setpoint, altitude = its altitude target (or the
    integrated climb rate, stopped by the ground)."""

    def __init__(self):
        self.pos, self.vel, self.alt, self.climb, self.horizontal_ok = np.zeros(2), np.zeros(2), 0.0, 0.0, True

    def obs(self):
        return Observation(self.alt, self.climb, 0.0, True, True, True, True, pos_ne_m=tuple(self.pos),
                           vel_ne_m_s=tuple(self.vel), horizontal_ok=self.horizontal_ok, origin=HOME)

    def follow(self, g):
        if g.kind is GuidanceKind.IDLE:
            self.vel[:], self.climb = 0.0, 0.0
            return
        if g.horizontal is not None and g.horizontal.pos_ne_m is not None:
            new = np.array(g.horizontal.pos_ne_m)
            self.vel, self.pos = (new - self.pos) / DT, new
        if g.altitude_m is not None:
            self.climb, self.alt = (g.altitude_m - self.alt) / DT, g.altitude_m
        else:
            self.alt = max(0.0, self.alt + g.climb_rate_m_s * DT)
            self.climb = g.climb_rate_m_s if self.alt > 0.0 else 0.0


class Sim:
    def __init__(self, **params):
        self.clock, self.params, self.store = Clock(), ParamStore(None), MissionStore()
        for k, v in params.items():
            assert self.params.set(k, v).ok
        self.c = Commander(self.clock, self.params, missions=self.store)
        self.v = Kinematic()
        self.c.observe(self.v.obs())
        self.track = []

    def run(self, seconds, until=None):
        for _ in range(int(seconds / DT)):
            self.clock.t_us += int(DT * 1e6)
            self.c.observe(self.v.obs())
            self.v.follow(self.c.guidance())
            self.track.append((self.clock.t_us * 1e-6, *self.v.pos, self.v.alt, self.c.mode))
            if until is not None and until(self):
                return True
        return False

    def notices(self):
        return [n.text for n in self.c.drain_notices()]

    def takeoff(self, alt=3.0):
        assert self.c.arm().accepted and self.c.takeoff(alt).accepted
        assert self.run(20, lambda s: s.c.mode is FlightMode.AUTO_LOITER)

    def upload(self, items):
        self.store.replace(MissionType.MISSION, [MissionItem(i, *it) for i, it in enumerate(items)])


def wp(n, e, alt, command=mavlink.MAV_CMD_NAV_WAYPOINT, p=(0.0, 0.0, 0.0, math.nan), frame=Frame.GLOBAL_RELATIVE_ALT_INT):
    lat, lon, _ = HOME.to_geodetic((n, e, 0.0))
    return (int(frame), int(command), 0, 1, *p, int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt))


def do(command, p):
    return (int(Frame.MISSION), int(command), 0, 1, *p, 0, 0, math.nan)


def test_takeoff_holds_the_point_and_a_hold_entered_in_motion_stops_where_braking_ends():
    s = Sim()
    s.takeoff(3.0)
    assert s.v.alt == pytest.approx(3.0, abs=0.01) and np.allclose(s.v.pos, 0.0, atol=1e-6)
    s.v.vel = np.array([4.0, 0.0])  # the vehicle is moving north when POSCTL is entered
    s.c.observe(s.v.obs())
    assert s.c.set_mode(FlightMode.POSCTL).accepted
    s.run(10)
    stop = 4.0 ** 2 / (2 * 0.5 * s.params["MPC_ACC_HOR"])
    assert s.v.pos[0] == pytest.approx(stop, abs=0.02) and abs(s.v.pos[1]) < 1e-9
    g = s.c.guidance()
    assert g.kind is GuidanceKind.HOLD and g.altitude_m == pytest.approx(3.0, abs=0.01)


def test_without_a_position_estimate_the_holds_fly_level_and_say_so():
    s = Sim()
    s.takeoff(3.0)
    s.notices()
    s.v.horizontal_ok = False
    s.run(0.1)
    g = s.c.guidance()
    assert g.horizontal is None and g.altitude_m == pytest.approx(3.0) and s.c.mode is FlightMode.AUTO_LOITER
    assert "Position lost: holding altitude, level" in s.notices()
    s.v.pos = np.array([2.0, 1.0])  # drifted while blind: the hold is taken where it is now
    s.v.horizontal_ok = True
    s.run(3)
    assert "Position regained" in s.notices() and np.allclose(s.v.pos, [2.0, 1.0], atol=1e-6)


def test_reposition_flies_to_the_point_at_the_cruise_speed_and_holds_there():
    s = Sim()
    assert not s.c.reposition((10.0, 5.0, -4.0)).accepted  # not flying
    s.takeoff(3.0)
    assert s.c.reposition((30.0, 20.0, -4.0)).accepted and s.c.mode is FlightMode.AUTO_LOITER
    s.run(25)
    assert np.allclose(s.v.pos, [30.0, 20.0], atol=0.01) and s.v.alt == pytest.approx(4.0, abs=0.01)
    t = np.array([r[:4] for r in s.track])
    speed = np.hypot(np.diff(t[:, 1]), np.diff(t[:, 2])) / DT
    assert speed.max() == pytest.approx(s.params["MPC_XY_CRUISE"], rel=0.02)


def test_return_climbs_first_flies_home_lands_there_and_disarms():
    s = Sim(RTL_RETURN_ALT=6.0)
    assert s.c.set_mode(FlightMode.AUTO_RTL).verdict is Verdict.DENIED  # not flying
    s.takeoff(3.0)
    s.c.navigator.set_home((2.0, -1.0, 0.0))
    s.c.reposition((20.0, 10.0, -3.0))
    s.run(15)
    assert s.c.set_mode(FlightMode.AUTO_RTL).accepted
    start = len(s.track)
    s.run(60, lambda s: not s.c.armed)
    assert not s.c.armed and np.allclose(s.v.pos, [2.0, -1.0], atol=0.01) and s.v.alt == 0.0
    t = np.array([r[:4] for r in s.track[start:]])
    top = np.argmax(t[:, 3] >= 6.0 - 0.01)
    assert np.allclose(t[: top + 1, 1:3], [20.0, 10.0], atol=0.05)  # straight up before going home
    assert 6.0 - s.params["NAV_MC_ALT_RAD"] < t[:, 3].max() <= 6.0 + 1e-6
    assert any(r[4] is FlightMode.AUTO_RTL for r in s.track[start:])


def test_a_mission_started_on_the_ground_flies_every_item_in_order_and_lands():
    s = Sim(MIS_TAKEOFF_ALT=2.0)
    s.upload([wp(0, 0, 3, mavlink.MAV_CMD_NAV_TAKEOFF), wp(10, 0, 3, p=(1.0, 0.5, 0, math.nan)),
              do(mavlink.MAV_CMD_DO_CHANGE_SPEED, (1.0, 2.0, -1.0, 0.0)), wp(10, 10, 5),
              do(mavlink.MAV_CMD_NAV_DELAY, (2.0, -1, -1, -1)), wp(0, 0, 3, mavlink.MAV_CMD_NAV_LAND)])
    assert s.c.set_mode(FlightMode.AUTO_MISSION).accepted and s.c.arm().accepted
    reached, times = [], {}
    for _ in range(int(90 / DT)):
        s.run(DT)
        for seq in s.c.navigator.mission.drain_reached():
            reached.append(seq)
            times[seq] = s.clock.t_us * 1e-6
        if not s.c.armed:
            break
    assert reached == [0, 1, 2, 3, 4, 5] and not s.c.armed and np.allclose(s.v.pos, [0, 0], atol=0.01)
    assert times[4] - times[3] >= 2.0  # NAV_DELAY held
    assert s.c.navigator.mission.state(False) is MissionState.COMPLETE
    t = np.array([r[:4] for r in s.track])
    leg = (t[:, 0] > times[2]) & (t[:, 0] < times[3])  # after DO_CHANGE_SPEED 2 m/s
    assert (np.hypot(np.diff(t[leg, 1]), np.diff(t[leg, 2])) / DT).max() == pytest.approx(2.0, rel=0.02)


def test_mission_items_hold_loiter_for_ever_and_return():
    s = Sim()
    s.upload([wp(5, 0, 3, mavlink.MAV_CMD_NAV_LOITER_UNLIM)])
    s.takeoff(3.0)
    assert s.c.start_mission().accepted
    s.run(10)
    assert s.c.navigator.mission.drain_reached() == [0] and s.c.mode is FlightMode.AUTO_MISSION
    assert s.c.navigator.mission.current_seq == 0 and np.allclose(s.v.pos, [5, 0], atol=0.01)
    s.upload([wp(0, 5, 3), do(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (0, 0, 0, 0))])  # replaced while flown
    s.run(20, lambda s: s.c.mode is FlightMode.AUTO_RTL)
    assert s.c.mode is FlightMode.AUTO_RTL and s.c.navigator.mission.drain_reached() == [0, 1]
    assert np.allclose(s.v.pos, [0, 5], atol=2.1)  # left the mission at its point for the return


def test_position_loss_in_a_mission_lands_as_a_failsafe_and_the_current_item_can_be_set():
    s = Sim()
    s.upload([wp(30, 0, 3), wp(30, 30, 3), wp(0, 30, 3)])
    s.takeoff(3.0)
    assert s.c.start_mission(first_seq=2).accepted
    s.run(2)
    assert s.v.pos[1] > 0.5 and s.v.pos[0] < 0.5  # heading for item 2 (0, 30)
    assert s.c.navigator.set_mission_current(0)
    s.run(2)
    assert s.v.vel[0] > 0.5  # now for item 0 (30, 0)
    s.notices()
    s.v.horizontal_ok = False
    s.run(0.1)
    assert s.c.mode is FlightMode.AUTO_LAND and Failsafe.POSITION_LOSS in s.c.failsafes
    assert "Failsafe: position lost, landing" in s.notices() and s.c.guidance().horizontal is None
    s.run(10)
    assert s.c.landed_state in (LandedState.LANDING, LandedState.ON_GROUND)


def test_automatic_modes_refuse_what_they_cannot_fly():
    s = Sim()
    assert "no mission" in s.c.set_mode(FlightMode.AUTO_MISSION).reason
    s.upload([wp(5, 0, 3)])
    s.v.horizontal_ok = False
    s.c.observe(s.v.obs())
    assert "no global position" in s.c.set_mode(FlightMode.AUTO_MISSION).reason
    assert not s.c.start_mission(first_seq=7).accepted
