"""Sensor models: IMU, barometer, magnetometer and GPS, read from the plant truth.

Each sensor adds a bias and white noise to the ideal reading. The bias starts at a value drawn
once from the seeded generator (the residual after calibration) and, where the config gives a
random-walk density, wanders: b(t + dt) = b(t) + sigma_rw sqrt(dt) n, n ~ N(0, 1) (gyro, accel,
baro drift). The GPS position error is white noise plus a first-order Gauss-Markov part (the slow
wander of a GNSS solution). Defaults are noiseless (bit-reproducible); `REALISTIC` is built from
data-sheet figures of common flight-controller parts by `realistic_config` (docs/estimation.md,
"Sensor noise model", gives the sources and the arithmetic). All draws come from one
`numpy.random.Generator(PCG64(seed))`, in call order, so a run is reproducible from its seed.

Ideal readings (FRD body, NED world, R = dcm_frd_to_ned(q)):

    accelerometer  f = R^T (a_ned - g e3 + dv_contact / dt)     [m/s^2]
                   (dv_contact: the velocity change of ground impacts since the previous sample,
                   dt apart: a touchdown's shock, which the free acceleration a_ned lacks)
    gyroscope      omega_frd                                    [rad/s]
    magnetometer   m = R^T m_ned                                [gauss]
    barometer      p = 101325 (1 - 0.0065 h / 288.15)^5.2559    [Pa] (ISA troposphere, h MSL)
                   T = 15 - 0.0065 h                            [degC]
    GPS            lat/lon/alt of the NED position about `home` (PX4 map projection)

The GPS solution's delivery delay (`GpsNoise.latency_s`) is applied by `sitl.sampler.Sampler`.
(One module past 300 lines: the four sensor models and the data-sheet preset they share.)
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
    """Per-sample white noise std, initial bias std and bias random-walk density of the IMU."""

    accel_std_m_s2: float = 0.0
    accel_bias_std_m_s2: float = 0.0
    gyro_std_rad_s: float = 0.0
    gyro_bias_std_rad_s: float = 0.0
    accel_bias_rw_m_s2_rt_s: float = 0.0  # [m/s^2 / sqrt(s)]
    gyro_bias_rw_rad_s_rt_s: float = 0.0  # [rad/s / sqrt(s)]
    # measurement ranges: a real IMU saturates (BMI088 as PX4 configures it: +-24 g, +-2000 deg/s)
    accel_range_m_s2: float = 24.0 * 9.80665
    gyro_range_rad_s: float = math.radians(2000.0)


@dataclass(frozen=True)
class BaroNoise:
    alt_std_m: float = 0.0
    alt_bias_std_m: float = 0.0
    drift_rw_m_rt_s: float = 0.0  # altitude drift random walk [m / sqrt(s)]


@dataclass(frozen=True)
class MagNoise:
    std_gauss: float = 0.0
    bias_std_gauss: float = 0.0


@dataclass(frozen=True)
class GpsNoise:
    """White noise per solution, a Gauss-Markov wander (stationary std, correlation time), the
    delivery latency and the reported satellite count. The latency is a receiver's in every
    preset, the noiseless one included (it is timing, not noise; the autopilot's EKF2_GPS_DELAY
    default expects it)."""

    pos_h_std_m: float = 0.0
    pos_v_std_m: float = 0.0
    vel_std_m_s: float = 0.0
    wander_h_std_m: float = 0.0
    wander_v_std_m: float = 0.0
    wander_tau_s: float = 100.0
    latency_s: float = 0.12  # UBLOX_LATENCY_S
    satellites: int = 10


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


# --- data-sheet figures (docs/estimation.md, "Sensor noise model") -----------------------------
G0 = 9.80665
BMI088_GYRO_ND_DPS_RT_HZ = 0.014  # gyro rate noise density [deg/s/sqrt(Hz)] (Bosch BMI088 DS)
BMI088_ACCEL_ND_UG_RT_HZ = 175.0  # accel noise density [ug/sqrt(Hz)] (BMI088 DS, +-3 g range)
BMI088_GYRO_BIAS_INSTAB_DPH = 2.0  # gyro bias stability [deg/h] (BMI088 DS)
ACCEL_BIAS_INSTAB_UG = 40.0  # accel in-run bias stability [ug] (assumed, consumer MEMS class)
GYRO_RESIDUAL_BIAS_DPS = 0.1  # gyro offset left after PX4's start-up calibration [deg/s] (assumed)
ACCEL_RESIDUAL_BIAS_MG = 5.0  # accel offset left after a 6-side calibration [mg] (assumed)
BIAS_WALK_HORIZON_S = 100.0  # the bias wanders by about its instability over this time
MS5611_RMS_HPA = 0.012  # pressure resolution RMS at OSR 4096 [mbar] (TE MS5611-01BA03 DS)
BARO_DRIFT_M_PER_100S = 0.1  # slow baro drift (thermal, airflow) [m per 100 s] (assumed)
BARO_OFFSET_M = 1.0  # absolute offset of the baro altitude [m] (MS5611 abs. accuracy is +-1.5 mbar)
IST8310_RMS_UT = 0.3  # magnetometer output noise [uT] (iSentek IST8310 DS)
MAG_RESIDUAL_HARD_IRON_GAUSS = 0.002  # hard-iron offset left after calibration [gauss] (assumed)
UBLOX_M8_VEL_ACC_M_S = 0.05  # velocity accuracy [m/s] (u-blox NEO-M8 DS, 50 % at 30 m/s)
UBLOX_M8_CEP_M = 2.5  # horizontal position accuracy, CEP [m] (u-blox NEO-M8 DS, autonomous)
UBLOX_M8_RATE_HZ = 10.0  # navigation update rate, single GNSS (NEO-M8N DS: up to 10 Hz)
UBLOX_LATENCY_S = 0.12  # solution-to-output latency [s] (u-blox M8 at 10 Hz: 100-150 ms; PX4's EKF2_GPS_DELAY default 110 ms)
GPS_JITTER_M = 0.1  # white solution-to-solution position noise [m] (assumed)


def baro_m_per_hpa(alt_msl_m: float) -> float:
    """dh/dp of the ISA troposphere at `alt_msl_m` [m/hPa]: R T / (g p) with p in hPa."""
    t_k = 288.15 - 0.0065 * alt_msl_m
    return 287.05287 * t_k / (G0 * isa_pressure_pa(alt_msl_m)) * 100.0


def realistic_config(imu_hz: float = 250.0, home: "Home | None" = None) -> "SensorConfig":
    """The `realistic` preset for an IMU sampled at `imu_hz` (white-noise std per sample from the
    noise density ND over the sample's bandwidth, sigma = ND sqrt(imu_hz / 2))."""
    home = home or Home()
    bw = math.sqrt(imu_hz / 2.0)
    walk = 1.0 / math.sqrt(BIAS_WALK_HORIZON_S)
    cep_to_sigma = 1.0 / 1.1774  # CEP = 1.1774 sigma for a circular Gaussian
    return SensorConfig(
        imu=ImuNoise(accel_std_m_s2=BMI088_ACCEL_ND_UG_RT_HZ * 1e-6 * G0 * bw,
                     accel_bias_std_m_s2=ACCEL_RESIDUAL_BIAS_MG * 1e-3 * G0,
                     gyro_std_rad_s=math.radians(BMI088_GYRO_ND_DPS_RT_HZ) * bw,
                     gyro_bias_std_rad_s=math.radians(GYRO_RESIDUAL_BIAS_DPS),
                     accel_bias_rw_m_s2_rt_s=ACCEL_BIAS_INSTAB_UG * 1e-6 * G0 * walk,
                     gyro_bias_rw_rad_s_rt_s=math.radians(BMI088_GYRO_BIAS_INSTAB_DPH / 3600.0) * walk),
        baro=BaroNoise(alt_std_m=MS5611_RMS_HPA * baro_m_per_hpa(home.alt_msl_m), alt_bias_std_m=BARO_OFFSET_M,
                       drift_rw_m_rt_s=BARO_DRIFT_M_PER_100S * walk),
        mag=MagNoise(std_gauss=IST8310_RMS_UT * 0.01, bias_std_gauss=MAG_RESIDUAL_HARD_IRON_GAUSS),
        gps=GpsNoise(pos_h_std_m=GPS_JITTER_M, pos_v_std_m=2 * GPS_JITTER_M, vel_std_m_s=UBLOX_M8_VEL_ACC_M_S,
                     wander_h_std_m=UBLOX_M8_CEP_M * cep_to_sigma, wander_v_std_m=2 * UBLOX_M8_CEP_M * cep_to_sigma,
                     wander_tau_s=100.0, latency_s=UBLOX_LATENCY_S, satellites=14),
        home=home,
    )


REALISTIC = realistic_config()


NOISE_PRESETS = {"none": NOISELESS, "realistic": REALISTIC}


def _saturate(v: tuple[float, float, float], limit: float) -> tuple[float, float, float]:
    """Each axis clipped to [-limit, limit] (a MEMS sensor's output saturates at its range)."""
    a, b, c = v
    return (max(-limit, min(limit, a)), max(-limit, min(limit, b)), max(-limit, min(limit, c)))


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

    @property
    def noiseless(self) -> bool:
        """IMU, magnetometer and barometer draw nothing (no noise, bias or walk): their readings
        are pure functions of the truth (the plant's compiled sensor lane, `sitl.fast_lockstep`)."""
        c = self.config
        return not any((c.imu.accel_std_m_s2, c.imu.accel_bias_std_m_s2, c.imu.gyro_std_rad_s,
                        c.imu.gyro_bias_std_rad_s, c.imu.accel_bias_rw_m_s2_rt_s, c.imu.gyro_bias_rw_rad_s_rt_s,
                        c.baro.alt_std_m, c.baro.alt_bias_std_m, c.baro.drift_rw_m_rt_s, c.mag.std_gauss,
                        c.mag.bias_std_gauss))

    def reset(self) -> None:
        """Restart the generator from the seed (new biases drawn as at construction)."""
        c = self.config
        self._rng = np.random.default_rng(self.seed)
        self._accel_bias = self._draw(c.imu.accel_bias_std_m_s2, 3)
        self._gyro_bias = self._draw(c.imu.gyro_bias_std_rad_s, 3)
        self._baro_bias = self._draw(c.baro.alt_bias_std_m, 1)[0]
        self._mag_bias = self._draw(c.mag.bias_std_gauss, 3)
        self._gps_wander = (0.0, 0.0, 0.0)
        self._imu_t_us: int | None = None
        if c.gps.wander_h_std_m > 0.0 or c.gps.wander_v_std_m > 0.0:  # start in the stationary distribution
            self._gps_wander = self._draw(c.gps.wander_h_std_m, 2) + self._draw(c.gps.wander_v_std_m, 1)
        self._last_us: dict[str, int] = {}

    def _draw(self, std: float, n: int) -> tuple[float, ...]:
        if std <= 0.0:
            return (0.0,) * n
        return tuple(float(v) for v in self._rng.normal(0.0, std, n))

    def _elapsed_s(self, sensor: str, time_us: int) -> float:
        """Time since this sensor's previous reading (0 for the first)."""
        last = self._last_us.get(sensor)
        self._last_us[sensor] = time_us
        return 0.0 if last is None else max(0.0, (time_us - last) * 1e-6)

    def _walk(self, bias: tuple[float, ...], density: float, dt_s: float) -> tuple[float, ...]:
        """b + density sqrt(dt) n (no draw when the density or dt is 0: the `none` preset draws nothing)."""
        if density <= 0.0 or dt_s <= 0.0:
            return bias
        step = self._draw(density * math.sqrt(dt_s), len(bias))
        return tuple(b + d for b, d in zip(bias, step))

    @staticmethod
    def _add(a, b, c=(0.0, 0.0, 0.0)) -> tuple[float, float, float]:
        a0, a1, a2 = a.tolist() if isinstance(a, np.ndarray) else a
        return (a0 + b[0] + c[0], a1 + b[1] + c[1], a2 + b[2] + c[2])

    def imu(self, truth: PlantTruth, impact_dv_down_m_s: float = 0.0) -> ImuSample:
        """The IMU's reading of `truth`; `impact_dv_down_m_s` is the downward speed ground contact
        removed since the previous reading (`Plant.take_impact_dv_down`), felt as a shock."""
        n = self.config.imu
        last_us, self._imu_t_us = self._imu_t_us, truth.time_us
        sf = truth.specific_force_frd_m_s2
        if impact_dv_down_m_s > 0.0 and last_us is not None and truth.time_us > last_us:
            up = -impact_dv_down_m_s / ((truth.time_us - last_us) * 1e-6)  # NED acceleration of the impact
            sf = np.asarray(sf) + np.asarray(_rotate_to_body(truth.q_ned_frd, (0.0, 0.0, up)))
        if n.accel_bias_rw_m_s2_rt_s > 0.0 or n.gyro_bias_rw_rad_s_rt_s > 0.0:
            dt = self._elapsed_s("imu", truth.time_us)
            self._accel_bias = self._walk(self._accel_bias, n.accel_bias_rw_m_s2_rt_s, dt)
            self._gyro_bias = self._walk(self._gyro_bias, n.gyro_bias_rw_rad_s_rt_s, dt)
        accel = self._add(sf, self._accel_bias, self._draw(n.accel_std_m_s2, 3))
        gyro = self._add(truth.omega_frd_rad_s, self._gyro_bias, self._draw(n.gyro_std_rad_s, 3))
        return ImuSample(truth.time_us, _saturate(accel, n.accel_range_m_s2), _saturate(gyro, n.gyro_range_rad_s))

    def imu_values(self, time_us: int, sf, omega, q, impact_dv_down_m_s: float = 0.0):
        """`imu` on plain floats (the sampler's fast path): the specific force, body rates and
        attitude as sequences of floats in, `(accel, gyro)` tuples out; the same arithmetic, draws
        and state changes as `imu`, so the same numbers to the last bit (tests/sitl/test_lockstep_fast.py)."""
        n = self.config.imu
        last_us, self._imu_t_us = self._imu_t_us, time_us
        f0, f1, f2 = sf
        if impact_dv_down_m_s > 0.0 and last_us is not None and time_us > last_us:
            up = -impact_dv_down_m_s / ((time_us - last_us) * 1e-6)
            r0, r1, r2 = _rotate_to_body(q, (0.0, 0.0, up))
            f0, f1, f2 = f0 + r0, f1 + r1, f2 + r2
        if n.accel_bias_rw_m_s2_rt_s > 0.0 or n.gyro_bias_rw_rad_s_rt_s > 0.0:
            dt = self._elapsed_s("imu", time_us)
            self._accel_bias = self._walk(self._accel_bias, n.accel_bias_rw_m_s2_rt_s, dt)
            self._gyro_bias = self._walk(self._gyro_bias, n.gyro_bias_rw_rad_s_rt_s, dt)
        ba, bg = self._accel_bias, self._gyro_bias
        na = self._draw(n.accel_std_m_s2, 3)
        ng = self._draw(n.gyro_std_rad_s, 3)
        w0, w1, w2 = omega
        lim_a, lim_g = n.accel_range_m_s2, n.gyro_range_rad_s
        # _saturate's max(-limit, min(limit, v)) spelt out (same result, NaN and -0.0 included)
        a0, a1, a2 = f0 + ba[0] + na[0], f1 + ba[1] + na[1], f2 + ba[2] + na[2]
        a0 = a0 if a0 < lim_a else lim_a
        a1 = a1 if a1 < lim_a else lim_a
        a2 = a2 if a2 < lim_a else lim_a
        g0, g1, g2 = w0 + bg[0] + ng[0], w1 + bg[1] + ng[1], w2 + bg[2] + ng[2]
        g0 = g0 if g0 < lim_g else lim_g
        g1 = g1 if g1 < lim_g else lim_g
        g2 = g2 if g2 < lim_g else lim_g
        return ((a0 if a0 > -lim_a else -lim_a, a1 if a1 > -lim_a else -lim_a, a2 if a2 > -lim_a else -lim_a),
                (g0 if g0 > -lim_g else -lim_g, g1 if g1 > -lim_g else -lim_g, g2 if g2 > -lim_g else -lim_g))

    def mag_at(self, time_us: int, q) -> MagSample:
        """`mag` from the attitude `q` (floats) alone (the sampler's fast path)."""
        ideal = _rotate_to_body(q, self.config.mag_field_ned_gauss)
        return MagSample(time_us, self._add(ideal, self._mag_bias, self._draw(self.config.mag.std_gauss, 3)))

    def baro_at(self, time_us: int, down_m: float) -> BaroSample:
        """`baro` from the NED down coordinate alone (the sampler's fast path)."""
        n = self.config.baro
        if n.drift_rw_m_rt_s > 0.0:
            self._baro_bias = self._walk((self._baro_bias,), n.drift_rw_m_rt_s, self._elapsed_s("baro", time_us))[0]
        alt = self.config.home.alt_msl_m - down_m + self._baro_bias
        alt += self._draw(n.alt_std_m, 1)[0]
        return BaroSample(time_us, isa_pressure_pa(alt) / 100.0, alt, isa_temperature_degc(alt))

    def mag(self, truth: PlantTruth) -> MagSample:
        ideal = _rotate_to_body(truth.q_ned_frd, self.config.mag_field_ned_gauss)
        return MagSample(truth.time_us, self._add(ideal, self._mag_bias, self._draw(self.config.mag.std_gauss, 3)))

    def baro(self, truth: PlantTruth) -> BaroSample:
        n = self.config.baro
        if n.drift_rw_m_rt_s > 0.0:
            self._baro_bias = self._walk((self._baro_bias,), n.drift_rw_m_rt_s, self._elapsed_s("baro", truth.time_us))[0]
        alt = self.config.home.alt_msl_m - float(truth.pos_ned_m[2]) + self._baro_bias
        alt += self._draw(n.alt_std_m, 1)[0]
        return BaroSample(truth.time_us, isa_pressure_pa(alt) / 100.0, alt, isa_temperature_degc(alt))

    def gps(self, truth: PlantTruth) -> GpsSample:
        """The receiver's solution for `truth` (its delivery delay is the sampler's business).

        Position error = white (pos_*_std_m) + Gauss-Markov wander w(t + dt) = a w(t) +
        sigma sqrt(1 - a^2) n, a = exp(-dt / tau); eph/epv report the total 1-sigma of both.
        """
        n, home = self.config.gps, self.config.home
        if n.wander_h_std_m > 0.0 or n.wander_v_std_m > 0.0:
            dt = self._elapsed_s("gps", truth.time_us)
            a = math.exp(-dt / n.wander_tau_s)
            k = math.sqrt(max(0.0, 1.0 - a * a))
            step = self._draw(n.wander_h_std_m * k, 2) + self._draw(n.wander_v_std_m * k, 1)
            self._gps_wander = tuple(a * w + d for w, d in zip(self._gps_wander, step))
        wn, we, wd = self._gps_wander
        dh = self._draw(n.pos_h_std_m, 2)
        dv = self._draw(n.pos_v_std_m, 1)[0]
        pn, pe, pd = truth.pos_ned_m.tolist()
        lat, lon, alt = frames.geodetic_from_ned(
            pn + dh[0] + wn, pe + dh[1] + we, pd - dv - wd, home.lat_deg, home.lon_deg, home.alt_msl_m
        )
        vel = self._add(truth.vel_ned_m_s, self._draw(n.vel_std_m_s, 3))
        eph = math.hypot(n.pos_h_std_m, n.wander_h_std_m)
        epv = math.hypot(n.pos_v_std_m, n.wander_v_std_m)
        return GpsSample(truth.time_us, lat, lon, alt, vel, max(eph, 0.01), max(epv, 0.01),
                         satellites_visible=n.satellites)
