"""The logger as the vehicle uses it: every file it writes is read back by pyulog (and its command
line tools), values round-trip, bad input and full queues never raise, a killed process leaves a
readable file."""
import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from autopilot.ulog.files import list_logs
from autopilot.ulog.logger import Logger
from autopilot.ulog.registry import ALL_PROFILES, TOPICS, LogProfile, TopicId
from px4.wire import Severity
from tests.ulog.test_topics import _random_values

ROOT = Path(__file__).resolve().parents[2]
UTC = 1_700_000_000_000_000  # 2023-11-14 22:13:20 UTC
BOX = ([100.0] * 4 + [0.25, -0.5, -0.5, -0.5], [500.0] * 4 + [1.0, 0.5, 0.5, 0.5])


def _one_log(root: Path) -> Path:
    logs = list_logs(root)
    assert len(logs) == 1, logs
    return logs[0].path


def _fly(logger: Logger, steps: int, rng: random.Random, t0_us: int = 1_000_000) -> dict[int, list]:
    """Every topic every 4 ms; returns what was accepted per topic."""
    sent: dict[int, list] = {t: [] for t in TopicId}
    for k in range(steps):
        t = t0_us + 4000 * k
        for tid in TopicId:
            values = _random_values(TOPICS[tid], rng)
            if logger.write(tid, t, tuple(values)):
                sent[tid].append((t, values))
    return sent


def test_every_value_written_is_the_value_pyulog_reads(tmp_path):
    logger = Logger(tmp_path, threaded=False)
    logger.start(1_000_000, utc_us=UTC, params=[("LPV_SCHEME", 2), ("LPV_ALPHA", 1.5)], profile=ALL_PROFILES,
                 reason="armed", box=BOX)
    sent = _fly(logger, 60, random.Random(3))
    logger.stop()
    logger.pump()
    u = ULog(str(_one_log(tmp_path)))
    assert not u.file_corruption
    for tid, samples in sent.items():
        topic = TOPICS[tid]
        d = u.get_dataset(topic.name).data
        assert list(d["timestamp"]) == [t for t, _ in samples], topic.name
        assert np.all(np.diff(d["timestamp"].astype(np.int64)) > 0), topic.name  # monotonic per topic
        for i, name in enumerate(topic.live_names):
            got = d[name]
            want = np.array([v[i] for _, v in samples], dtype=got.dtype)  # float32 fields: rounded
            np.testing.assert_array_equal(got, want, err_msg=f"{topic.name}.{name}")
    assert logger.stats().rejected == 0 and logger.stats().dropped == 0


def test_the_file_carries_px4_info_parameters_and_strings(tmp_path):
    logger = Logger(tmp_path, threaded=False)
    logger.start(2_000_000, utc_us=UTC, params=[("LPV_SCHEME", 1), ("MPC_TKO_SPEED", 1.5)], reason="armed")
    logger.write(TopicId.VEHICLE_ATTITUDE, 2_000_000, (1.0, 0.0, 0.0, 0.0))
    logger.on_param_change("MPC_TKO_SPEED", 2.0)
    logger.log_string(Severity.WARNING, "Offboard lost")
    logger.write(TopicId.VEHICLE_ATTITUDE, 2_004_000, (1.0, 0.0, 0.0, 0.0))
    logger.log_string(Severity.CRITICAL, "battery", time_us=2_005_000)
    logger.stop(2_010_000)
    logger.pump()
    path = _one_log(tmp_path)
    assert path.relative_to(tmp_path).as_posix() == "2023-11-14/22_13_20.ulg"  # UTC at the start
    u = ULog(str(path))
    info = u.msg_info_dict
    assert info["sys_name"] == "PX4" and info["time_ref_utc"] == 0
    assert info["boot_time_utc_us"] == UTC - 2_000_000
    assert u.start_timestamp == 2_000_000
    assert u.initial_parameters == {"LPV_SCHEME": 1, "MPC_TKO_SPEED": 1.5, "MAV_TYPE": 2}
    assert u.changed_parameters == [(2_000_000, "MPC_TKO_SPEED", 2.0)]
    assert [(m.log_level_str(), m.timestamp, m.message) for m in u.logged_messages] == [
        ("INFO", 2_000_000, "[logger] started: armed"), ("WARNING", 2_000_000, "Offboard lost"),
        ("CRITICAL", 2_005_000, "battery"), ("INFO", 2_010_000, "[logger] stopped")]


def test_the_profile_decides_topics_and_intervals(tmp_path):
    logger = Logger(tmp_path, threaded=False)
    logger.start(0, utc_us=UTC, profile=LogProfile.DEFAULT)
    _fly(logger, 250, random.Random(1), t0_us=0)  # 1 s at 250 Hz
    logger.stop()
    logger.pump()
    u = ULog(str(_one_log(tmp_path)))
    for topic in TOPICS:
        ms = topic.interval_ms(LogProfile.DEFAULT)
        if ms is None:
            continue
        t = np.diff(u.get_dataset(topic.name).data["timestamp"].astype(np.int64))
        assert t.min() >= max(ms * 1000, 4000), topic.name
    assert len(u.get_dataset("vehicle_attitude").data["timestamp"]) == 250  # interval 0: every sample


def test_timestamps_going_backwards_and_bad_samples_are_dropped_and_counted(tmp_path):
    logger = Logger(tmp_path, threaded=False)
    logger.start(0, utc_us=UTC)
    q = (1.0, 0.0, 0.0, 0.0)
    assert logger.write(TopicId.VEHICLE_ATTITUDE, 10_000, q)
    assert not logger.write(TopicId.VEHICLE_ATTITUDE, 5_000, q)  # older than the last: not even queued
    assert logger.write(TopicId.VEHICLE_ATTITUDE, 20_000, (1.0, 0.0))  # wrong count
    assert logger.write(TopicId.VEHICLE_ATTITUDE, 30_000, (1.0, None, 0.0, 0.0))  # not a number
    assert not logger.write(99, 40_000, q)  # no such topic
    assert not logger.write(TopicId.VEHICLE_ATTITUDE, None, q)  # no time
    assert logger.write(TopicId.VEHICLE_ATTITUDE, 50_000, (math.nan, math.inf, 0.0, 0.0))  # NaN is a value
    logger.stop()
    logger.pump()
    d = ULog(str(_one_log(tmp_path))).get_dataset("vehicle_attitude").data
    assert list(d["timestamp"]) == [10_000, 50_000] and math.isnan(d["q[0]"][1]) and math.isinf(d["q[1]"][1])
    assert logger.stats().rejected == 4  # 2 by the encoder, 2 bad calls


def test_a_full_queue_drops_samples_without_blocking_and_marks_a_dropout(tmp_path):
    logger = Logger(tmp_path, threaded=False, capacity=8)
    logger.start(0, utc_us=UTC)
    accepted = [logger.write(TopicId.VEHICLE_ATTITUDE, 4000 * k, (1.0, 0.0, 0.0, float(k))) for k in range(20)]
    assert accepted == [True] * 8 + [False] * 12
    logger.pump()
    assert logger.write(TopicId.VEHICLE_ATTITUDE, 100_000, (1.0, 0.0, 0.0, 99.0))
    logger.stop()
    logger.pump()
    u = ULog(str(_one_log(tmp_path)))
    assert list(u.get_dataset("vehicle_attitude").data["q[3]"]) == [0, 1, 2, 3, 4, 5, 6, 7, 99]
    assert len(u.dropouts) == 1 and u.dropouts[0].duration == 45  # 32..76 ms lost
    assert logger.stats().dropped == 12


def test_an_unwritable_directory_warns_and_does_not_raise(tmp_path):
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("")
    notices = []
    logger = Logger(blocker / "logs", threaded=False, on_notice=lambda s, t: notices.append((s, t)))
    assert logger.start(0, utc_us=UTC)
    for k in range(10):
        logger.write(TopicId.VEHICLE_ATTITUDE, 4000 * k, (1.0, 0.0, 0.0, 0.0))
    logger.log_string(Severity.INFO, "still flying")
    logger.stop()
    logger.pump()
    logger.service()
    assert notices == [(Severity.WARNING, "Logging off: Not a directory")]
    assert logger.stats().errors == 1 and not blocker.is_dir()


def test_no_log_dir_means_logging_is_off(tmp_path):
    logger = Logger(None, threaded=False)
    assert not logger.start(0, utc_us=UTC) and not logger.logging
    assert not logger.write(TopicId.VEHICLE_ATTITUDE, 0, (1.0, 0.0, 0.0, 0.0))
    logger.close()


def test_one_file_per_start_laid_out_by_utc_or_by_session(tmp_path):
    logger = Logger(tmp_path, threaded=False)
    for utc in (UTC, UTC + 300_000, None, None):  # twice in the same second, twice without UTC
        logger.start(0, utc_us=utc)
        logger.write(TopicId.VEHICLE_ATTITUDE, 0, (1.0, 0.0, 0.0, 0.0))
        logger.stop()
        logger.pump()
    names = [p.path.relative_to(tmp_path).as_posix() for p in list_logs(tmp_path)]
    assert names == ["2023-11-14/22_13_20.ulg", "2023-11-14/22_13_20_1.ulg", "sess001/log001.ulg",
                     "sess001/log002.ulg"]
    for p in list_logs(tmp_path):
        assert len(ULog(str(p.path)).get_dataset("vehicle_attitude").data["timestamp"]) == 1


def test_the_writer_thread_flushes_while_logging_and_close_ends_it(tmp_path):
    logger = Logger(tmp_path, flush_interval_s=0.2)
    logger.start(0, utc_us=UTC)
    path = None
    deadline = time.monotonic() + 10.0
    k = 0
    while time.monotonic() < deadline:
        logger.write(TopicId.VEHICLE_ATTITUDE, 4000 * k, (1.0, 0.0, 0.0, float(k)))
        k += 1
        time.sleep(0.004)
        logs = list_logs(tmp_path)
        if logs and k > 50:
            path = logs[0].path
            n = len(ULog(str(path)).get_dataset("vehicle_attitude").data["timestamp"]) \
                if "vehicle_attitude" in {d.name for d in ULog(str(path)).data_list} else 0
            if n > 10:
                break
    else:
        pytest.fail("no samples reached the file while logging")
    assert logger.logging  # read back before any stop: the thread flushed on its own
    logger.close()
    assert not logger._thread.is_alive()
    assert len(ULog(str(path)).get_dataset("vehicle_attitude").data["timestamp"]) == k


def _ulog_tool(name: str, *args: str) -> subprocess.CompletedProcess:
    code = f"import sys; from pyulog.{name} import main; sys.argv = ['{name}', *sys.argv[1:]]; main()"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=60)


@pytest.mark.process
def test_pyulog_command_line_tools_read_the_file(tmp_path):
    logger = Logger(tmp_path / "logs", threaded=False)
    logger.start(0, utc_us=UTC, params=[("LPV_SCHEME", 3), ("LPV_ALPHA", 2.0)], profile=ALL_PROFILES, box=BOX)
    _fly(logger, 20, random.Random(5), t0_us=0)
    logger.stop()
    logger.pump()
    path = str(_one_log(tmp_path / "logs"))
    res = _ulog_tool("info", path)
    assert res.returncode == 0 and "sys_name: PX4" in res.stdout and "lpv_schedule" in res.stdout, res.stderr
    res = _ulog_tool("params", path)
    assert res.returncode == 0 and "LPV_SCHEME,3" in res.stdout and "MAV_TYPE,2" in res.stdout, res.stderr
    out = tmp_path / "csv"
    res = _ulog_tool("ulog2csv", path, "-o", str(out))
    assert res.returncode == 0, res.stderr
    assert sorted(p.name.split("_", 3)[-1] for p in out.glob("*.csv")) == sorted(f"{t.name}_0.csv" for t in TOPICS)


def _child(root: Path, seconds: float, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tests.ulog.log_child", str(root), str(seconds), *extra],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})


@pytest.mark.process
def test_a_process_killed_mid_write_leaves_a_log_readable_up_to_the_last_flush(tmp_path):
    proc = _child(tmp_path, 30.0)
    last_t = None
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            if line.startswith("T "):
                last_t = int(line.split()[1])
                if last_t >= 2_000_000:
                    break
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    assert last_t is not None and last_t >= 2_000_000, proc.stderr.read()
    u = ULog(str(_one_log(tmp_path)))
    d = u.get_dataset("vehicle_attitude").data
    steps = d["q[3]"].astype(int)
    assert list(steps) == list(range(len(steps)))  # contiguous from the start
    assert d["timestamp"][-1] >= last_t - 1_000_000  # at most 1 s lost


@pytest.mark.process
def test_a_failing_write_warns_and_the_flight_goes_on(tmp_path):
    proc = _child(tmp_path, 1.5, "15000")  # the file may not grow past 15 kB
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    notices = [line for line in out.splitlines() if line.startswith("NOTICE")]
    assert f"NOTICE {int(Severity.WARNING)} Logging stopped: File too large" in notices, out
    done = int(out.splitlines()[-1].split()[1])
    assert done > 300  # 1.5 s at 250 Hz: the loop kept its pace after the failure
    d = ULog(str(_one_log(tmp_path))).get_dataset("vehicle_attitude").data
    assert 0 < len(d["timestamp"]) < done and os.path.getsize(_one_log(tmp_path)) <= 15000


def test_samples_built_in_the_writer_thread_equal_samples_built_by_the_caller(tmp_path):
    from autopilot.ulog import vehicle_topics as vt
    from quadrotor.frames import quat_from_euler_zyx
    from quadrotor.state import VehicleState

    rng = np.random.default_rng(4)
    states = [VehicleState(4000 * k, quat_from_euler_zyx(*rng.uniform(-1, 1, 3)), rng.normal(size=3),
                           rng.normal(size=3), rng.normal(size=3)) for k in range(50)]
    for deferred, root in ((False, tmp_path / "now"), (True, tmp_path / "later")):
        logger = Logger(root, threaded=deferred)
        logger.start(0, utc_us=UTC)
        for s in states:
            if deferred:
                logger.write_with(TopicId.VEHICLE_LOCAL_POSITION, s.time_us, vt.local_position, s)
            else:
                logger.write(TopicId.VEHICLE_LOCAL_POSITION, s.time_us, vt.local_position(s))
        logger.write_with(TopicId.VEHICLE_LOCAL_POSITION, 10**9, vt.local_position, None)  # builder raises
        logger.close()
        assert logger.stats().rejected == 1
    a = ULog(str(_one_log(tmp_path / "now"))).get_dataset("vehicle_local_position").data
    b = ULog(str(_one_log(tmp_path / "later"))).get_dataset("vehicle_local_position").data
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def test_a_step_plan_logs_what_the_single_writes_log_with_the_profile_intervals(tmp_path):
    from autopilot.ulog import vehicle_topics as vt
    from quadrotor.frames import quat_from_euler_zyx
    from quadrotor.state import VehicleState

    plan = ((TopicId.VEHICLE_ATTITUDE, lambda s, c: vt.attitude(s)),
            (TopicId.VEHICLE_ATTITUDE_SETPOINT, lambda s, c: vt.attitude_setpoint(0.1, 0.0, 0.2, s.q_ned_frd, 0.0, c)),
            (TopicId.ACTUATOR_MOTORS, lambda s, c: vt.actuator_motors([c] * 4)),
            (TopicId.ESTIMATOR_STATUS, lambda s, c: vt.estimator_status(None)))  # fails: counted, not raised
    rng = np.random.default_rng(8)
    states = [VehicleState(4000 * k, quat_from_euler_zyx(*rng.uniform(-1, 1, 3)), rng.normal(size=3),
                           rng.normal(size=3), rng.normal(size=3)) for k in range(100)]
    single = Logger(tmp_path / "single", threaded=False)
    stepped = Logger(tmp_path / "step")
    for logger in (single, stepped):
        logger.start(0, utc_us=UTC, profile=LogProfile.DEFAULT)
    for k, s in enumerate(states):
        c = 0.5 + 0.001 * k
        for topic, build in plan[:3]:
            single.write(topic, s.time_us, build(s, c))
        assert stepped.write_step(s.time_us, plan, s, c)
    single.close()
    stepped.close()
    a, b = ULog(str(_one_log(tmp_path / "single"))), ULog(str(_one_log(tmp_path / "step")))
    for topic, _ in plan[:3]:
        da, db = a.get_dataset(TOPICS[topic].name).data, b.get_dataset(TOPICS[topic].name).data
        assert all(np.array_equal(da[k], db[k], equal_nan=True) for k in da), TOPICS[topic].name
    assert len(b.get_dataset("vehicle_attitude_setpoint").data["timestamp"]) == 8  # every 50 ms of 0.4 s
    assert stepped.stats().rejected == 2  # estimator_status is due at 0 and 200 ms, and its builder fails
    assert not stepped.write_step(10**9, plan, states[0], 0.5)  # not logging any more


def test_parameters_ulog_cannot_hold_are_left_out_and_a_mapping_is_accepted(tmp_path):
    logger = Logger(tmp_path, threaded=False)
    logger.start(0, utc_us=UTC, params={"GOOD": 1, "BAD NAME": 2, "HUGE": 2 ** 40, "F": 0.5})
    logger.on_param_change("ALSO BAD", 1)
    logger.stop()
    logger.pump()
    u = ULog(str(_one_log(tmp_path)))
    assert u.initial_parameters == {"GOOD": 1, "F": 0.5, "MAV_TYPE": 2} and u.changed_parameters == []


def test_the_flight_logs_step_context_follows_lpv_scheme(tmp_path):
    """FlightLog keeps LPV_SCHEME from ParamStore's notices instead of reading it every step."""
    from autopilot.flight_log import FlightLog
    from autopilot.params.store import ParamStore
    from px4.modes import FlightMode
    from quadrotor.state import VehicleState

    params = ParamStore()
    log = FlightLog(tmp_path, params, 1, 1, 1000.0, lambda *_: None, threaded=False)
    state = VehicleState(0, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.zeros(3))
    schemes = []
    log.logger.write_step = lambda t, plan, *args: schemes.append(args[-1].scheme)
    log.logger._logging = True
    for k, scheme in enumerate((1, 3, 3, 2)):
        assert params.set("LPV_SCHEME", scheme).spec is not None
        log.on_step(4000 * k, state, None, None, None, None, 50.0, False, FlightMode.ALTCTL, None, 4000.0, 0,
                    (False, False))
    assert schemes == [1, 3, 3, 2]
