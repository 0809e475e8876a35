"""What the plant sends when: sensor rate gates and the per-sample message bundle.

A `RateGate` fires at multiples of its period in simulated time (integer µs, no drift). The
`Sampler` reads the plant truth once per sample and packs, in this order, HIL_STATE_QUATERNION
(when due), HIL_GPS (when due) and HIL_SENSOR last: the autopilot steps on HIL_SENSOR, so
everything it needs has arrived before it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.hil_bridge import HilCodec
from sitl.plant import Plant
from sitl.sensors import SensorSuite
from sitl.truth import vehicle_state_from_truth


@dataclass(frozen=True)
class SampleRates:
    """Sensor output rates [Hz]. `state_hz` None: HIL_STATE_QUATERNION with every sample."""

    imu_hz: float = 250.0
    mag_hz: float = 100.0
    baro_hz: float = 50.0
    gps_hz: float = 10.0
    state_hz: float | None = None

    def __post_init__(self) -> None:
        for name in ("imu_hz", "mag_hz", "baro_hz", "gps_hz", "state_hz"):
            v = getattr(self, name)
            if v is None and name == "state_hz":
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"SampleRates.{name} must be a positive rate, got {v!r}")


class RateGate:
    """Fires once per `1 / rate_hz` of simulated time, starting at t = 0."""

    def __init__(self, rate_hz: float | None) -> None:
        self.period_us = None if rate_hz is None else max(1, int(round(1e6 / rate_hz)))
        self.next_us = 0

    def reset(self) -> None:
        self.next_us = 0

    def due(self, time_us: int) -> bool:
        """True (and re-armed) when `time_us` reached the next firing time; None rate: always."""
        if self.period_us is None:
            return True
        if time_us < self.next_us:
            return False
        self.next_us += self.period_us
        if self.next_us <= time_us:  # fell behind by more than a period: skip to the grid, do not burst
            self.next_us = (time_us // self.period_us + 1) * self.period_us
        return True


class Sampler:
    """Turns the plant's current truth into the datagrams of one sample."""

    def __init__(self, plant: Plant, sensors: SensorSuite, codec: HilCodec, rates: SampleRates, imu_every_sample: bool) -> None:
        self.plant, self.sensors, self.codec, self.rates = plant, sensors, codec, rates
        self.imu = RateGate(None if imu_every_sample else rates.imu_hz)
        self.state = RateGate(rates.state_hz if rates.state_hz is not None else (None if imu_every_sample else rates.imu_hz))
        self.gps = RateGate(rates.gps_hz)
        self.mag = RateGate(rates.mag_hz)
        self.baro = RateGate(rates.baro_hz)
        self.counts = {"state": 0, "gps": 0, "sensor": 0}

    def reset(self) -> None:
        for g in (self.imu, self.state, self.gps, self.mag, self.baro):
            g.reset()

    def messages(self) -> list[bytes]:
        """Datagrams due now (state, gps, sensor order); empty when nothing is due."""
        t_us = self.plant.time_us
        state_due, gps_due, imu_due = self.state.due(t_us), self.gps.due(t_us), self.imu.due(t_us)
        if not (state_due or gps_due or imu_due):
            return []
        truth = self.plant.truth()
        out = []
        if state_due:
            out.append(self.codec.hil_state_quaternion(vehicle_state_from_truth(truth), truth.specific_force_frd_m_s2))
            self.counts["state"] += 1
        if gps_due:
            out.append(self.codec.hil_gps(self.sensors.gps(truth)))
            self.counts["gps"] += 1
        if imu_due:
            mag = self.sensors.mag(truth) if self.mag.due(t_us) else None
            baro = self.sensors.baro(truth) if self.baro.due(t_us) else None
            out.append(self.codec.hil_sensor(self.sensors.imu(truth), mag, baro))
            self.counts["sensor"] += 1
        return out
