"""The control step's plan: the step's real vehicle objects become every per-step topic."""
import math

import numpy as np
from pyulog import ULog

from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from autopilot.control.state import design_state_values
from autopilot.estimation.interface import EstimatorHealth
from autopilot.estimation.samples import ImuSample
from autopilot.ulog.files import list_logs
from autopilot.ulog.logger import Logger
from autopilot.ulog.registry import ALL_PROFILES, TOPICS
from autopilot.ulog.step_plan import CONTROL_STEP_PLAN, StepContext
from px4.modes import FlightMode
from quadrotor.frames import GeodeticOrigin, quat_from_euler_zyx
from quadrotor.state import VehicleState

UTC = 1_700_000_000_000_000


def _sample(k: int, armed: bool) -> tuple:
    t = 4000 * k
    state = VehicleState(t, quat_from_euler_zyx(0.1, -0.05, 0.3), np.array([0.01, 0.02, 0.03]),
                         np.array([1.0, 2.0, -5.0]), np.array([0.0, 0.1, -0.2]))
    out = ControlOutput(np.full(4, 220.0 + k), np.full(4, 219.0), np.array([220.0] * 4 + [0.9, 0.01, 0.02, 0.03]),
                        k % 2 == 1, np.arange(12.0)) if armed else None
    health = EstimatorHealth(last_update_us=t, pos_horiz_accuracy_m=0.4, pos_vert_accuracy_m=0.6,
                             innovations=(("baro_vpos", 0.05), ("gps_hvel[1]", -0.1)))
    imu = ImuSample(t, (0.0, 0.0, -9.81), (0.01, 0.02, 0.03))
    ctx = StepContext(armed, FlightMode.OFFBOARD, mode_since_us=100, armed_since_us=50, omega_max_rad_s=1100.0,
                      origin=GeodeticOrigin(47.4, 8.5, 488.0), origin_time_us=10, nominal_period_us=4000.0,
                      imu_period_us=4000, offboard_attitude=True)
    return state, AttitudeAltitudeSetpoint(0.1, 0.0, 0.3, 5.0), out, imu, health, 80.0, 4010.0, ctx


def test_one_write_step_fills_every_per_step_topic(tmp_path):
    logger = Logger(tmp_path)
    logger.start(0, utc_us=UTC, profile=ALL_PROFILES)
    samples = [_sample(k, armed=k >= 5) for k in range(20)]
    for k, s in enumerate(samples):
        assert logger.write_step(4000 * k, CONTROL_STEP_PLAN, *s)
    logger.close()
    assert logger.stats().rejected == 0
    u = ULog(str(list_logs(tmp_path)[0].path))
    counts = {d.name: len(d.data["timestamp"]) for d in u.data_list}
    for topic, _ in CONTROL_STEP_PLAN:
        name, due, expected = TOPICS[topic].name, 0, 0
        first = 5 if name in ("lpv_schedule", "lpv_reference") else 0  # no ControlOutput while disarmed
        for k in range(first, 20):
            if 4000 * k >= due:
                expected += 1
                due = 4000 * k + 1000 * TOPICS[topic].interval_ms(ALL_PROFILES)
        assert counts[name] == expected, name
    ref = u.get_dataset("lpv_reference").data
    state, out = samples[-1][0], samples[-1][2]
    x = design_state_values(state) + out.rotor_omega_cmd_rad_s.tolist()
    np.testing.assert_allclose([ref[f"x[{i}]"][-1] for i in range(12)], np.float32(x))
    np.testing.assert_allclose([ref[f"error[{i}]"][-1] for i in range(12)], np.float32(np.subtract(x, np.arange(12.0))),
                               rtol=1e-6)
    motors = u.get_dataset("actuator_motors").data
    assert math.isclose(motors["control[0]"][-1], 239.0 / 1100.0, rel_tol=1e-6) and motors["control[0]"][0] == 0.0
    innov = u.get_dataset("estimator_innovations").data
    assert np.isclose(innov["baro_vpos"][0], 0.05) and np.isclose(innov["gps_hvel[1]"][0], -0.1)
    assert math.isnan(innov["heading"][0])
    status = u.get_dataset("vehicle_status").data
    assert status["nav_state"][0] == 14 and status["arming_state"][0] == 1 and status["arming_state"][-1] == 2
