"""The EKF's settings: a frozen, SI-unit configuration built from EKF2-named parameters.

The names are PX4 EKF2's (`EKF2_*`), so that a PX4 user reads them as such; the same names sit in
the autopilot's parameter table (`autopilot/params/table.py`, group CONTROLLER: a change rebuilds
the estimator). Units in the table are the display units given below; `EkfConfig.from_params`
converts them to SI once. Defaults are tuned for the plant's `realistic` sensor preset
(docs/estimation.md, "Parameters and tuning"); where PX4's default differs, the table says so.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

# name -> (EkfConfig field, default in display units, factor display -> SI, description, unit, min, max)
EKF2_PARAMS: dict[str, tuple[str, float, float, str, str, float, float]] = {
    "EKF2_GPS_DELAY": ("gps_delay_s", 120.0, 1e-3, "GPS measurement delay relative to IMU (PX4 default 110)", "ms", 0.0, 300.0),
    "EKF2_BARO_DELAY": ("baro_delay_s", 0.0, 1e-3, "Barometer measurement delay relative to IMU", "ms", 0.0, 300.0),
    "EKF2_MAG_DELAY": ("mag_delay_s", 0.0, 1e-3, "Magnetometer measurement delay relative to IMU", "ms", 0.0, 300.0),
    "EKF2_GYR_NOISE": ("gyro_noise_rad_s", 0.005, 1.0, "Rate gyro noise for covariance prediction (PX4 0.015)", "rad/s", 1e-4, 1.0),
    "EKF2_ACC_NOISE": ("accel_noise_m_s2", 0.1, 1.0, "Accelerometer noise for covariance prediction (PX4 0.35)", "m/s^2", 1e-3, 5.0),
    "EKF2_GYR_B_NOISE": ("gyro_bias_noise_rad_s2", 1e-3, 1.0, "Process noise of the gyro bias (PX4 0.001)", "rad/s^2", 0.0, 0.01),
    "EKF2_ACC_B_NOISE": ("accel_bias_noise_m_s3", 3e-3, 1.0, "Process noise of the accelerometer bias (PX4 0.003)", "m/s^3", 0.0, 0.1),
    "EKF2_GPS_P_NOISE": ("gps_pos_noise_m", 0.5, 1.0, "GPS horizontal position noise floor (used: max(this, eph))", "m", 0.01, 10.0),
    "EKF2_GPS_V_NOISE": ("gps_vel_noise_m_s", 0.1, 1.0, "GPS velocity noise (PX4 0.3)", "m/s", 0.01, 5.0),
    "EKF2_BARO_NOISE": ("baro_noise_m", 0.1, 1.0, "Barometric height noise (PX4 3.5, covers propwash)", "m", 0.01, 15.0),
    "EKF2_MAG_NOISE": ("mag_noise_gauss", 0.05, 1.0,
                       "Magnetometer noise; heading noise = this / horizontal field", "gauss", 1e-4, 1.0),
    "EKF2_GPS_P_GATE": ("gps_pos_gate", 5.0, 1.0, "GPS position innovation gate", "SD", 1.0, 20.0),
    "EKF2_GPS_V_GATE": ("gps_vel_gate", 5.0, 1.0, "GPS velocity innovation gate", "SD", 1.0, 20.0),
    "EKF2_BARO_GATE": ("baro_gate", 5.0, 1.0, "Barometric height innovation gate", "SD", 1.0, 20.0),
    "EKF2_MAG_GATE": ("mag_gate", 3.0, 1.0, "Magnetic heading innovation gate", "SD", 1.0, 20.0),
    "EKF2_MAG_DECL": ("mag_declination_rad", 2.5, math.pi / 180.0,
                      "Magnetic declination (PX4 looks it up by position; here: the default home's)", "deg", -180.0, 180.0),
    "EKF2_REQ_EPH": ("req_eph_m", 3.0, 1.0, "GPS check: largest horizontal accuracy to start using GPS", "m", 0.1, 100.0),
    "EKF2_REQ_EPV": ("req_epv_m", 5.0, 1.0, "GPS check: largest vertical accuracy to start using GPS", "m", 0.1, 100.0),
    "EKF2_REQ_NSATS": ("req_nsats", 6.0, 1.0, "GPS check: fewest satellites to start using GPS", "", 4.0, 50.0),
    "EKF2_REQ_GPS_H": ("req_gps_healthy_s", 10.0, 1.0, "GPS check: time the checks must pass before GPS is used", "s", 0.0, 60.0),
    "EKF2_NOAID_TOUT": ("noaid_timeout_s", 5.0, 1.0,
                        "Horizontal dead-reckoning time after which GPS is reset to on return", "s", 0.5, 60.0),
    "EKF2_NOAID_NOISE": ("noaid_noise_m", 10.0, 1.0, "Position noise of the constant-position fusion without GPS", "m", 0.5, 50.0),
}


class EkfConfigError(ValueError):
    """A parameter value outside its range, or an unknown EKF2 name."""


@dataclass(frozen=True)
class EkfConfig:
    """The filter's settings in SI units (see `EKF2_PARAMS` for each one's meaning).

    Build it with `EkfConfig.from_params({"EKF2_GPS_DELAY": 150.0, ...})` (display units, missing
    names take their defaults) or directly with SI values.
    """

    gps_delay_s: float = 0.120
    baro_delay_s: float = 0.0
    mag_delay_s: float = 0.0
    gyro_noise_rad_s: float = 0.005
    accel_noise_m_s2: float = 0.1
    gyro_bias_noise_rad_s2: float = 1e-3
    accel_bias_noise_m_s3: float = 3e-3
    gps_pos_noise_m: float = 0.5
    gps_vel_noise_m_s: float = 0.1
    baro_noise_m: float = 0.1
    mag_noise_gauss: float = 0.05
    gps_pos_gate: float = 5.0
    gps_vel_gate: float = 5.0
    baro_gate: float = 5.0
    mag_gate: float = 3.0
    mag_declination_rad: float = math.radians(2.5)
    req_eph_m: float = 3.0
    req_epv_m: float = 5.0
    req_nsats: float = 6.0
    req_gps_healthy_s: float = 10.0
    noaid_timeout_s: float = 5.0
    noaid_noise_m: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0) and f.name != "mag_declination_rad":
                raise EkfConfigError(f"EkfConfig.{f.name} must be finite and >= 0, got {v!r}")
        if not math.isfinite(self.mag_declination_rad):
            raise EkfConfigError(f"EkfConfig.mag_declination_rad must be finite, got {self.mag_declination_rad!r}")

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> EkfConfig:
        """Config from EKF2 parameters in display units (names not starting EKF2_ are ignored)."""
        kwargs = {}
        for name, value in params.items():
            if not name.startswith("EKF2_"):
                continue
            if name not in EKF2_PARAMS:
                raise EkfConfigError(f"unknown EKF2 parameter {name!r}")
            attr, _, factor, _, _, lo, hi = EKF2_PARAMS[name]
            v = float(value)
            if not (math.isfinite(v) and lo <= v <= hi):
                raise EkfConfigError(f"{name} = {value!r} outside [{lo:g}, {hi:g}]")
            kwargs[attr] = v * factor
        return cls(**kwargs)


def _check_defaults() -> None:
    """The table's defaults and the dataclass defaults are one set of numbers."""
    default = EkfConfig()
    for name, (attr, value, factor, *_rest) in EKF2_PARAMS.items():
        if not math.isclose(getattr(default, attr), value * factor, rel_tol=1e-12, abs_tol=1e-15):
            raise AssertionError(f"{name}: EKF2_PARAMS default and EkfConfig.{attr} differ")  # pragma: no cover


_check_defaults()
