"""Sensor models: IMU, barometer, magnetometer and GPS, read from the plant truth.

Each sensor adds a constant bias (drawn once from the seeded generator) and white noise to the
ideal reading. Defaults are noiseless (bit-reproducible); `REALISTIC` is roughly a small
MEMS IMU, a consumer barometer and a u-blox-class GPS. All draws come from one
`numpy.random.Generator(PCG64(seed))`, in call order, so a run is reproducible from its seed.

Ideal readings (FRD body, NED world, R = dcm_frd_to_ned(q)):

    accelerometer  f = R^T (a_ned - g e3)                       [m/s^2]
    gyroscope      omega_frd                                    [rad/s]
    magnetometer   m = R^T m_ned                                [gauss]
    barometer      p = 101325 (1 - 0.0065 h / 288.15)^5.2559    [Pa] (ISA troposphere, h MSL)
                   T = 15 - 0.0065 h                            [degC]
    GPS            lat/lon/alt of the NED position about `home` (PX4 map projection)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quadrotor import frames
from sitl.truth import PlantTruth


@dataclass(frozen=True)
class Home:
    """Geodetic origin of the NED frame (PX4's default SITL home, Zurich)."""

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    alt_msl_m: float = 488.0


@dataclass(frozen=True)
class ImuNoise:
    accel_std_m_s2: float = 0.0
    accel_bias_std_m_s2: float = 0.0
    gyro_std_rad_s: float = 0.0
    gyro_bias_std_rad_s: float = 0.0


@dataclass(frozen=True)
class BaroNoise:
    alt_std_m: float = 0.0
    alt_bias_std_m: float = 0.0


@dataclass(frozen=True)
class MagNoise:
    std_gauss: float = 0.0
    bias_std_gauss: float = 0.0


@dataclass(frozen=True)
class GpsNoise:
    pos_h_std_m: float = 0.0
    pos_v_std_m: float = 0.0
    vel_std_m_s: float = 0.0


def _mag_field_ned(strength_gauss: float, inclination_deg: float, declination_deg: float) -> tuple[float, float, float]:
    h = strength_gauss * math.cos(math.radians(inclination_deg))
    return (
        h * math.cos(math.radians(declination_deg)),
        h * math.sin(math.radians(declination_deg)),
        strength_gauss * math.sin(math.radians(inclination_deg)),
    )


@dataclass(frozen=True)
class SensorConfig:
    """Noise settings of every sensor, the home position and the Earth's magnetic field."""

    imu: ImuNoise = ImuNoise()
    baro: BaroNoise = BaroNoise()
    mag: MagNoise = MagNoise()
    gps: GpsNoise = GpsNoise()
    home: Home = Home()
    mag_field_ned_gauss: tuple[float, float, float] = field(default_factory=lambda: _mag_field_ned(0.49, 63.0, 2.5))


NOISELESS = SensorConfig()
REALISTIC = SensorConfig(
    imu=ImuNoise(accel_std_m_s2=0.05, accel_bias_std_m_s2=0.05, gyro_std_rad_s=0.005, gyro_bias_std_rad_s=0.002),
    baro=BaroNoise(alt_std_m=0.1, alt_bias_std_m=0.5),
    mag=MagNoise(std_gauss=0.003, bias_std_gauss=0.005),
    gps=GpsNoise(pos_h_std_m=0.5, pos_v_std_m=1.0, vel_std_m_s=0.1),
)
NOISE_PRESETS = {"none": NOISELESS, "realistic": REALISTIC}


@dataclass(frozen=True, slots=True)
class ImuSample:
    time_us: int
    accel_frd_m_s2: tuple[float, float, float]
    gyro_frd_rad_s: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class BaroSample:
    time_us: int
    abs_pressure_hpa: float
    pressure_alt_m: float
    temperature_degc: float


@dataclass(frozen=True, slots=True)
class MagSample:
    time_us: int
    field_frd_gauss: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class GpsSample:
    time_us: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_m_s: tuple[float, float, float]
    eph_m: float
    epv_m: float
    fix_type: int = 3
    satellites_visible: int = 10


def isa_pressure_pa(alt_msl_m: float) -> float:
    """ISA troposphere pressure at `alt_msl_m`."""
    return 101325.0 * (1.0 - 0.0065 * alt_msl_m / 288.15) ** 5.2559


def isa_temperature_degc(alt_msl_m: float) -> float:
    return 15.0 - 0.0065 * alt_msl_m


def _rotate_to_body(q, v) -> tuple[float, float, float]:
    """R^T v for R = dcm_frd_to_ned(q)."""
    qw, qx, qy, qz = q.tolist() if isinstance(q, np.ndarray) else (float(c) for c in q)
    a, b, c = v
    return (
        (1 - 2 * (qy * qy + qz * qz)) * a + 2 * (qx * qy + qw * qz) * b + 2 * (qx * qz - qw * qy) * c,
        2 * (qx * qy - qw * qz) * a + (1 - 2 * (qx * qx + qz * qz)) * b + 2 * (qy * qz + qw * qx) * c,
        2 * (qx * qz + qw * qy) * a + 2 * (qy * qz - qw * qx) * b + (1 - 2 * (qx * qx + qy * qy)) * c,
    )


class SensorSuite:
    """All sensors of one vehicle with their seeded biases and noise.

    Parameters
    ----------
    config : noise settings, home, magnetic field
    seed : seed of the generator for biases and noise
    """

    def __init__(self, config: SensorConfig = NOISELESS, seed: int = 0) -> None:
        self.config = config
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        """Restart the generator from the seed (new biases drawn as at construction)."""
        c = self.config
        self._rng = np.random.default_rng(self.seed)
        self._accel_bias = self._draw(c.imu.accel_bias_std_m_s2, 3)
        self._gyro_bias = self._draw(c.imu.gyro_bias_std_rad_s, 3)
        self._baro_bias = self._draw(c.baro.alt_bias_std_m, 1)[0]
        self._mag_bias = self._draw(c.mag.bias_std_gauss, 3)

    def _draw(self, std: float, n: int) -> tuple[float, ...]:
        if std <= 0.0:
            return (0.0,) * n
        return tuple(float(v) for v in self._rng.normal(0.0, std, n))

    @staticmethod
    def _add(a, b, c=(0.0, 0.0, 0.0)) -> tuple[float, float, float]:
        a0, a1, a2 = a.tolist() if isinstance(a, np.ndarray) else a
        return (a0 + b[0] + c[0], a1 + b[1] + c[1], a2 + b[2] + c[2])

    def imu(self, truth: PlantTruth) -> ImuSample:
        n = self.config.imu
        accel = self._add(truth.specific_force_frd_m_s2, self._accel_bias, self._draw(n.accel_std_m_s2, 3))
        gyro = self._add(truth.omega_frd_rad_s, self._gyro_bias, self._draw(n.gyro_std_rad_s, 3))
        return ImuSample(truth.time_us, accel, gyro)

    def mag(self, truth: PlantTruth) -> MagSample:
        ideal = _rotate_to_body(truth.q_ned_frd, self.config.mag_field_ned_gauss)
        return MagSample(truth.time_us, self._add(ideal, self._mag_bias, self._draw(self.config.mag.std_gauss, 3)))

    def baro(self, truth: PlantTruth) -> BaroSample:
        alt = self.config.home.alt_msl_m - float(truth.pos_ned_m[2]) + self._baro_bias
        alt += self._draw(self.config.baro.alt_std_m, 1)[0]
        return BaroSample(truth.time_us, isa_pressure_pa(alt) / 100.0, alt, isa_temperature_degc(alt))

    def gps(self, truth: PlantTruth) -> GpsSample:
        n, home = self.config.gps, self.config.home
        dh = self._draw(n.pos_h_std_m, 2)
        dv = self._draw(n.pos_v_std_m, 1)[0]
        pn, pe, pd = truth.pos_ned_m.tolist()
        lat, lon, alt = frames.geodetic_from_ned(
            pn + dh[0], pe + dh[1], pd - dv, home.lat_deg, home.lon_deg, home.alt_msl_m
        )
        vel = self._add(truth.vel_ned_m_s, self._draw(n.vel_std_m_s, 3))
        return GpsSample(truth.time_us, lat, lon, alt, vel, max(n.pos_h_std_m, 0.01), max(n.pos_v_std_m, 0.01))
