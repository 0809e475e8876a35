"""The flight battery: a LiPo pack drained by the rotors' power (docs/safety.md, "Battery").

    P_mech = Σ_i d O_i³                      rotor drag torque × speed [W] (d the drag coefficient)
    I      = P_mech / (eta V) + I_avionics    [A], V the terminal voltage of the previous step
    Q'     = -I                               charge [C]; soc = Q / Q_capacity
    V      = n (OCV(soc) - R I)               terminal voltage: open-circuit voltage of a LiPo cell
                                              (table below) minus the sag across the internal
                                              resistance R per cell

The open-circuit curve is a typical LiPo discharge at low rate (3.27 V empty, 4.20 V full). Pure:
`step(dt, rotor speeds)` in, `BatteryReading` out.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

# soc -> open-circuit cell voltage [V] (LiPo, low-rate discharge)
OCV_SOC = (0.00, 0.05, 0.10, 0.15, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.00)
OCV_V = (3.27, 3.61, 3.69, 3.71, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.97, 4.06, 4.20)


def open_circuit_cell_v(soc: float) -> float:
    return float(np.interp(soc, OCV_SOC, OCV_V))


_OCV_SLOPES = tuple((OCV_V[j + 1] - OCV_V[j]) / (OCV_SOC[j + 1] - OCV_SOC[j]) for j in range(len(OCV_SOC) - 1))


def open_circuit_cell_v_fast(soc: float) -> float:
    """`open_circuit_cell_v` without numpy (about 0.3 µs instead of 2): `np.interp`'s arithmetic,
    slope (v[j+1] - v[j]) / (s[j+1] - s[j]) times (soc - s[j]) plus v[j], the ends held, NaN
    passed through; equal to the last bit (tests/sitl/test_battery.py)."""
    if soc != soc:
        return soc
    j = bisect_right(OCV_SOC, soc) - 1
    if j < 0:
        return OCV_V[0]
    if j >= len(OCV_SOC) - 1 or OCV_SOC[j] == soc:
        return OCV_V[j]
    slope = _OCV_SLOPES[j]
    v = slope * (soc - OCV_SOC[j]) + OCV_V[j]
    if v != v:  # np.interp: a NaN from one side is tried from the other
        v = slope * (soc - OCV_SOC[j + 1]) + OCV_V[j + 1]
        if v != v and OCV_V[j] == OCV_V[j + 1]:
            v = OCV_V[j]
    return v


@dataclass(frozen=True)
class BatteryConfig:
    """The pack. Defaults: a 3S 2200 mAh pack, about 20 min of hover for the 1 kg vehicle.

    cells : cells in series;  capacity_mah : charge when full;  start_soc : charge at the start (0..1]
    r_cell_ohm : internal resistance per cell;  efficiency : motors and ESCs, electrical -> shaft
    avionics_a : constant draw of everything else
    """

    cells: int = 3
    capacity_mah: float = 2200.0
    start_soc: float = 1.0
    r_cell_ohm: float = 0.005
    efficiency: float = 0.7
    avionics_a: float = 0.5

    def __post_init__(self) -> None:
        if not (isinstance(self.cells, int) and 1 <= self.cells <= 14):
            raise ValueError(f"battery cells must be 1..14, got {self.cells!r}")
        for name in ("capacity_mah", "efficiency"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"battery {name} must be positive, got {v!r}")
        if not (0.0 < self.start_soc <= 1.0):
            raise ValueError(f"battery start_soc must be in (0, 1], got {self.start_soc!r}")
        if not (self.r_cell_ohm >= 0 and self.avionics_a >= 0 and self.efficiency <= 1.0):
            raise ValueError("battery r_cell_ohm and avionics_a must be >= 0, efficiency <= 1")


@dataclass(frozen=True, slots=True)
class BatteryReading:
    """What the power module measures (and the pack's true charge, for tests and logs)."""

    time_us: int
    voltage_v: float
    current_a: float
    consumed_mah: float
    soc: float
    cells: int


class Battery:
    def __init__(self, config: BatteryConfig, drag_coeff_n_m_s2: float) -> None:
        self.config = config
        self._d = drag_coeff_n_m_s2
        self.reset()

    def reset(self) -> None:
        c = self.config
        self._charge_c = c.start_soc * c.capacity_mah * 3.6
        self._consumed_c = 0.0
        self._current_a = c.avionics_a
        self._voltage_v = c.cells * open_circuit_cell_v(c.start_soc)

    @property
    def soc(self) -> float:
        return max(self._charge_c / (self.config.capacity_mah * 3.6), 0.0)

    def step(self, dt_s: float, rotor_omega_rad_s) -> None:
        """Drain the pack over `dt_s` at the rotors' power."""
        c = self.config
        p_mech = self._d * sum(abs(o) ** 3 for o in rotor_omega_rad_s)
        v = max(self._voltage_v, 0.5 * c.cells * OCV_V[0])  # an empty pack does not divide by ~0
        i = p_mech / (c.efficiency * v) + c.avionics_a
        self._charge_c -= i * dt_s
        self._consumed_c += i * dt_s
        self._current_a = i
        self._voltage_v = max(c.cells * (open_circuit_cell_v(self.soc) - c.r_cell_ohm * i), 0.0)

    def step4(self, dt_s: float, o1: float, o2: float, o3: float, o4: float) -> None:
        """`step` for four rotor speeds given as floats, without numpy (`open_circuit_cell_v_fast`):
        the same state to the last bit (tests/sitl/test_battery.py), in about a fifth of the time."""
        c = self.config
        p_mech = self._d * (abs(o1) ** 3 + abs(o2) ** 3 + abs(o3) ** 3 + abs(o4) ** 3)
        v = max(self._voltage_v, 0.5 * c.cells * OCV_V[0])
        i = p_mech / (c.efficiency * v) + c.avionics_a
        self._charge_c -= i * dt_s
        self._consumed_c += i * dt_s
        self._current_a = i
        soc = max(self._charge_c / (c.capacity_mah * 3.6), 0.0)
        self._voltage_v = max(c.cells * (open_circuit_cell_v_fast(soc) - c.r_cell_ohm * i), 0.0)

    def reading(self, time_us: int) -> BatteryReading:
        return BatteryReading(time_us, self._voltage_v, self._current_a, self._consumed_c / 3.6, self.soc,
                              self.config.cells)
