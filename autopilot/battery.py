"""The battery as the autopilot sees it: the power module's voltage and current in, the charge
left and the warning level out (PX4's battery library; docs/safety.md, "Battery").

    V_cell  = V / n + I R                          load-compensated cell voltage (BAT1_R_INTERNAL)
    soc_V   = clip((V_cell - V_empty) / (V_charged - V_empty), 0, 1)     (BAT1_V_EMPTY, BAT1_V_CHARGED)
    soc_Q   = soc_0 - Q_drawn / capacity           coulomb counting (BAT1_CAPACITY > 0), soc_0 = soc_V
                                                   of the first reading
    soc     = soc_Q when the capacity is known, else soc_V low-passed (time constant FILTER_TAU_S)

The warning level follows BAT_LOW_THR, BAT_CRIT_THR and BAT_EMERGEN_THR and never goes back down
while armed (a sagging pack recovers a little at rest; PX4 keeps the worst level of the flight).
Pure: readings and parameters in, `BatteryStatus` out.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Mapping

FILTER_TAU_S = 2.0
STALE_US = 2_000_000  # no reading for this long: the battery is unhealthy (not present)


class ChargeState(enum.IntEnum):
    """MAV_BATTERY_CHARGE_STATE (the levels BATTERY_STATUS reports)."""

    UNDEFINED = 0
    OK = 1
    LOW = 2
    CRITICAL = 3
    EMERGENCY = 4


@dataclass(frozen=True, slots=True)
class BatteryReading:
    """One power-module reading (BATTERY_STATUS from the plant), vehicle time."""

    time_us: int
    voltage_v: float
    current_a: float  # -1: not measured
    consumed_mah: float  # -1: not measured


@dataclass(frozen=True)
class BatteryStatus:
    time_us: int | None = None
    voltage_v: float = math.nan
    current_a: float = math.nan
    consumed_mah: float = math.nan
    remaining: float = math.nan  # 0..1
    cells: int = 0
    state: ChargeState = ChargeState.UNDEFINED
    healthy: bool = False  # readings arrive and are plausible


def battery_reading_from_mavlink(msg, time_us: int) -> BatteryReading | None:
    """A BATTERY_STATUS (the pack voltage in cell 0, or the cells' sum) -> reading; None when it
    carries no usable voltage."""
    cells = [v for v in msg.voltages if v != 65535]
    if not cells:
        return None
    voltage = sum(cells) * 1e-3
    current = msg.current_battery * 0.01 if msg.current_battery >= 0 else -1.0
    consumed = float(msg.current_consumed) if msg.current_consumed >= 0 else -1.0
    return BatteryReading(time_us, voltage, current, consumed)


class BatteryMonitor:
    """Parameters read: BAT1_N_CELLS, BAT1_V_EMPTY, BAT1_V_CHARGED, BAT1_R_INTERNAL, BAT1_CAPACITY,
    BAT_LOW_THR, BAT_CRIT_THR, BAT_EMERGEN_THR."""

    def __init__(self, params: Mapping[str, float]) -> None:
        self._p = params
        self.status = BatteryStatus()
        self._soc_filtered: float | None = None
        self._soc_start: float | None = None
        self._consumed_start_mah = 0.0
        self._worst = ChargeState.OK

    def on_reading(self, r: BatteryReading, armed: bool) -> BatteryStatus:
        p = self._p
        if not (math.isfinite(r.voltage_v) and r.voltage_v > 0.0):
            self.status = BatteryStatus(r.time_us, cells=self.status.cells, state=self.status.state)
            return self.status
        n = max(int(p["BAT1_N_CELLS"]), 1)
        current = r.current_a if math.isfinite(r.current_a) and r.current_a >= 0 else 0.0
        v_cell = r.voltage_v / n + current * float(p["BAT1_R_INTERNAL"])
        v_empty, v_full = float(p["BAT1_V_EMPTY"]), float(p["BAT1_V_CHARGED"])
        soc_v = min(max((v_cell - v_empty) / max(v_full - v_empty, 1e-3), 0.0), 1.0)
        dt_s = 0.0 if self.status.time_us is None else max((r.time_us - self.status.time_us) * 1e-6, 0.0)
        if self._soc_filtered is None:
            self._soc_filtered = soc_v
        else:
            self._soc_filtered += (1.0 - math.exp(-dt_s / FILTER_TAU_S)) * (soc_v - self._soc_filtered)
        capacity = float(p["BAT1_CAPACITY"])
        if capacity > 0 and r.consumed_mah >= 0:
            if self._soc_start is None:
                self._soc_start, self._consumed_start_mah = soc_v, r.consumed_mah
            soc = self._soc_start - (r.consumed_mah - self._consumed_start_mah) / capacity
        else:
            soc = self._soc_filtered
        soc = min(max(soc, 0.0), 1.0)
        level = self._level(soc)
        if armed:
            level = self._worst = max(self._worst, level)
        else:
            self._worst = level
        self.status = BatteryStatus(r.time_us, r.voltage_v, r.current_a, r.consumed_mah, soc, n, level, True)
        return self.status

    def _level(self, soc: float) -> ChargeState:
        p = self._p
        if soc <= float(p["BAT_EMERGEN_THR"]):
            return ChargeState.EMERGENCY
        if soc <= float(p["BAT_CRIT_THR"]):
            return ChargeState.CRITICAL
        if soc <= float(p["BAT_LOW_THR"]):
            return ChargeState.LOW
        return ChargeState.OK

    def current(self, now_us: int) -> BatteryStatus:
        """The status now: unhealthy once readings have stopped for STALE_US."""
        s = self.status
        if s.time_us is not None and s.healthy and now_us - s.time_us > STALE_US:
            self.status = s = BatteryStatus(s.time_us, s.voltage_v, s.current_a, s.consumed_mah, s.remaining, s.cells,
                                            s.state, False)
        return s
