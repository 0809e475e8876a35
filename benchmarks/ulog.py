"""Cost of flight logging on the control step, and of a log download tick.

    .venv/bin/python benchmarks/ulog.py [--seconds 6] [--rate 250]

1. A real control step (scheme 1, the default certified design, thesis scenario 1 reference)
   paced at `--rate` Hz on the wall clock, followed by logging every topic (SDLOG_PROFILE = all
   groups, every sample kept: 18 samples per step from the step's state, setpoint and
   ControlOutput) while the writer thread encodes and writes the file. Three kinds of steps
   alternate in one run: no logging, `write` with the tuples built on the step by
   `autopilot.ulog.vehicle_topics`, and `write_with` (the same functions run in the writer
   thread). The differences of the step medians are what logging adds, the writer thread's GIL
   use included.
2. One `LogService.service()` tick at the default budget, packing LOG_DATA and sending it over a
   loopback UDP link.
3. (`--encode`, or alone with `--encode-only`) The writer's encoding of one lockstep step: the
   real `Vehicle` of benchmarks/autopilot_step.py flies (EKF, hover), its `write_step` entries
   (CONTROL_STEP_PLAN on the step's real state, setpoint, ControlOutput, IMU sample, health) are
   recorded, then replayed through `Logger(threaded=False).work()` three ways in alternating
   blocks of the same run: with the step kernel (`autopilot.ulog.step_kernel`, the default), with
   the per-topic fast builders alone (`autopilot.ulog.fast_step`, the logger before the kernel)
   and with the readable builders (`fast_steps=False`), for SDLOG_PROFILE 1 (the default) and all
   groups; the three files must be byte-identical. Then the same inside the flying vehicle:
   `logger.work()` as `service()` calls it, the three ways in alternating blocks of steps.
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
from autopilot.ulog.step_plan import CONTROL_STEP_PLAN, StepContext  # noqa: E402
from px4.modes import FlightMode  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402
from quadrotor import frames  # noqa: E402
from quadrotor.frames import GeodeticOrigin  # noqa: E402
from quadrotor.state import VehicleState  # noqa: E402
from quadrotor import BRESCIANI  # noqa: E402  (the package exports it before and after the airframe rename)
from thesis.scenario import thesis_scenario  # noqa: E402

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


class _Health:
    pos_horiz_accuracy_m = pos_vert_accuracy_m = 0.5
    mag_ratio = vel_ratio = pos_horiz_ratio = pos_vert_ratio = 0.1
    flags = 0x3F
    innovations = (("baro_vpos", 0.01),)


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


def _collective(out) -> float:
    return float(out.rotor_omega_cmd_rad_s.sum()) / (4.0 * BRESCIANI.omega_max_rad_s)


def _att_sp(state, sp, out, x):
    return vt.attitude_setpoint(sp.phi_rad, sp.theta_rad, sp.psi_rad,
                                frames.quat_from_euler_zyx(sp.phi_rad, sp.theta_rad, sp.psi_rad), 0.0, _collective(out))


_HEALTH = _Health()
DEFERRED = (
    (TopicId.VEHICLE_ATTITUDE, lambda s, sp, out, x: vt.attitude(s)),
    (TopicId.VEHICLE_ATTITUDE_SETPOINT, _att_sp),
    (TopicId.VEHICLE_RATES_SETPOINT, lambda s, sp, out, x: vt.rates_setpoint(sp.body_rate_ff_rad_s, _collective(out))),
    (TopicId.VEHICLE_ANGULAR_VELOCITY, lambda s, sp, out, x: vt.angular_velocity(s)),
    (TopicId.VEHICLE_LOCAL_POSITION, lambda s, sp, out, x: vt.local_position(s, ORIGIN, 0)),
    (TopicId.VEHICLE_GLOBAL_POSITION, lambda s, sp, out, x: vt.global_position(s, ORIGIN)),
    (TopicId.SENSOR_COMBINED, lambda s, sp, out, x: vt.sensor_combined(s.omega_frd_rad_s, (0.0, 0.0, -9.81), 4000)),
    (TopicId.ACTUATOR_MOTORS, lambda s, sp, out, x: vt.actuator_motors(out.rotor_omega_cmd_rad_s / BRESCIANI.omega_max_rad_s)),
    (TopicId.ACTUATOR_OUTPUTS, lambda s, sp, out, x: vt.actuator_outputs(out.rotor_omega_cmd_rad_s)),
    (TopicId.VEHICLE_STATUS, lambda s, sp, out, x: vt.vehicle_status(True, FlightMode.OFFBOARD, 0, armed_time_us=1)),
    (TopicId.ESTIMATOR_STATUS, lambda s, sp, out, x: vt.estimator_status(_HEALTH)),
    (TopicId.ESTIMATOR_INNOVATIONS, lambda s, sp, out, x: vt.by_name(TopicId.ESTIMATOR_INNOVATIONS, {})),
    (TopicId.ESTIMATOR_INNOVATION_TEST_RATIOS,
     lambda s, sp, out, x: vt.by_name(TopicId.ESTIMATOR_INNOVATION_TEST_RATIOS, {})),
    (TopicId.TRAJECTORY_SETPOINT, lambda s, sp, out, x: vt.trajectory_setpoint(yaw_rad=sp.psi_rad)),
    (TopicId.OFFBOARD_CONTROL_MODE, lambda s, sp, out, x: vt.offboard_control_mode(False, False, False, True, False)),
    (TopicId.LPV_SCHEDULE, lambda s, sp, out, x: vt.lpv_schedule(out.rho, out.rho_outside_box, 150.0)),
    (TopicId.LPV_REFERENCE, lambda s, sp, out, x: vt.lpv_reference(1, out.x_ref, x, x - out.x_ref,
                                                                   out.prefilter_input_rad_s)),
    (TopicId.LPV_LOOP, lambda s, sp, out, x: vt.lpv_loop(60.0, 4000.0, 4000.0, 0)),
)


def log_step_deferred(logger: Logger, t: int, state, sp, out, x) -> None:
    """The same samples, built in the writer thread: the step stores references only."""
    w = logger.write_with
    for topic, build in DEFERRED:
        w(topic, t, build, state, sp, out, x)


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
    box = (list(design.box.lower), list(design.box.upper), design.box.parameterisation.value)
    now_us = time.time_ns() // 1000
    loggers = {kind: Logger(root / kind) for kind in ("built", "deferred", "step_args", "step")}
    built, deferred, stepped = loggers["built"], loggers["deferred"], loggers["step"]
    for logger in loggers.values():
        logger.start(0, utc_us=now_us, profile=ALL_PROFILES, reason="benchmark", box=box)
    x = np.zeros(12)
    context = StepContext(True, FlightMode.OFFBOARD, 0, 0, 1, BRESCIANI.omega_max_rad_s, ORIGIN, 0, 4000.0, 0, 4000,
                          True, False)
    step: dict[str, list[float]] = {k: [] for k in ("none", "built", "deferred", "step_args", "step")}
    logging_part: dict[str, list[float]] = {k: [] for k in ("built", "deferred", "step_args", "step")}
    clock = time.perf_counter
    t_next = clock()
    for k, st in enumerate(states):
        kind = ("none", "built", "deferred", "step_args", "step")[k % 5]
        t0 = clock()
        out = c.step(st, sp)
        t1 = clock()
        if kind == "built":
            log_step(built, st.time_us, st, sp, out, BRESCIANI.omega_max_rad_s, x)
        elif kind == "deferred":
            log_step_deferred(deferred, st.time_us, st, sp, out, x)
        elif kind == "step_args":
            loggers["step_args"].write_step(st.time_us, DEFERRED, st, sp, out, x)
        elif kind == "step":
            stepped.write_step(st.time_us, CONTROL_STEP_PLAN, st, sp, out, None, _HEALTH, 60.0, 4000.0, context)
        t2 = clock()
        step[kind].append(t2 - t0)
        if kind != "none":
            logging_part[kind].append(t2 - t1)
        t_next += dt
        time.sleep(max(0.0, t_next - clock()))
    for logger in loggers.values():
        logger.close()
    base = statistics.median(step["none"])
    print(f"control step + logging every topic ({len(TOPICS)} samples per step) at {rate_hz:g} Hz for {seconds:g} s, "
          f"median / p90 / p99 [µs]:")
    print(f"  step, no logging                       {_stats(step['none'])}")
    for kind, label in (("built", "write, tuples built on the step"), ("deferred", "write_with, built by the writer"),
                        ("step_args", "write_step(18 builders, 4 args)"),
                        ("step", "write_step(CONTROL_STEP_PLAN)")):
        st_ = loggers[kind].stats()
        size = sum(f.size_bytes for f in list_logs(root / kind))
        print(f"  step, {label:33s}{_stats(step[kind])}")
        print(f"    logging part of the step             {_stats(logging_part[kind])}"
              f"   (step median - no logging: {1e6 * (statistics.median(step[kind]) - base):6.2f})")
        print(f"    samples {st_.samples}, dropped {st_.dropped}, rejected {st_.rejected}, "
              f"file {size / 1e3:.0f} kB = {size / (seconds / 5) / 1e3:.0f} kB/s of logging")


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


PATHS = (("kernel", "step kernel + fast builders"), ("fast", "fast builders, no kernel"),
         ("readable", "readable builders (reference)"))


def _use(logger: Logger, path: str) -> None:
    """Encode `write_step` entries the `path` way: the step kernel (`autopilot.ulog.step_kernel`,
    the default), the per-topic fast builders alone (`CONTROL_STEP_PLAN.group` off: the logger of
    before the kernel), or the readable builders (`fast_steps=False`)."""
    CONTROL_STEP_PLAN.group = path == "kernel"
    logger.fast_steps = path != "readable"
    logger._compiled = {}  # compiled again with (or without) the kernel


def bench_encode(steps: int, blocks: int, root: Path) -> None:
    """Section 3 of the module docstring."""
    from benchmarks.autopilot_step import Bench

    bench = Bench(["--noise", "realistic"], root / "vehicle", False)
    bench.fly()
    logger = bench.vehicle.log.logger
    recorded: list[tuple] = []
    write_step = logger.write_step

    def record(time_us, plan, *args):
        recorded.append((time_us, plan, args))
        return write_step(time_us, plan, *args)
    logger.write_step = record
    for _ in range(steps):
        bench.step()
    del logger.write_step
    print(f"encoding one lockstep step (the writer's work(), {len(recorded)} recorded steps of the flying vehicle, "
          f"{len(recorded[0][1])} topics in the plan), {blocks} alternating blocks per path, median / p90 / p99 [µs]:")
    for profile, label in ((1, "SDLOG_PROFILE 1 (default)"), (ALL_PROFILES, "all profile groups")):
        times: dict[str, list[int]] = {path: [] for path, _ in PATHS}
        files: dict[str, bytes] = {}
        for block in range(blocks):
            for path, _ in PATHS:
                directory = root / f"replay_{profile}_{block}_{path}"
                replay = Logger(directory, threaded=False)
                _use(replay, path)
                replay.start(recorded[0][0], utc_us=1_700_000_000_000_000, profile=profile)
                replay.work()
                for time_us, plan, args in recorded:
                    replay.write_step(time_us, plan, *args)
                    times[path].append(_timed_work_of(replay.work))
                replay.close()
                files[path] = list_logs(directory)[0].path.read_bytes()
                samples = replay.stats().samples
        CONTROL_STEP_PLAN.group = True
        medians = {path: statistics.median(times[path]) for path, _ in PATHS}
        print(f"  {label}: {samples / len(recorded):.1f} samples per step, files byte-identical: "
              f"{files['kernel'] == files['fast'] == files['readable']} ({len(files['kernel']) / 1e3:.0f} kB)")
        for path, name in PATHS:
            print(f"    {name:31s}{_stats([x / 1e9 for x in times[path]])}"
                  f"   / kernel (medians): {medians[path] / medians['kernel']:.2f}")
    inside: dict[str, list[int]] = {path: [] for path, _ in PATHS}
    work = logger.work
    for _ in range(blocks):
        for path, _ in PATHS:
            _use(logger, path)
            timed = inside[path]
            logger.work = lambda: timed.append(_timed_work_of(work))
            for _ in range(steps // 2):
                bench.step()
    del logger.work
    _use(logger, "kernel")
    print(f"  inside the flying vehicle (service() -> logger.work(), default profile), {blocks} x {steps // 2} steps "
          f"per path:")
    base = statistics.median(inside["kernel"])
    for path, name in PATHS:
        print(f"    {name:31s}{_stats([x / 1e9 for x in inside[path]])}"
              f"   / kernel (medians): {statistics.median(inside[path]) / base:.2f}")


def _timed_work_of(work) -> int:
    t0 = time.perf_counter_ns()
    work()
    return time.perf_counter_ns() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=6.0)
    p.add_argument("--rate", type=float, default=250.0)
    p.add_argument("--encode", action="store_true", help="also section 3: the writer's encoding of a lockstep step")
    p.add_argument("--encode-only", action="store_true", help="section 3 alone")
    p.add_argument("--steps", type=int, default=3000, help="section 3: recorded steps")
    p.add_argument("--blocks", type=int, default=4, help="section 3: alternating blocks per path")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        if not args.encode_only:
            bench_control_step(args.seconds, args.rate, Path(tmp))
            bench_service(Path(tmp))
        if args.encode or args.encode_only:
            bench_encode(args.steps, args.blocks, Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
