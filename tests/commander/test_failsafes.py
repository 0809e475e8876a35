"""The safety failsafes' triggers on their own: each condition, its delay, its action by parameter,
once per condition, and nothing on the ground."""
import dataclasses

import pytest

from autopilot.battery import ChargeState
from autopilot.commander.failsafes import FailsafeAction, SafetyFailsafe, SafetyInputs, SafetyMonitor
from autopilot.params.table import BY_NAME
from px4.wire import Severity

DEFAULTS = {name: spec.default for name, spec in BY_NAME.items()}
S = 1_000_000


def monitor(**params):
    return SafetyMonitor(dict(DEFAULTS, **params))


def test_data_link_loss_after_com_dl_loss_t_with_nav_dll_act():
    for value, action in ((0, None), (1, FailsafeAction.HOLD), (2, FailsafeAction.RETURN), (3, FailsafeAction.LAND),
                          (5, FailsafeAction.TERMINATE), (6, FailsafeAction.DISARM)):
        m = monitor(NAV_DLL_ACT=value, COM_DL_LOSS_T=10)
        assert m.update(SafetyInputs(9 * S, True, gcs_heartbeat_us=0)) == []
        fired = m.update(SafetyInputs(10 * S + 1, True, gcs_heartbeat_us=0))
        assert [t.action for t in fired] == ([action] if action else [])
        assert m.update(SafetyInputs(11 * S, True, gcs_heartbeat_us=0)) == []  # once
        if action:
            assert fired[0].text.startswith("Failsafe: data link lost")
            back = m.update(SafetyInputs(12 * S, True, gcs_heartbeat_us=12 * S))
            assert [(t.text, t.severity) for t in back] == [("Data link regained", Severity.INFO)]
    m = monitor(NAV_DLL_ACT=3)
    assert m.update(SafetyInputs(100 * S, True, gcs_heartbeat_us=None)) == []  # never had a link
    assert m.update(SafetyInputs(100 * S, False, gcs_heartbeat_us=0)) == []  # on the ground


@pytest.mark.parametrize("act, critical, emergency", [
    (0, FailsafeAction.WARN, FailsafeAction.WARN),
    (2, FailsafeAction.LAND, FailsafeAction.LAND),
    (3, FailsafeAction.RETURN, FailsafeAction.LAND),
])
def test_battery_levels_and_com_low_bat_act_after_com_bat_act_t(act, critical, emergency):
    m = monitor(COM_LOW_BAT_ACT=act, COM_BAT_ACT_T=5.0)
    low = m.update(SafetyInputs(0, True, battery=ChargeState.LOW))
    assert [(t.failsafe, t.action, t.severity) for t in low] == [
        (SafetyFailsafe.BATTERY_LOW, FailsafeAction.WARN, Severity.WARNING)]
    assert low[0].text == "Warning: low battery level"
    assert m.update(SafetyInputs(1 * S, True, battery=ChargeState.CRITICAL)) == []
    assert m.update(SafetyInputs(5 * S, True, battery=ChargeState.CRITICAL)) == []  # 4 s of the 5
    (crit,) = m.update(SafetyInputs(6 * S, True, battery=ChargeState.CRITICAL))
    assert (crit.failsafe, crit.action) == (SafetyFailsafe.BATTERY_CRITICAL, critical)
    m.update(SafetyInputs(7 * S, True, battery=ChargeState.EMERGENCY))
    (emer,) = m.update(SafetyInputs(12 * S, True, battery=ChargeState.EMERGENCY))
    assert (emer.failsafe, emer.action) == (SafetyFailsafe.BATTERY_EMERGENCY, emergency)
    assert m.update(SafetyInputs(20 * S, True, battery=ChargeState.EMERGENCY)) == []


def test_geofence_by_gf_action_and_back_inside():
    m = monitor(GF_MAX_HOR_DIST=20.0, GF_MAX_VER_DIST=10.0, GF_ACTION=3)
    assert m.update(SafetyInputs(0, True, distance_from_home_m=19.0, height_above_home_m=9.0)) == []
    (out,) = m.update(SafetyInputs(1, True, distance_from_home_m=21.0, height_above_home_m=5.0))
    assert out.action is FailsafeAction.RETURN and out.text == "Failsafe: geofence (21 m from home), returning"
    (back,) = m.update(SafetyInputs(2, True, distance_from_home_m=5.0, height_above_home_m=5.0))
    assert back.text == "Geofence: back inside"
    (up,) = m.update(SafetyInputs(3, True, distance_from_home_m=5.0, height_above_home_m=10.5))
    assert up.text == "Failsafe: geofence (height 10 m), returning"
    off = monitor(GF_MAX_HOR_DIST=0.0, GF_MAX_VER_DIST=0.0, GF_ACTION=4)
    assert off.update(SafetyInputs(0, True, distance_from_home_m=1e4, height_above_home_m=1e3)) == []
    no_pos = monitor(GF_MAX_HOR_DIST=20.0, GF_ACTION=4)
    assert no_pos.update(SafetyInputs(0, True, distance_from_home_m=None)) == []


def test_motor_and_imu_failures_fire_once_per_flight():
    m = monitor(COM_ACT_FAIL_ACT=2)
    (motor,) = m.update(SafetyInputs(0, True, failed_motor=3, motor_loss=0.97))
    assert motor.action is FailsafeAction.LAND and motor.text == "Failsafe: motor 3 lost 97% thrust, landing"
    assert m.update(SafetyInputs(1, True, failed_motor=3, motor_loss=0.97)) == []
    (imu,) = m.update(SafetyInputs(2, True, imu_fault="gyro stuck"))
    assert imu.action is FailsafeAction.TERMINATE and imu.severity is Severity.EMERGENCY
    assert imu.text == "Failsafe: IMU failure (gyro stuck), motors off"
    m.reset()
    assert len(m.update(SafetyInputs(3, True, imu_fault="accel off"))) == 1


def test_every_text_fits_one_statustext():
    m = monitor(GF_MAX_HOR_DIST=9000.0, GF_ACTION=3, NAV_DLL_ACT=6, COM_ACT_FAIL_ACT=3, COM_LOW_BAT_ACT=3)
    worst = SafetyInputs(0, True, gcs_heartbeat_us=-10**9, battery=ChargeState.EMERGENCY, distance_from_home_m=9999.0,
                         failed_motor=4, motor_loss=1.0, imu_fault="gyro garbage, accel garbage")
    texts = [t.text for t in m.update(worst)] + [t.text for t in m.update(dataclasses.replace(worst, now_us=10**8))]
    assert len(texts) >= 6 and max(len(t) for t in texts) <= 50, texts
    assert monitor(COM_ACT_FAIL_ACT=0).update(SafetyInputs(0, True, failed_motor=1)) == []
