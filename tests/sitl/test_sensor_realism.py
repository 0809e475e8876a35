"""The realistic sensor preset, bias random walks, late GPS, GPS outages and --no-ground-truth."""
import dataclasses
import math

import numpy as np
import pytest

from quadrotor import frames
from quadrotor.airframe import BRESCIANI
from sitl import sensors as S
from sitl.cli import build_parser
from sitl.environment import Environment
from sitl.hil_bridge import HilCodec
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.sampler import Sampler, SampleRates, parse_outages
from sitl.sensors import NOISELESS, SensorSuite, realistic_config


def test_realistic_sigmas_follow_the_data_sheet_densities_at_the_sample_rate():
    for hz in (250.0, 1000.0):
        c = realistic_config(imu_hz=hz)
        assert c.imu.gyro_std_rad_s == pytest.approx(math.radians(S.BMI088_GYRO_ND_DPS_RT_HZ) * math.sqrt(hz / 2))
        assert c.imu.accel_std_m_s2 == pytest.approx(S.BMI088_ACCEL_ND_UG_RT_HZ * 1e-6 * 9.80665 * math.sqrt(hz / 2))
    # baro: MS5611 pressure RMS through dh/dp of the ISA troposphere (~8.7 m/hPa at 488 m)
    assert 8.0 < S.baro_m_per_hpa(488.0) < 9.5
    assert S.REALISTIC.baro.alt_std_m == pytest.approx(S.MS5611_RMS_HPA * S.baro_m_per_hpa(488.0))
    # GPS: CEP -> per-axis sigma, reported as eph
    g = S.REALISTIC.gps
    assert g.wander_h_std_m == pytest.approx(S.UBLOX_M8_CEP_M / 1.1774)
    assert SensorSuite(S.REALISTIC).gps(_truth(0)).eph_m == pytest.approx(math.hypot(g.pos_h_std_m, g.wander_h_std_m))


def _truth(t_us: int, vn: float = 0.0):
    plant = Plant("rigid", initial=InitialCondition(d_m=-10.0, vn_m_s=vn))
    return dataclasses.replace(plant.truth(), time_us=t_us)


def test_gyro_bias_walks_with_the_configured_density_and_is_seeded():
    density = 1e-3
    cfg = dataclasses.replace(NOISELESS, imu=S.ImuNoise(gyro_bias_rw_rad_s_rt_s=density))
    suite = SensorSuite(cfg, seed=4)
    dt_us = 4000
    readings = np.array([suite.imu(_truth(k * dt_us)).gyro_frd_rad_s for k in range(4000)])
    steps = np.diff(readings, axis=0)  # the truth is constant: only the bias moves
    assert steps.std() == pytest.approx(density * math.sqrt(dt_us * 1e-6), rel=0.05)
    again = SensorSuite(cfg, seed=4)
    assert [again.imu(_truth(k * dt_us)).gyro_frd_rad_s for k in range(10)] == [tuple(r) for r in readings[:10]]


def _sampler(config, **kw):
    plant = Plant("rigid", environment=Environment(ground_down_m=None),
                  initial=InitialCondition(d_m=-50.0, vn_m_s=8.0, ve_m_s=-3.0))
    codec = HilCodec(config.home, BRESCIANI.omega_max_rad_s)
    return plant, Sampler(plant, SensorSuite(config), codec, SampleRates(), imu_every_sample=True, **kw)


def test_gps_arrives_late_carrying_the_solution_of_t_minus_latency():
    config = dataclasses.replace(NOISELESS, gps=dataclasses.replace(NOISELESS.gps, latency_s=0.12))
    plant, sampler = _sampler(config)
    history, deliveries = {}, []
    for _ in range(250):  # 1 s at 250 Hz, physics 1 kHz
        b = sampler.samples()
        history[b.truth.time_us] = b.truth.pos_ned_m.copy()
        if b.gps is not None:
            deliveries.append(b.gps)
        plant.step(4)
    assert deliveries and deliveries[0].time_us == 120_000  # the t = 0 solution, 120 ms later
    h = config.home
    for g in deliveries:
        assert g.time_us == max(t for t in history if t <= g.time_us)  # stamped with its arrival
        n, e, d = frames.ned_from_geodetic(g.lat_deg, g.lon_deg, g.alt_msl_m, h.lat_deg, h.lon_deg, h.alt_msl_m)
        assert np.allclose((n, e, d), history[g.time_us - 120_000], atol=1e-6)
        assert not np.allclose((n, e), history[g.time_us][:2], atol=0.5)  # not the current position


def test_gps_outage_drops_the_deliveries_in_its_interval_and_the_none_preset_has_the_receivers_latency():
    plant, sampler = _sampler(NOISELESS, gps_outages=parse_outages("0.3,0.6"))
    times = []
    for _ in range(250):
        b = sampler.samples()
        if b.gps is not None:
            times.append(b.gps.time_us)
        plant.step(4)
    assert times == [120_000, 220_000, 620_000, 720_000, 820_000, 920_000]  # delivered 0.12 s late


def test_no_ground_truth_sends_no_hil_state_quaternion():
    plant, sampler = _sampler(NOISELESS, ground_truth=False)
    types = set()
    for _ in range(50):
        types |= {sampler.codec.parse(d)[0].get_type() for d in sampler.messages()}
        plant.step(4)
    assert types == {"HIL_GPS", "HIL_SENSOR"}


@pytest.mark.parametrize("text", ["5", "5,2", "a,b", "-1,3"])
def test_gps_outage_option_refuses_malformed_intervals(text, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--gps-outage", text])
    assert "outage" in capsys.readouterr().err.lower()


@pytest.mark.process
def test_process_without_ground_truth_sends_gps_and_sensor_only(sitl_process, peer_factory):
    plant = sitl_process("--no-ground-truth", "--noise", "realistic", "--init", "alt=5")
    peer = peer_factory(plant.address)
    peer.heartbeat()
    kinds = [m.get_type() for m in peer.sample()]
    for k in range(60):
        peer.actuators([0.5] * 4, time_usec=k * 4000)
        kinds += [m.get_type() for m in peer.sample()]
    assert "HIL_STATE_QUATERNION" not in kinds
    assert kinds.count("HIL_SENSOR") == 61 and kinds.count("HIL_GPS") >= 2
