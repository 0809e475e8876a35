"""The autopilot's battery monitor against the plant's battery model: the charge left from the
load-compensated voltage or by counting charge, and warning levels that only rise in flight."""
import math

import pytest

from autopilot.battery import BatteryMonitor, BatteryReading, ChargeState, battery_reading_from_mavlink
from autopilot.params.table import BY_NAME
from quadrotor.airframe import BRESCIANI
from sitl.battery import Battery, BatteryConfig, open_circuit_cell_v
from sitl.hil_bridge import HilCodec
from sitl.sensors import Home

DEFAULTS = {name: spec.default for name, spec in BY_NAME.items()}


def wire(reading):
    """Through the plant's BATTERY_STATUS and the autopilot's decoder (the real path)."""
    codec = HilCodec(Home(), 500.0)
    msg = codec.mav.parse_char(codec.battery_status(reading))
    return battery_reading_from_mavlink(msg, reading.time_us)


def fly(battery, monitor, seconds, omega, armed=True, t0_us=0, dt_s=0.1):
    status, t = None, t0_us
    for _ in range(int(round(seconds / dt_s))):
        battery.step(dt_s, (omega,) * 4)
        t += int(dt_s * 1e6)
        status = monitor.on_reading(wire(battery.reading(t)), armed)
    return status, t


def test_voltage_estimate_under_load_tracks_the_pack_and_the_levels_rise():
    pack = Battery(BatteryConfig(capacity_mah=300.0), BRESCIANI.drag_coeff_n_m_s2)
    monitor = BatteryMonitor(DEFAULTS)
    hover = BRESCIANI.hover_omega_rad_s
    status, t = fly(pack, monitor, 1.0, hover)
    assert status.state is ChargeState.OK and status.remaining > 0.9 and status.healthy
    assert status.voltage_v == pytest.approx(pack.reading(t).voltage_v, abs=1e-3)
    assert status.current_a == pytest.approx(pack.reading(t).current_a, abs=0.01)
    levels = []
    for _ in range(400):
        status, t = fly(pack, monitor, 1.0, hover, t0_us=t)
        levels.append(status.state)
        if status.state is ChargeState.EMERGENCY:
            break
    assert levels[-1] is ChargeState.EMERGENCY
    assert levels == sorted(levels)  # never back down in flight
    first = {lvl: i for i, lvl in reversed(list(enumerate(levels)))}
    assert first[ChargeState.LOW] < first[ChargeState.CRITICAL] < first[ChargeState.EMERGENCY]
    # the voltage scale is PX4's (linear between BAT1_V_EMPTY and BAT1_V_CHARGED): it calls the pack
    # empty with some charge left, never after it is gone
    assert 0.0 < pack.soc < 0.2


def test_load_compensation_keeps_the_estimate_through_a_throttle_step():
    pack = Battery(BatteryConfig(r_cell_ohm=0.01, start_soc=0.6), BRESCIANI.drag_coeff_n_m_s2)
    params = dict(DEFAULTS, BAT1_R_INTERNAL=0.01)
    monitor = BatteryMonitor(params)
    status, t = fly(pack, monitor, 10.0, BRESCIANI.hover_omega_rad_s)
    before = status.remaining
    assert 0.3 < before < 0.9  # on the voltage scale, not clipped at full
    status, t = fly(pack, monitor, 10.0, 450.0, t0_us=t)  # near full throttle: ~50 A
    assert pack.reading(t).current_a > 40.0
    # the estimate is the voltage scale read at the open-circuit voltage, sag removed (the filter
    # lags the 10 s drain a little)
    ideal = (open_circuit_cell_v(pack.soc) - 3.6) / 0.45
    assert ideal < before and status.remaining == pytest.approx(ideal, abs=0.02)
    uncompensated = BatteryMonitor(dict(DEFAULTS, BAT1_R_INTERNAL=0.0))
    fly(pack, uncompensated, 10.0, BRESCIANI.hover_omega_rad_s)
    s2, _ = fly(pack, uncompensated, 10.0, 450.0, t0_us=t)
    assert s2.remaining < status.remaining - 0.1  # without it the sag reads as lost charge


def test_coulomb_counting_with_a_known_capacity():
    pack = Battery(BatteryConfig(capacity_mah=500.0), BRESCIANI.drag_coeff_n_m_s2)
    monitor = BatteryMonitor(dict(DEFAULTS, BAT1_CAPACITY=500.0))
    status, t = fly(pack, monitor, 60.0, BRESCIANI.hover_omega_rad_s)
    drawn = pack.reading(t).consumed_mah
    assert status.remaining == pytest.approx(1.0 - (drawn - drawn / 600.0) / 500.0, abs=0.01)


def test_levels_fall_back_on_the_ground_and_readings_that_stop_make_it_unhealthy():
    monitor = BatteryMonitor(DEFAULTS)
    v_low = 3 * (3.6 + 0.10 * 0.45)  # 10 % on the voltage scale: below BAT_LOW_THR
    assert monitor.on_reading(BatteryReading(0, v_low, 0.0, 0.0), armed=True).state is ChargeState.LOW
    assert monitor.on_reading(BatteryReading(100_000, 12.6, 0.0, 0.0), armed=True).state is ChargeState.LOW
    assert monitor.on_reading(BatteryReading(10_000_000, 12.6, 0.0, 0.0), armed=False).state is ChargeState.OK
    assert monitor.current(10_000_000).healthy and not monitor.current(13_000_000).healthy
    bad = monitor.on_reading(BatteryReading(14_000_000, math.nan, 0.0, 0.0), armed=False)
    assert not bad.healthy
