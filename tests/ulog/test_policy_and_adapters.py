"""SDLOG_MODE as PX4 applies it, the dominant-vertex weights, and the vehicle-value adapters."""
import math
import random

import numpy as np
import pytest

from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.vertex_weights import dominant_vertices, vertex_weights
from autopilot.ulog import vehicle_topics as vt
from autopilot.ulog.policy import LogAction, LoggingMode, LogSchedule
from autopilot.ulog.registry import TOPICS, TopicId
from px4.modes import FlightMode
from quadrotor.frames import GeodeticOrigin, quat_from_euler_zyx
from quadrotor.state import VehicleState

S, T, N = LogAction.START, LogAction.STOP, LogAction.NONE


def _run(mode: LoggingMode, events: str) -> list[LogAction]:
    """b = boot, a = arm, d = disarm, s = shutdown."""
    sched = LogSchedule(mode)
    do = {"b": sched.boot, "a": lambda: sched.armed_changed(True), "d": lambda: sched.armed_changed(False),
          "s": sched.shutdown}
    return [do[e]() for e in events]


@pytest.mark.parametrize("mode, expected", [
    (LoggingMode.WHILE_ARMED, [N, S, T, S, T, N]),
    (LoggingMode.BOOT_UNTIL_DISARM, [S, N, T, S, T, N]),
    (LoggingMode.BOOT_UNTIL_SHUTDOWN, [S, N, N, N, N, T]),
    (LoggingMode.FIRST_ARM_UNTIL_SHUTDOWN, [N, S, N, N, N, T]),
    (LoggingMode.DISABLED, [N, N, N, N, N, N]),
])
def test_sdlog_mode_starts_and_stops_files_as_px4(mode, expected):
    assert _run(mode, "badads") == expected


def test_a_mode_change_counts_from_the_next_event():
    sched = LogSchedule(LoggingMode.WHILE_ARMED)
    assert sched.armed_changed(True) is S
    sched.mode = LoggingMode.DISABLED
    assert sched.armed_changed(False) is T  # the open file is closed
    assert sched.armed_changed(True) is N


def _weights_by_definition(rho, lower, upper):
    n = len(rho)
    t = [min(1.0, max(0.0, (r - lo) / (hi - lo))) if math.isfinite(r) else 0.5 for r, lo, hi in zip(rho, lower, upper)]
    return np.array([math.prod(t[j] if i >> j & 1 else 1 - t[j] for j in range(n)) for i in range(1 << n)])


def test_vertex_weights_match_the_definition_and_the_polytope_for_random_rho():
    rng = random.Random(11)
    poly = Polytope(SchedulingBox.thesis())
    lower, upper = poly.lower.tolist(), poly.upper.tolist()
    for _ in range(50):
        rho = [rng.uniform(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo)) for lo, hi in zip(lower, upper)]
        w = vertex_weights(rho, lower, upper)
        np.testing.assert_allclose(w, _weights_by_definition(rho, lower, upper), atol=1e-15)
        np.testing.assert_allclose(w, poly.weights(poly.clip(np.array(rho))[0]), atol=1e-15)
        assert math.isclose(w.sum(), 1.0)
        idx, top = dominant_vertices(rho, lower, upper, 4)
        assert list(top) == sorted(w, reverse=True)[:4] and [w[i] for i in idx] == list(top)


def test_the_logged_vertices_of_a_thrust_gain_box_are_those_of_its_parameters():
    """A box logged with its parameterisation: rho (8) is mapped to the 9 parameters first."""
    from autopilot.lpv.parameterisation import Parameterisation, params_from_rho
    from autopilot.ulog.registry import _schedule_vertices

    box = SchedulingBox.flight()
    rng = np.random.default_rng(5)
    for _ in range(20):
        rho = np.concatenate([rng.uniform(200, 320, 4), [rng.uniform(0.3, 1)], rng.uniform(-1, 1, 3)])
        got = _schedule_vertices(list(rho) + [False, 0.0], (box.lower, box.upper, box.parameterisation.value))
        p = params_from_rho(Parameterisation.THRUST_GAIN, rho)
        idx, w = dominant_vertices(p.tolist(), box.lower, box.upper, 4)
        assert got[:4] == idx and max(idx) < 512
        np.testing.assert_allclose(got[4:], w, rtol=1e-12)


def test_a_nan_parameter_takes_the_box_centre():
    w = vertex_weights([math.nan, 0.0], [0.0, 0.0], [1.0, 1.0])
    np.testing.assert_allclose(w, [0.5, 0.5, 0.0, 0.0])


def _state() -> VehicleState:
    return VehicleState(123, quat_from_euler_zyx(0.1, -0.2, 0.3), np.array([0.01, 0.02, 0.03]),
                        np.array([1.0, 2.0, -3.0]), np.array([0.1, 0.2, -0.3]))


def test_every_adapter_gives_a_sample_its_topic_packs():
    s, origin = _state(), GeodeticOrigin(47.4, 8.5, 488.0)
    samples = {
        TopicId.VEHICLE_ATTITUDE: vt.attitude(s),
        TopicId.VEHICLE_ATTITUDE_SETPOINT: vt.attitude_setpoint(0.1, 0.0, 0.3, quat_from_euler_zyx(0.1, 0, 0.3), 0.0, 0.6),
        TopicId.VEHICLE_RATES_SETPOINT: vt.rates_setpoint(None, 0.6),
        TopicId.VEHICLE_ANGULAR_VELOCITY: vt.angular_velocity(s),
        TopicId.VEHICLE_LOCAL_POSITION: vt.local_position(s, origin, 5, eph_m=0.5, epv_m=0.8),
        TopicId.VEHICLE_GLOBAL_POSITION: vt.global_position(s, origin),
        TopicId.SENSOR_COMBINED: vt.sensor_combined([0.0, 0.1, 0.2], [0.0, 0.0, -9.81], 4000),
        TopicId.ACTUATOR_MOTORS: vt.actuator_motors([0.5, 0.5, 0.5, 0.5]),
        TopicId.ACTUATOR_OUTPUTS: vt.actuator_outputs([213.0] * 4),
        TopicId.VEHICLE_STATUS: vt.vehicle_status(True, FlightMode.OFFBOARD, 100, armed_time_us=50),
        TopicId.ESTIMATOR_STATUS: vt.estimator_status(_Health()),
        TopicId.ESTIMATOR_INNOVATIONS: vt.by_name(TopicId.ESTIMATOR_INNOVATIONS, {"baro_vpos": 0.1}),
        TopicId.ESTIMATOR_INNOVATION_TEST_RATIOS: vt.by_name(TopicId.ESTIMATOR_INNOVATION_TEST_RATIOS, {}),
        TopicId.TRAJECTORY_SETPOINT: vt.trajectory_setpoint(yaw_rad=0.3),
        TopicId.OFFBOARD_CONTROL_MODE: vt.offboard_control_mode(True, False, False, True, False),
        TopicId.LPV_SCHEDULE: vt.lpv_schedule(np.full(8, 200.0), False, 150.0),
        TopicId.LPV_REFERENCE: vt.lpv_reference(1, np.zeros(12), np.ones(12), np.ones(12), np.full(4, 213.0)),
        TopicId.LPV_LOOP: vt.lpv_loop(80.0, 4100.0, 4000.0, 0),
    }
    assert set(samples) == set(TopicId)
    for tid, values in samples.items():
        TOPICS[tid].pack(1000, values)  # the right count and types, or it raises


class _Health:
    pos_horiz_accuracy_m = math.inf
    pos_vert_accuracy_m = 0.5
    mag_ratio = vel_ratio = pos_horiz_ratio = pos_vert_ratio = 0.1
    flags = 1 | 4


def test_adapters_convert_to_px4_conventions():
    s = _state()
    status = dict(zip(TOPICS[TopicId.VEHICLE_STATUS].live_names,
                      vt.vehicle_status(True, FlightMode.AUTO_LAND, 7, armed_time_us=3)))
    assert status["nav_state"] == 18 and status["arming_state"] == 2 and status["armed_time"] == 3
    assert vt.vehicle_status(False, FlightMode.ALTCTL, 0)[2] == 1  # disarmed
    lp = dict(zip(TOPICS[TopicId.VEHICLE_LOCAL_POSITION].live_names, vt.local_position(s)))
    assert (lp["x"], lp["z"], lp["vz"], lp["z_deriv"]) == (1.0, -3.0, -0.3, -0.3)
    assert math.isclose(lp["heading"], 0.3) and not lp["xy_global"] and math.isnan(lp["ref_lat"])
    sp = dict(zip(TOPICS[TopicId.VEHICLE_ATTITUDE_SETPOINT].live_names,
                  vt.attitude_setpoint(0, 0, 0, (1, 0, 0, 0), 0.0, 0.6)))
    assert sp["thrust_body[2]"] == -0.6
    assert vt.actuator_outputs([1.0, 2.0, 3.0, 4.0])[:5] == (4, 1.0, 2.0, 3.0, 4.0)
    assert vt.lpv_loop(10.0, 4100.0, 4000.0, 2) == (10.0, 4100.0, 100.0, 2)


def test_parameters_go_to_the_log_as_int32_or_float_by_their_type(tmp_path):
    from pyulog import ULog

    from autopilot.params.store import ParamStore
    from autopilot.params.table import PARAMS
    from autopilot.ulog.files import list_logs
    from autopilot.ulog.logger import Logger

    store = ParamStore(None)
    logger = Logger(tmp_path, threaded=False)
    logger.start(0, utc_us=1_700_000_000_000_000, params=vt.param_values(store.specs, store.__getitem__))
    logger.on_param_change("SDLOG_PROFILE", vt.param_value(store.specs[store.index_of("SDLOG_PROFILE")], 17.0))
    logger.stop()
    logger.pump()
    u = ULog(str(list_logs(tmp_path)[0].path))
    for spec in PARAMS:
        value = u.initial_parameters[spec.name]
        assert isinstance(value, int) == (spec.type.name == "INT32"), spec.name
        assert value == np.float32(store[spec.name]), spec.name  # REAL32 parameters are float32 already
    assert u.changed_parameters[0][1:] == ("SDLOG_PROFILE", 17)
