"""Plant samples as the estimators take them: typed, SI units, NED world, FRD body.

Decoded from HIL_SENSOR (`ImuSample`: accelerometer and gyro every sample, magnetometer and
barometer only in the samples whose `fields_updated` bits say they are new), HIL_GPS
(`GpsSample`) and HIL_STATE_QUATERNION (`TruthSample`, the plant's ground truth): from pymavlink
message objects (`*_from_hil_*`, the readable reference) or from the payload tuples of
`px4.hil_frames` (`*_from_*_values`, the plant link's fast path; equal results, tested).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


class SampleRejection(enum.Enum):
    """Why a sample was not used (the value is the operator's text)."""

    NON_FINITE = "non-finite value in plant data"
    BAD_QUATERNION = "plant quaternion far from unit norm"
    OUT_OF_ORDER = "sample time not after the previous one"
    OUTLIER = "sample rejected by the innovation gate"
    IMPLAUSIBLE = "sample outside the sensor's range"
    NO_FIX = "GPS without a 3D fix"
    STUCK = "GPS solution repeated while reporting motion"


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One HIL_SENSOR.

    accel_frd_m_s2 : specific force [m/s²]; gyro_frd_rad_s : body rates [rad/s];
    mag_frd_gauss : magnetic field [gauss] or None when not new in this sample;
    baro_alt_amsl_m : pressure altitude [m above mean sea level] or None when not new.
    """

    time_us: int
    accel_frd_m_s2: tuple[float, float, float]
    gyro_frd_rad_s: tuple[float, float, float]
    mag_frd_gauss: tuple[float, float, float] | None = None
    baro_alt_amsl_m: float | None = None

    def finite(self) -> bool:
        vals = [*self.accel_frd_m_s2, *self.gyro_frd_rad_s]
        if self.mag_frd_gauss is not None:
            vals.extend(self.mag_frd_gauss)
        if self.baro_alt_amsl_m is not None:
            vals.append(self.baro_alt_amsl_m)
        return math.isfinite(sum(vals))


@dataclass(frozen=True, slots=True)
class GpsSample:
    """One HIL_GPS (the receiver's solution as it arrives; its latency is the estimator's
    `EKF2_GPS_DELAY`, as in PX4).

    fix_type : 0-1 no fix, 2 2D, 3 3D (and above: DGPS/RTK); vel_ned_m_s None when unknown;
    eph_m, epv_m : horizontal / vertical position accuracy [m] (inf when unknown).
    """

    time_us: int
    fix_type: int
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    vel_ned_m_s: tuple[float, float, float] | None
    eph_m: float
    epv_m: float
    satellites: int = 0

    def finite(self) -> bool:
        vals = [self.lat_deg, self.lon_deg, self.alt_amsl_m]
        if self.vel_ned_m_s is not None:
            vals.extend(self.vel_ned_m_s)
        return math.isfinite(sum(vals))


@dataclass(frozen=True, slots=True)
class TruthSample:
    """One HIL_STATE_QUATERNION: the plant's true state (position as lat/lon/alt)."""

    time_us: int
    q_ned_frd: tuple[float, float, float, float]
    omega_frd_rad_s: tuple[float, float, float]
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    vel_ned_m_s: tuple[float, float, float]


# HIL_SENSOR `fields_updated` bits (HIL_SENSOR_UPDATED_FLAGS): x/y/z mag, pressure altitude
HIL_SENSOR_ACCEL = 0x7
HIL_SENSOR_GYRO = 0x38
HIL_SENSOR_MAG = 0x1C0
HIL_SENSOR_BARO_ALT = 0x800


def imu_sample_from_hil_sensor(msg, time_us: int | None = None) -> ImuSample:
    """A decoded MAVLink HIL_SENSOR as an `ImuSample` (mag / baro altitude only when flagged new),
    stamped `time_us` (the vehicle time the shell gives it; default the message's own)."""
    fields = int(msg.fields_updated)
    mag = (float(msg.xmag), float(msg.ymag), float(msg.zmag)) if fields & HIL_SENSOR_MAG == HIL_SENSOR_MAG else None
    baro = float(msg.pressure_alt) if fields & HIL_SENSOR_BARO_ALT else None
    return ImuSample(int(msg.time_usec) if time_us is None else time_us,
                     (float(msg.xacc), float(msg.yacc), float(msg.zacc)),
                     (float(msg.xgyro), float(msg.ygyro), float(msg.zgyro)), mag, baro)


def gps_sample_from_hil_gps(msg, time_us: int | None = None) -> GpsSample:
    """A decoded MAVLink HIL_GPS as a `GpsSample` (degE7, mm, cm/s, cm; 65535 = unknown), stamped
    `time_us` (default the message's own)."""
    eph = math.inf if msg.eph == 65535 else msg.eph * 0.01
    epv = math.inf if msg.epv == 65535 else msg.epv * 0.01
    return GpsSample(int(msg.time_usec) if time_us is None else time_us, int(msg.fix_type), msg.lat * 1e-7,
                     msg.lon * 1e-7, msg.alt * 1e-3, (msg.vn * 0.01, msg.ve * 0.01, msg.vd * 0.01), eph, epv,
                     int(msg.satellites_visible))


def truth_sample_from_hil_state(msg, time_us: int | None = None) -> TruthSample:
    """A decoded MAVLink HIL_STATE_QUATERNION as a `TruthSample` (degE7, mm, cm/s)."""
    return TruthSample(int(msg.time_usec) if time_us is None else time_us,
                       tuple(float(v) for v in msg.attitude_quaternion),
                       (float(msg.rollspeed), float(msg.pitchspeed), float(msg.yawspeed)),
                       msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3,
                       (float(msg.vx) * 0.01, float(msg.vy) * 0.01, float(msg.vz) * 0.01))


def imu_sample_from_hil_sensor_values(v: tuple, time_us: int) -> ImuSample:
    """`imu_sample_from_hil_sensor` on a HIL_SENSOR payload tuple (wire order: time_usec, xacc,
    yacc, zacc, xgyro, ygyro, zgyro, xmag, ymag, zmag, abs_pressure, diff_pressure, pressure_alt,
    temperature, fields_updated, id)."""
    fields = v[14]
    mag = (v[7], v[8], v[9]) if fields & HIL_SENSOR_MAG == HIL_SENSOR_MAG else None
    return ImuSample(time_us, (v[1], v[2], v[3]), (v[4], v[5], v[6]), mag, v[12] if fields & HIL_SENSOR_BARO_ALT else None)


def gps_sample_from_hil_gps_values(v: tuple, time_us: int) -> GpsSample:
    """`gps_sample_from_hil_gps` on a HIL_GPS payload tuple (wire order: time_usec, lat, lon, alt,
    eph, epv, vel, vn, ve, vd, cog, fix_type, satellites_visible, id, yaw)."""
    eph = math.inf if v[4] == 65535 else v[4] * 0.01
    epv = math.inf if v[5] == 65535 else v[5] * 0.01
    return GpsSample(time_us, v[11], v[1] * 1e-7, v[2] * 1e-7, v[3] * 1e-3, (v[7] * 0.01, v[8] * 0.01, v[9] * 0.01),
                     eph, epv, v[12])


def truth_sample_from_hil_state_values(v: tuple, time_us: int) -> TruthSample:
    """`truth_sample_from_hil_state` on a HIL_STATE_QUATERNION payload tuple (wire order:
    time_usec, q[4], rollspeed, pitchspeed, yawspeed, lat, lon, alt, vx, vy, vz, ind_airspeed,
    true_airspeed, xacc, yacc, zacc)."""
    return TruthSample(time_us, (v[1], v[2], v[3], v[4]), (v[5], v[6], v[7]), v[8] * 1e-7, v[9] * 1e-7, v[10] * 1e-3,
                       (float(v[11]) * 0.01, float(v[12]) * 0.01, float(v[13]) * 0.01))


def normalised_quaternion(q) -> tuple[np.ndarray | None, SampleRejection | None, bool]:
    """(q / |q|, rejection, was_normalised): non-finite or |q| outside [0.5, 1.5] is rejected;
    a norm more than 1e-3 away from 1 is normalised and reported."""
    vals = [float(v) for v in q]
    if len(vals) != 4 or not math.isfinite(sum(vals)):
        return None, SampleRejection.NON_FINITE, False
    n = math.sqrt(sum(v * v for v in vals))
    if not 0.5 <= n <= 1.5:
        return None, SampleRejection.BAD_QUATERNION, False
    return np.array([v / n for v in vals]), None, abs(n - 1.0) > 1e-3
