"""Failures the plant carries out (MAV_CMD_INJECT_FAILURE, relayed by the autopilot; docs/safety.md).

What each failure does to what the plant sends or flies:

| unit | off | stuck | garbage | wrong |
| --- | --- | --- | --- | --- |
| gyro, accel | no values (HIL_SENSOR without the group's bits, zeros) | the last good reading, repeated | uniform noise over the sensor's range | a constant bias (`GYRO_WRONG_BIAS_RAD_S`, `ACCEL_WRONG_BIAS_M_S2`) |
| mag | no readings | the last good reading | a random vector (norm 0..1 G) | the field turned 90° about body z |
| baro | no readings | the last good reading | a random height within ±`BARO_GARBAGE_M` | `BARO_WRONG_OFFSET_M` too high |
| GPS | no HIL_GPS | the last solution, restamped | random position within ±0.01° and velocity | position `GPS_WRONG_OFFSET_M` north |
| motor | no thrust | | | the thrust fraction k kept: speed × √k (thrust ∝ speed²) |
| battery | no BATTERY_STATUS | | | |

A failure of type OK repairs the unit. Pure: samples in, samples out; garbage comes from its own
seeded generator so a run is reproducible.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from px4.failure import FailureRequest, FailureType, FailureUnit, MOTOR_COUNT
from sitl.sensors import BaroSample, GpsSample, ImuSample, MagSample, baro_m_per_hpa

GYRO_WRONG_BIAS_RAD_S = (0.05, 0.0, 0.0)
ACCEL_WRONG_BIAS_M_S2 = (0.3, 0.0, 0.0)
BARO_WRONG_OFFSET_M = 2.0
BARO_GARBAGE_M = 200.0
GPS_WRONG_OFFSET_M = 50.0
GPS_GARBAGE_DEG = 0.01
EARTH_RADIUS_M = 6_371_000.0
_FULL_THRUST = [1.0] * MOTOR_COUNT
_FULL_THRUST_ARRAY = np.ones(MOTOR_COUNT)


class FailureInjector:
    """The plant's active failures, applied to its samples and its rotor command.

    Parameters
    ----------
    gyro_range_rad_s, accel_range_m_s2 : the IMU's ranges (garbage spans them)
    seed : generator of the garbage
    """

    def __init__(self, gyro_range_rad_s: float, accel_range_m_s2: float, seed: int = 0) -> None:
        self._gyro_range, self._accel_range = gyro_range_rad_s, accel_range_m_s2
        self._seed = seed
        self.reset()

    def reset(self) -> None:
        """No failure (a new session)."""
        self._active: dict[FailureUnit, FailureType] = {}
        self._thrust_fraction = [1.0] * MOTOR_COUNT
        self._rng = np.random.default_rng(self._seed)
        self._last_accel = (0.0, 0.0, 0.0)
        self._last_gyro = (0.0, 0.0, 0.0)
        self._last_mag: MagSample | None = None
        self._last_baro: BaroSample | None = None
        self._last_gps: GpsSample | None = None

    # ---- commands ------------------------------------------------------------------------------
    def apply(self, request: FailureRequest) -> None:
        """Start (or, with type OK, end) the failure `request` names."""
        unit, kind = request.unit, request.kind
        if unit is FailureUnit.SYSTEM_MOTOR:
            fraction = {FailureType.OK: 1.0, FailureType.OFF: 0.0}.get(kind, request.thrust_fraction)
            for i in (range(MOTOR_COUNT) if request.instance == 0 else (request.instance - 1,)):
                self._thrust_fraction[i] = fraction
            return
        if kind is FailureType.OK:
            self._active.pop(unit, None)
        else:
            self._active[unit] = kind

    def active(self, unit: FailureUnit) -> FailureType:
        return self._active.get(unit, FailureType.OK)

    @property
    def thrust_fraction(self) -> tuple[float, ...]:
        return tuple(self._thrust_fraction)

    @property
    def thrust_array(self) -> np.ndarray:
        """`thrust_fraction` as a float64 array (the compiled lockstep period's input)."""
        if self._thrust_fraction == _FULL_THRUST:
            return _FULL_THRUST_ARRAY
        return np.array(self._thrust_fraction, dtype=np.float64)

    @property
    def any_active(self) -> bool:
        return bool(self._active) or any(k != 1.0 for k in self._thrust_fraction)

    # ---- what the plant flies -----------------------------------------------------------------
    def rotor_command(self, omega_cmd_rad_s) -> tuple[float, ...]:
        """The speeds the motors reach: a motor keeping a thrust fraction k turns at √k of its command."""
        if self._thrust_fraction == _FULL_THRUST:  # every k = 1: the command itself
            return tuple(omega_cmd_rad_s)[:MOTOR_COUNT]
        return tuple(c if k == 1.0 else c * math.sqrt(k) for c, k in zip(omega_cmd_rad_s, self._thrust_fraction))

    # ---- what the plant sends -----------------------------------------------------------------
    @property
    def sensors_nominal(self) -> bool:
        """No sensor or battery failure active (motor failures act on the command only): `imu`,
        `mag`, `baro` and `gps` then pass their samples through and only remember them, which
        `remember` does without the samples' round trip (the sampler's fast path)."""
        return not self._active

    def remember(self, accel, gyro, mag: MagSample | None, baro: BaroSample | None, gps: GpsSample | None) -> None:
        """While `sensors_nominal`: what `imu((accel, gyro))`, `mag`, `baro` and `gps` keep of their
        samples (accel/gyro None: no IMU sample)."""
        if accel is not None:
            self._last_accel, self._last_gyro = accel, gyro
        if mag is not None:
            self._last_mag = mag
        if baro is not None:
            self._last_baro = baro
        if gps is not None:
            self._last_gps = gps

    def imu(self, sample: ImuSample) -> tuple[ImuSample, bool, bool]:
        """(sample as sent, accel present, gyro present)."""
        accel_kind, gyro_kind = self.active(FailureUnit.SENSOR_ACCEL), self.active(FailureUnit.SENSOR_GYRO)
        if accel_kind is FailureType.OK:
            self._last_accel = sample.accel_frd_m_s2
        if gyro_kind is FailureType.OK:
            self._last_gyro = sample.gyro_frd_rad_s
        if accel_kind is FailureType.OK and gyro_kind is FailureType.OK:
            return sample, True, True
        accel = self._vector(accel_kind, sample.accel_frd_m_s2, self._last_accel, self._accel_range,
                             ACCEL_WRONG_BIAS_M_S2)
        gyro = self._vector(gyro_kind, sample.gyro_frd_rad_s, self._last_gyro, self._gyro_range,
                            GYRO_WRONG_BIAS_RAD_S)
        return ImuSample(sample.time_us, accel, gyro), accel_kind is not FailureType.OFF, \
            gyro_kind is not FailureType.OFF

    def _vector(self, kind: FailureType, value, last, limit: float, bias) -> tuple[float, float, float]:
        if kind is FailureType.OK:
            return value
        if kind is FailureType.OFF:
            return (0.0, 0.0, 0.0)
        if kind is FailureType.STUCK:
            return last
        if kind is FailureType.GARBAGE:
            return tuple(float(v) for v in self._rng.uniform(-limit, limit, 3))
        return tuple(v + b for v, b in zip(value, bias))

    def mag(self, sample: MagSample | None) -> MagSample | None:
        kind = self.active(FailureUnit.SENSOR_MAG)
        if sample is None:
            return None
        if kind is FailureType.OK:
            self._last_mag = sample
            return sample
        if kind is FailureType.OFF:
            return None
        if kind is FailureType.STUCK:
            return replace(self._last_mag or sample, time_us=sample.time_us)
        if kind is FailureType.GARBAGE:
            v = self._rng.normal(size=3)
            v *= self._rng.uniform(0.0, 1.0) / max(float(np.linalg.norm(v)), 1e-9)
            return MagSample(sample.time_us, tuple(float(x) for x in v))
        mx, my, mz = sample.field_frd_gauss  # WRONG: turned 90 deg about body z
        return MagSample(sample.time_us, (-my, mx, mz))

    def baro(self, sample: BaroSample | None) -> BaroSample | None:
        kind = self.active(FailureUnit.SENSOR_BARO)
        if sample is None:
            return None
        if kind is FailureType.OK:
            self._last_baro = sample
            return sample
        if kind is FailureType.OFF:
            return None
        if kind is FailureType.STUCK:
            return replace(self._last_baro or sample, time_us=sample.time_us)
        dh = float(self._rng.uniform(-BARO_GARBAGE_M, BARO_GARBAGE_M)) if kind is FailureType.GARBAGE \
            else BARO_WRONG_OFFSET_M
        # a height error dh is a pressure error of -dh / (dh/dp) at this height
        dp_hpa = -dh / baro_m_per_hpa(sample.pressure_alt_m)
        return BaroSample(sample.time_us, sample.abs_pressure_hpa + dp_hpa, sample.pressure_alt_m + dh,
                          sample.temperature_degc)

    def gps(self, sample: GpsSample | None) -> GpsSample | None:
        kind = self.active(FailureUnit.SENSOR_GPS)
        if sample is None:
            return None
        if kind is FailureType.OK:
            self._last_gps = sample
            return sample
        if kind is FailureType.OFF:
            return None
        if kind is FailureType.STUCK:
            return replace(self._last_gps or sample, time_us=sample.time_us)
        if kind is FailureType.GARBAGE:
            r = self._rng.uniform(-1.0, 1.0, 6)
            return replace(sample, lat_deg=sample.lat_deg + GPS_GARBAGE_DEG * float(r[0]),
                           lon_deg=sample.lon_deg + GPS_GARBAGE_DEG * float(r[1]),
                           alt_msl_m=sample.alt_msl_m + 100.0 * float(r[2]),
                           vel_ned_m_s=tuple(20.0 * float(v) for v in r[3:]))
        return replace(sample, lat_deg=sample.lat_deg + math.degrees(GPS_WRONG_OFFSET_M / EARTH_RADIUS_M))

    @property
    def battery_off(self) -> bool:
        return self.active(FailureUnit.SYSTEM_BATTERY) is FailureType.OFF
