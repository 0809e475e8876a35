"""The commander as a pure state machine on an injected vehicle clock."""

import pytest

from autopilot.battery import ChargeState

from autopilot.commander.commander import Commander
from autopilot.commander.types import (Failsafe, GuidanceKind, LandedState, Observation, PrearmFailure, SystemStatus,
                                       Verdict)
from autopilot.commander.modes import SUPPORTED_MODES
from px4.modes import FlightMode, decode_custom_mode, encode_custom_mode, mode_from_codes
from autopilot.params.store import ParamStore


class Clock:
    def __init__(self):
        self.t_us = 0

    def __call__(self):
        return self.t_us

    def advance(self, s):
        self.t_us += int(s * 1e6)


GOOD = Observation(plant_alive=True, estimator_valid=True, gains_verified=True, controller_ready=True)


@pytest.fixture
def env():
    clock = Clock()
    params = ParamStore(None)
    c = Commander(clock, params)
    c.observe(GOOD)
    return c, clock, params


def fly(c, clock, seconds, altitude, climb=0.0, dt=0.01):
    for _ in range(int(seconds / dt)):
        clock.advance(dt)
        c.observe(Observation(altitude, climb, 0.0, True, True, True, True))


def test_custom_mode_encoding_matches_px4():
    assert FlightMode.AUTO_TAKEOFF.custom_mode == (4 << 16) | (2 << 24)
    assert decode_custom_mode(FlightMode.AUTO_LAND.custom_mode) == (4, 6)
    assert mode_from_codes(6, 0) is FlightMode.OFFBOARD
    assert mode_from_codes(4, 0) is FlightMode.AUTO_LOITER
    assert mode_from_codes(1, 0) is FlightMode.MANUAL and FlightMode.MANUAL not in SUPPORTED_MODES  # needs sticks
    assert mode_from_codes(9, 0) is None
    assert encode_custom_mode(2) == 131072


def test_each_prearm_failure_refuses_arming_with_its_reason():
    for failing in PrearmFailure:
        clock = Clock()
        c = Commander(clock, ParamStore(None))
        fields = {"plant_alive": True, "estimator_valid": True, "gains_verified": True, "controller_ready": True,
                  "plant_rate_ok": True}
        key, bad = {PrearmFailure.PLANT_LINK: ("plant_alive", False),
                    PrearmFailure.ESTIMATOR: ("estimator_valid", False),
                    PrearmFailure.GAINS: ("gains_verified", False), PrearmFailure.CONTROLLER: ("controller_ready", False),
                    PrearmFailure.PLANT_RATE: ("plant_rate_ok", False), PrearmFailure.IMU: ("imu_fault", "gyro stuck"),
                    PrearmFailure.BATTERY: ("battery", ChargeState.CRITICAL)}[failing]
        fields[key] = bad
        c.observe(Observation(**fields))
        d = c.arm()
        assert not d.accepted and failing.value in d.reason
        assert not c.armed
        assert any(failing.value in n.text for n in c.drain_notices())


def test_force_arm_skips_soft_checks_but_not_missing_controller():
    clock = Clock()
    c = Commander(clock, ParamStore(None))
    c.observe(Observation(plant_alive=True, estimator_valid=False, gains_verified=False, controller_ready=True))
    assert c.arm(force=True).accepted and c.armed
    c2 = Commander(clock, ParamStore(None))
    c2.observe(Observation(plant_alive=True, estimator_valid=True, gains_verified=True, controller_ready=False))
    assert c2.arm(force=True).verdict is Verdict.DENIED


def test_arm_and_disarm_are_idempotent(env):
    c, clock, _ = env
    assert c.arm().accepted and c.arm().accepted and c.armed
    assert c.system_status is SystemStatus.ACTIVE
    assert c.disarm().accepted and c.disarm().accepted and not c.armed
    assert c.system_status is SystemStatus.STANDBY


def test_disarm_in_air_needs_force(env):
    c, clock, _ = env
    c.arm()
    fly(c, clock, 0.5, altitude=2.0)
    assert c.landed_state is LandedState.IN_AIR
    assert c.disarm().verdict is Verdict.DENIED and c.armed
    assert c.disarm(force=True).accepted and not c.armed


def test_takeoff_ramps_to_altitude_then_loiters(env):
    c, clock, params = env
    params.set("MIS_TAKEOFF_ALT", 3.0)
    c.arm()
    assert c.takeoff(None).accepted and c.mode is FlightMode.AUTO_TAKEOFF
    clock.advance(1.0)
    g = c.guidance()
    assert g.kind is GuidanceKind.TAKEOFF
    assert g.altitude_m == pytest.approx(params["MPC_TKO_SPEED"] * 1.0, abs=0.02)
    fly(c, clock, 0.2, altitude=1.0)
    assert c.landed_state is LandedState.TAKEOFF
    fly(c, clock, 0.05, altitude=2.95)
    assert c.mode is FlightMode.AUTO_LOITER
    g = c.guidance()
    assert g.kind is GuidanceKind.HOLD and g.altitude_m == 3.0


def test_land_detects_touchdown_and_disarms(env):
    c, clock, params = env
    c.arm()
    fly(c, clock, 0.5, altitude=2.0)
    assert c.land().accepted and c.mode is FlightMode.AUTO_LAND
    g = c.guidance()
    assert g.kind is GuidanceKind.LAND and g.climb_rate_m_s == -params["MPC_LAND_SPEED"]
    fly(c, clock, 1.0, altitude=1.0, climb=-0.7)
    assert c.landed_state is LandedState.LANDING and c.armed
    fly(c, clock, params["LNDMC_TRIG_TIME"] + 0.1, altitude=0.02, climb=0.0)
    assert c.landed_state is LandedState.ON_GROUND and c.armed
    fly(c, clock, params["COM_DISARM_LAND"] + 0.1, altitude=0.02)
    assert not c.armed


def test_offboard_needs_a_fresh_setpoint(env):
    c, clock, params = env
    d = c.set_mode(FlightMode.OFFBOARD)
    assert d.verdict is Verdict.TEMPORARILY_REJECTED
    c.offboard_setpoint_received()
    clock.advance(params["COM_OF_LOSS_T"] + 0.1)
    assert not c.set_mode(FlightMode.OFFBOARD).accepted
    c.offboard_setpoint_received()
    assert c.set_mode(FlightMode.OFFBOARD).accepted and c.mode is FlightMode.OFFBOARD


@pytest.mark.parametrize("action,expected", [(0, FlightMode.AUTO_LAND), (1, FlightMode.AUTO_LOITER)])
def test_offboard_loss_runs_the_configured_action(env, action, expected):
    c, clock, params = env
    params.set("COM_OBL_ACT", action)
    c.offboard_setpoint_received()
    c.arm()
    assert c.set_mode(FlightMode.OFFBOARD).accepted
    for _ in range(5):
        fly(c, clock, 0.2, altitude=2.0)
        c.offboard_setpoint_received()
    assert c.mode is FlightMode.OFFBOARD
    fly(c, clock, params["COM_OF_LOSS_T"] + 0.05, altitude=2.0)
    assert c.mode is expected
    assert Failsafe.OFFBOARD_LOSS in c.failsafes and c.system_status is SystemStatus.CRITICAL
    assert any("offboard lost" in n.text for n in c.drain_notices())


def test_plant_loss_while_armed_is_a_failsafe(env):
    c, clock, _ = env
    c.arm()
    c.observe(Observation(0.0, 0.0, 0.0, False, False, True, True))
    assert c.system_status is SystemStatus.CRITICAL and Failsafe.PLANT_LOSS in c.failsafes
    c.observe(GOOD)
    assert Failsafe.PLANT_LOSS not in c.failsafes


def test_preflight_auto_disarm(env):
    c, clock, params = env
    c.arm()
    fly(c, clock, params["COM_DISARM_PRFLT"] - 0.5, altitude=0.0)
    assert c.armed
    fly(c, clock, 1.0, altitude=0.0)
    assert not c.armed


def test_unsupported_mode_is_denied(env):
    c, _, _ = env
    d = c.set_mode(None, "mode 9/0")
    assert d.verdict is Verdict.DENIED and "mode 9/0" in d.reason
    for mode in set(FlightMode) - SUPPORTED_MODES:
        d = c.set_mode(mode)
        assert d.verdict is Verdict.DENIED and mode.name in d.reason and c.mode is FlightMode.ALTCTL
