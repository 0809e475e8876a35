"""Cost of flight logging on the control step, and of a log download tick.

    .venv/bin/python benchmarks/ulog.py [--seconds 6] [--rate 250]

1. A real control step (scheme 1, the default certified design, thesis scenario 1 reference)
   paced at `--rate` Hz on the wall clock, followed by `Logger.write` for every topic
   (SDLOG_PROFILE = all groups, every sample kept: 18 writes per step, the tuples built from the
   step's state and ControlOutput with `autopilot.ulog.vehicle_topics`) while the writer thread
   encodes and writes the file. The same loop with logging off (not started) runs alternately in
   the same process; the difference of the step medians is what logging adds, the writer
   thread's GIL use included.
2. One `LogService.service()` tick at the default budget, packing LOG_DATA and sending it over a
   loopback UDP link.
Prints median / p90 / p99 in µs. Figures, not assertions.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from autopilot.control.factory import make_controller  # noqa: E402
from autopilot.control.interface import AttitudeAltitudeSetpoint  # noqa: E402
from autopilot.control.limits import ReferenceLimits  # noqa: E402
from autopilot.lpv.design import load_or_synthesize  # noqa: E402
from autopilot.mavlink.link import Link, LinkMode, UdpTransport  # noqa: E402
from autopilot.mavlink.log_transfer import DEFAULT_BUDGET_BYTES, LogDirectory, LogService  # noqa: E402
from autopilot.ulog import vehicle_topics as vt  # noqa: E402
from autopilot.ulog.files import list_logs  # noqa: E402
from autopilot.ulog.logger import Logger  # noqa: E402
from autopilot.ulog.registry import ALL_PROFILES, TOPICS, TopicId  # noqa: E402
from px4.modes import FlightMode  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402
from quadrotor import frames  # noqa: E402
from quadrotor.frames import GeodeticOrigin  # noqa: E402
from quadrotor.state import VehicleState  # noqa: E402
from quadrotor.vehicle import BRESCIANI  # noqa: E402
from thesis.scenario import thesis_scenario  # noqa: E402

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


class _Health:
    pos_horiz_accuracy_m = pos_vert_accuracy_m = 0.5
    mag_ratio = vel_ratio = pos_horiz_ratio = pos_vert_ratio = 0.1
    flags = 0x3F


def _state(k: int, dt_s: float) -> VehicleState:
    ph, th = 0.1 * np.sin(0.01 * k), -0.1 * np.cos(0.01 * k)
    return VehicleState(time_us=int(round(k * dt_s * 1e6)), q_ned_frd=frames.quat_from_euler_zyx(ph, th, 0.2),
                        omega_frd_rad_s=np.array([0.05, -0.03, 0.02]), pos_ned_m=np.array([0.0, 0.0, -10.0]),
                        vel_ned_m_s=np.array([0.0, 0.0, 0.1]))


def log_step(logger: Logger, t: int, state: VehicleState, sp: AttitudeAltitudeSetpoint, out, omega_max: float,
             x: np.ndarray) -> None:
    """Every topic of one control step, built from what the step has (as the vehicle would)."""
    w = logger.write
    omega = out.rotor_omega_cmd_rad_s.tolist()
    controls = [c / omega_max for c in omega]
    collective = sum(controls) / 4.0
    q_sp = frames.quat_from_euler_zyx(sp.phi_rad, sp.theta_rad, sp.psi_rad)
    w(TopicId.VEHICLE_ATTITUDE, t, vt.attitude(state))
    w(TopicId.VEHICLE_ATTITUDE_SETPOINT, t, vt.attitude_setpoint(sp.phi_rad, sp.theta_rad, sp.psi_rad, q_sp, 0.0,
                                                                  collective))
    w(TopicId.VEHICLE_RATES_SETPOINT, t, vt.rates_setpoint(sp.body_rate_ff_rad_s, collective))
    w(TopicId.VEHICLE_ANGULAR_VELOCITY, t, vt.angular_velocity(state))
    w(TopicId.VEHICLE_LOCAL_POSITION, t, vt.local_position(state, ORIGIN, 0))
    w(TopicId.VEHICLE_GLOBAL_POSITION, t, vt.global_position(state, ORIGIN))
    w(TopicId.SENSOR_COMBINED, t, vt.sensor_combined(state.omega_frd_rad_s, (0.0, 0.0, -9.81), 4000))
    w(TopicId.ACTUATOR_MOTORS, t, vt.actuator_motors(controls))
    w(TopicId.ACTUATOR_OUTPUTS, t, vt.actuator_outputs(omega))
    w(TopicId.VEHICLE_STATUS, t, vt.vehicle_status(True, FlightMode.OFFBOARD, 0, armed_time_us=1))
    w(TopicId.ESTIMATOR_STATUS, t, vt.estimator_status(_Health()))
    w(TopicId.ESTIMATOR_INNOVATIONS, t, vt.by_name(TopicId.ESTIMATOR_INNOVATIONS, {}))
    w(TopicId.ESTIMATOR_INNOVATION_TEST_RATIOS, t, vt.by_name(TopicId.ESTIMATOR_INNOVATION_TEST_RATIOS, {}))
    w(TopicId.TRAJECTORY_SETPOINT, t, vt.trajectory_setpoint(yaw_rad=sp.psi_rad))
    w(TopicId.OFFBOARD_CONTROL_MODE, t, vt.offboard_control_mode(False, False, False, True, False))
    w(TopicId.LPV_SCHEDULE, t, vt.lpv_schedule(out.rho, out.rho_outside_box, 150.0))
    x_ref = out.x_ref
    w(TopicId.LPV_REFERENCE, t, vt.lpv_reference(1, x_ref, x, x - x_ref, out.prefilter_input_rad_s))
    w(TopicId.LPV_LOOP, t, vt.lpv_loop(60.0, 4000.0, 4000.0, 0))


def _stats(samples_s: list[float]) -> str:
    s = sorted(samples_s)
    pick = [1e6 * s[int(q * (len(s) - 1))] for q in (0.9, 0.99)]
    return f"{1e6 * statistics.median(s):6.2f} / {pick[0]:6.2f} / {pick[1]:6.2f}"


def bench_control_step(seconds: float, rate_hz: float, root: Path) -> None:
    design = load_or_synthesize(BRESCIANI)
    dt = 1.0 / rate_hz
    n = int(seconds * rate_hz)
    states = [_state(k, dt) for k in range(n)]
    sp = AttitudeAltitudeSetpoint(altitude_m=10.0)
    c = make_controller(1, design, BRESCIANI, ReferenceLimits(), rate_hz, trajectory=thesis_scenario(1).trajectory())
    c.reset(states[0], sp)
    box = (design.box.rho_lower.tolist(), design.box.rho_upper.tolist())
    on, off = Logger(root), Logger(root)
    on.start(0, utc_us=time.time_ns() // 1000, profile=ALL_PROFILES, reason="benchmark", box=box)
    x = np.zeros(12)
    step = {True: [], False: []}
    logging_part = []
    clock = time.perf_counter
    t_next = clock()
    for k, st in enumerate(states):
        logging = k % 2 == 0
        t0 = clock()
        out = c.step(st, sp)
        t1 = clock()
        log_step(on if logging else off, st.time_us, st, sp, out, BRESCIANI.omega_max_rad_s, x)
        t2 = clock()
        step[logging].append(t2 - t0)
        if logging:
            logging_part.append(t2 - t1)
        t_next += dt
        time.sleep(max(0.0, t_next - clock()))
    on.close()
    off.close()
    stats = on.stats()
    size = sum(f.size_bytes for f in list_logs(root))
    med_on, med_off = statistics.median(step[True]), statistics.median(step[False])
    print(f"control step + logging every topic ({len(TOPICS)} writes) at {rate_hz:g} Hz for {seconds:g} s, "
          f"median / p90 / p99 [µs]:")
    print(f"  step, logging on               {_stats(step[True])}")
    print(f"  step, logging off              {_stats(step[False])}")
    print(f"  added by logging (medians)     {1e6 * (med_on - med_off):6.2f}")
    print(f"  the 18 writes incl. tuples     {_stats(logging_part)}")
    print(f"  samples {stats.samples}, dropped {stats.dropped}, rejected {stats.rejected}, "
          f"file {size / 1e3:.0f} kB = {size / seconds / 1e3:.0f} kB/s")


def bench_service(root: Path) -> None:
    logger = Logger(root / "dl", threaded=False)
    logger.start(0, utc_us=1_700_000_000_000_000, profile=ALL_PROFILES)
    rng = np.random.default_rng(1)
    for k in range(2500):
        for topic_id, topic in enumerate(TOPICS):
            logger.write(topic_id, 4000 * k, tuple(rng.random(topic.n_live).round().astype(int).tolist()))
    logger.stop()
    logger.pump()
    rx = UdpTransport(("127.0.0.1", 0), None)
    link = Link("gcs", LinkMode.NORMAL, UdpTransport(("127.0.0.1", 0), ("127.0.0.1", rx.local_port)), 1, 1)
    svc = LogService(LogDirectory(root / "dl"))
    svc.handle(link, mavlink.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    svc.service()
    entry = list_logs(root / "dl")[0]
    svc.handle(link, mavlink.MAVLink_log_request_data_message(1, 1, 0, 0, entry.size_bytes))
    ticks = []
    clock = time.perf_counter
    while True:
        t0 = clock()
        used = svc.service()
        ticks.append(clock() - t0)
        while rx.read():
            pass
        if used == 0:
            break
    print(f"log download: {entry.size_bytes / 1e3:.0f} kB in {len(ticks)} ticks of {DEFAULT_BUDGET_BYTES} B budget, "
          f"median / p90 / p99 [µs per service tick]: {_stats(ticks[:-1])}")
    link.close()
    rx.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=6.0)
    p.add_argument("--rate", type=float, default=250.0)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        bench_control_step(args.seconds, args.rate, Path(tmp))
        bench_service(Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
