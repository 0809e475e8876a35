"""Flying a thesis scenario in process on the EKF (plant sensors -> HIL codec -> EKF -> controller)."""
import dataclasses
import math

import numpy as np
import pytest

from quadrotor.airframe import BRESCIANI
from sitl.sampler import SampleRates
from thesis.scenario import thesis_scenario
from thesis.sensor_flight import SensorFlightOptions, fly_on_ekf

QUICK = dict(warmup_s=4.0, ekf_params={"EKF2_REQ_GPS_H": 2.0}, wind_ned_m_s=(3.0, 1.0, 0.0), gust_std_m_s=1.0)


@pytest.fixture(scope="module")
def design():
    from autopilot.lpv.design import load_or_synthesize

    return load_or_synthesize(BRESCIANI)


@pytest.mark.parametrize("quantise", [True, False])
def test_scheme_1_flies_scenario_1_on_the_ekf_with_realistic_sensors(design, quantise):
    scenario = dataclasses.replace(thesis_scenario(1), duration_s=6.0)
    r = fly_on_ekf(scenario, 1, design, SensorFlightOptions(quantise=quantise, **QUICK))
    assert len(r.log) == 1500 and len(r.estimate.time_s) == 1500
    alt = r.log.altitude_m
    assert 7.5 < alt.min() and alt.max() < 12.5  # stable: the ±2 m altitude sine, not a fall
    ref_phi = np.degrees(scenario.reference(r.log.time_s - r.log.time_s[0])[:, 0])
    assert np.abs(np.degrees(r.log.euler_rad[:, 0]) - ref_phi)[500:].max() < 5.0  # tracks its roll sine
    m = r.metrics  # a 4 s warm-up leaves the heading still settling (benchmarks/estimation.py: 15 s)
    assert m.att_rms_deg < 1.0 and m.yaw_rms_deg < 2.0 and m.alt_rms_m < 0.15 and m.vz_rms_m_s < 0.1
    assert r.estimate.converged[250:].all() and r.estimate.rejected == 0


def test_estimate_and_truth_logs_are_the_flight_in_the_plant_frame(design):
    scenario = dataclasses.replace(thesis_scenario(2), duration_s=2.0)
    r = fly_on_ekf(scenario, 1, design, SensorFlightOptions(**QUICK))
    e = r.estimate
    assert np.allclose(e.pos_true_ned_m, r.log.pos_ned_m) and np.allclose(e.q_true, r.log.q_ned_frd)
    assert np.abs(e.pos_est_ned_m[:, 2] - e.pos_true_ned_m[:, 2]).max() < 0.3  # height anchored at the stand
    assert math.isfinite(r.metrics.step_us_median) and r.metrics.step_us_median > 0


def test_a_gps_outage_in_flight_is_survived(design):
    """GPS cut for 4 s of an aggressive flight (constant-position fusion starting after 2 s of
    dead reckoning while the vehicle speeds away): attitude and height hold, GPS is taken back.
    The default 15 s on the stand: a filter that has not settled drifts by degrees without GPS."""
    scenario = dataclasses.replace(thesis_scenario(1), duration_s=8.0)
    options = SensorFlightOptions(ekf_params={"EKF2_NOAID_TOUT": 2.0}, wind_ned_m_s=(3.0, 1.0, 0.0), gust_std_m_s=1.0,
                                  gps_outages=((2.0, 6.0),))
    r = fly_on_ekf(scenario, 1, design, options)
    e = r.estimate
    speed = np.linalg.norm(e.vel_true_ned_m_s[:, :2], axis=1)
    assert speed[1500] > 10.0  # far from a vehicle at rest
    assert r.metrics.att_rms_deg < 0.6 and r.metrics.alt_rms_m < 0.1
    assert np.linalg.norm(e.vel_est_ned_m_s[-1] - e.vel_true_ned_m_s[-1]) < 0.3  # GPS back in use


def test_lockstep_needs_the_imu_at_the_loop_rate(design):
    with pytest.raises(ValueError, match="IMU rate"):
        fly_on_ekf(thesis_scenario(1), 1, design, SensorFlightOptions(rates=SampleRates(imu_hz=500.0), **QUICK))
