"""The fast step encoder (autopilot/ulog/fast_step.py) against the readable one: the same bytes."""
import math
import random
from dataclasses import fields

import numpy as np
import pytest
from pyulog import ULog

from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from autopilot.control.state import design_state_values
from autopilot.estimation.interface import EstimatorHealth
from autopilot.estimation.samples import ImuSample
from autopilot.ulog import fast_step
from autopilot.ulog import format as ulog
from autopilot.ulog.files import list_logs
from autopilot.ulog.logger import Logger
from autopilot.ulog import vehicle_topics as vt
from autopilot.ulog.registry import ALL_PROFILES, TOPICS, LogProfile, TopicId
from autopilot.ulog.step_plan import CONTROL_STEP_PLAN, StepContext
from px4.modes import FlightMode
from quadrotor.frames import GeodeticOrigin, quat_from_euler_zyx
from quadrotor.state import VehicleState
from tests.ulog.test_topics import _random_values

UTC = 1_700_000_000_000_000
BOX = ([100.0] * 4 + [0.25, -0.5, -0.5, -0.5], [500.0] * 4 + [1.0, 0.5, 0.5, 0.5])


class _Output:
    """A ControlOutput with the fields a newer controller may add (x_aug, error, gain_norm)."""

    def __init__(self, base, **extra):
        given = vars(base) if hasattr(base, "__dict__") else {f.name: getattr(base, f.name) for f in fields(base)}
        self.__dict__.update(given, **extra)


def _vector(rng: np.random.Generator, n: int, scale: float, odd: bool):
    v = rng.normal(scale=scale, size=n)
    if not odd:
        return v
    kind = rng.integers(0, 6)
    if kind == 0:
        return v.astype(np.float32)
    if kind == 1:
        return tuple(v.tolist())
    if kind == 2:
        return [np.float32(x) for x in v]
    if kind == 3:
        return v[:-1]  # a wrong length: rejected or shifted, as the readable way does
    if kind == 4:
        return v.reshape(n, 1)
    return v.astype(int)


def _step(rng: np.random.Generator, k: int, odd: bool) -> tuple:
    t = 4000 * k
    q = quat_from_euler_zyx(*rng.uniform(-1.5, 1.5, 3))
    if rng.random() < 0.05:
        q = np.zeros(4) if rng.random() < 0.5 else np.full(4, math.nan)  # the design state's NaN case
    state = VehicleState(t, _vector(rng, 4, 1.0, odd) if odd and rng.random() < 0.3 else q,
                         _vector(rng, 3, 0.5, odd and rng.random() < 0.3), _vector(rng, 3, 20.0, odd and rng.random() < 0.3),
                         _vector(rng, 3, 2.0, odd and rng.random() < 0.3))
    rates = None if rng.random() < 0.5 else rng.normal(size=3)
    sp = AttitudeAltitudeSetpoint(*rng.uniform(-0.5, 0.5, 3), 5.0, body_rate_ff_rad_s=rates)
    out = None
    if rng.random() < 0.85:
        out = ControlOutput(rng.uniform(0, 1100, 4), rng.uniform(0, 1100, 4),
                            np.concatenate([rng.uniform(50, 600, 4), rng.uniform(0, 1, 1), rng.normal(size=3)]),
                            bool(rng.random() < 0.2), rng.normal(size=12))
        extra = {}
        if rng.random() < 0.2:
            extra["x_aug"] = rng.normal(size=12) if rng.random() < 0.7 else list(rng.normal(size=12))
        if rng.random() < 0.2:
            extra["error"] = rng.normal(size=12) if rng.random() < 0.7 else tuple(rng.normal(size=12))
        if rng.random() < 0.3:
            extra["gain_norm"] = float(rng.uniform(0, 500))
        if extra:
            out = _Output(out, **extra)
        if odd and rng.random() < 0.2:
            out = _Output(out, x_ref=_vector(rng, 12, 1.0, True), rho=_vector(rng, 8, 100.0, True))
    imu = None if rng.random() < 0.1 else ImuSample(t, tuple(rng.normal(size=3)), tuple(rng.normal(size=3)))
    if odd and imu is not None and rng.random() < 0.3:
        imu = ImuSample(t, _vector(rng, 3, 9.0, True), _vector(rng, 3, 0.1, True))
    health = None if rng.random() < 0.1 else EstimatorHealth(
        last_update_us=t, pos_horiz_accuracy_m=float(rng.uniform(0, 2)), pos_vert_accuracy_m=float(rng.uniform(0, 2)),
        mag_ratio=float(rng.random()), attitude_ok=bool(rng.random() < 0.5),
        innovations=(("baro_vpos", float(rng.normal())), ("gps_hvel[1]", float(rng.normal()))))
    origin = None if rng.random() < 0.2 else GeodeticOrigin(*rng.uniform(-80, 80, 1), *rng.uniform(-179, 179, 1),
                                                             float(rng.uniform(0, 3000)))
    mode = FlightMode.OFFBOARD if rng.random() < 0.5 else FlightMode.ALTCTL
    ctx = StepContext(bool(rng.random() < 0.8), mode, mode_since_us=int(rng.integers(0, t + 1)), armed_since_us=5,
                      scheme=int(rng.integers(1, 4)), omega_max_rad_s=1100.0, origin=origin, origin_time_us=17,
                      nominal_period_us=4000.0, overruns=int(rng.integers(0, 5)),
                      imu_period_us=int(rng.integers(-1, 5000)), offboard_attitude=bool(rng.random() < 0.5))
    if odd and rng.random() < 0.1:
        ctx = ctx._replace(scheme=300)  # does not fit uint8: rejected both ways
    compute_us = float(rng.uniform(20, 200)) if not (odd and rng.random() < 0.05) else 1e39  # > float32: rejected
    return state, sp, out, imu, health, compute_us, float(rng.uniform(3900, 4100)), ctx


def _encode(root, fast: bool, steps, profile: int, box):
    # a clock that stands still: the file is cut (an 'S' after each write) only by size, not by
    # how long the encoding took (compiling the kernel on the first step takes seconds)
    logger = Logger(root, threaded=False, fast_steps=fast, clock=lambda: 0.0)
    logger.start(0, utc_us=UTC, profile=profile, box=box)
    for k, args in enumerate(steps):
        logger.write_step(4000 * k if k != 7 else 4000 * k - 9000, CONTROL_STEP_PLAN, *args)  # one step back in time
        if k % 50 == 0:
            logger.work()
    logger.close()
    return list_logs(root)[0].path.read_bytes(), logger.stats()


@pytest.mark.parametrize("profile", [LogProfile.DEFAULT, ALL_PROFILES, LogProfile.ESTIMATOR_REPLAY])
@pytest.mark.parametrize("box", [None, BOX, (*BOX, "rotor")])
@pytest.mark.parametrize("odd", [False, True])
def test_the_fast_step_writes_the_readable_steps_bytes(tmp_path, profile, box, odd):
    rng = np.random.default_rng(hash((int(profile), box is None, odd)) % 2**32)
    steps = [_step(rng, k, odd) for k in range(400)]
    fast, fast_stats = _encode(tmp_path / "fast", True, steps, int(profile), box)
    readable, readable_stats = _encode(tmp_path / "readable", False, steps, int(profile), box)
    assert fast == readable
    assert fast_stats == readable_stats and fast_stats.samples > 0
    if odd:
        assert fast_stats.rejected > 0  # the odd values did reach the readable way's checks
    ULog(str(list_logs(tmp_path / "fast")[0].path))  # and pyulog reads it


def test_the_fast_path_is_the_one_taken_for_the_vehicle_plan(tmp_path):
    calls = []
    logger = Logger(tmp_path, threaded=False)
    logger.start(0, utc_us=UTC, profile=ALL_PROFILES)
    rng = np.random.default_rng(3)
    logger.write_step(0, CONTROL_STEP_PLAN, *_step(rng, 0, False))
    logger.work()
    (plan, (prepare, entries, group)), = logger._compiled.values()
    assert plan is CONTROL_STEP_PLAN and prepare is fast_step.state_floats
    assert all(fast is not None for _, fast, _, _ in entries)
    readable = [name for name, f in ((TOPICS[t].name, f) for t, f, _, _ in entries)
                if f.__qualname__.startswith("readable")]
    assert "vehicle_local_position" not in readable and "lpv_reference" not in readable
    for topic, factory in fast_step.CONTROL_STEP_FAST.items():  # every wire layout matches the registry
        if hasattr(factory, "signature"):
            calls.append(topic)
            assert fast_step.wire_struct(TOPICS[topic], 3).signature == factory.signature, TOPICS[topic].name
    assert len(calls) == 7


def test_generated_packers_equal_the_reference_data_message_for_every_topic():
    rng = random.Random(11)
    for msg_id, topic in enumerate(TOPICS):
        pack = topic.data_packer(msg_id)
        for _ in range(30):
            values, t = _random_values(topic, rng), rng.randint(0, 1 << 60)
            derived = tuple(topic.derive(values, BOX)) if topic.derive else ()
            assert pack(t, *values, *derived) == ulog.data(msg_id, topic.pack_reference(t, values, BOX)), topic.name
        with pytest.raises(TypeError):
            pack(1, *values[:-1], *derived)


def test_the_design_state_and_the_projection_are_the_controllers_and_the_frames_floats():
    """The two functions the fast builders write out, on random inputs (the projection's c = 0 too)."""
    rng = np.random.default_rng(5)
    for _ in range(2000):
        q = rng.normal(size=4) * (10.0 ** rng.uniform(-12, 2))
        state = VehicleState(0, q, rng.normal(size=3), rng.normal(size=3) * 50, rng.normal(size=3))
        floats = (q.tolist(), state.omega_frd_rad_s.tolist(), state.pos_ned_m.tolist(), state.vel_ned_m_s.tolist())
        expected, got = design_state_values(state), fast_step._design_state_values(floats, state)
        assert np.array_equal(np.array(got), np.array(expected), equal_nan=True)

    topic, build = TOPICS[TopicId.VEHICLE_GLOBAL_POSITION], CONTROL_STEP_PLAN[TopicId.VEHICLE_GLOBAL_POSITION][1]
    fast = fast_step.global_position(topic, 4, build, None)
    for k in range(2000):
        origin = GeodeticOrigin(*rng.uniform(-89, 89, 1), *rng.uniform(-180, 180, 1), float(rng.uniform(-100, 4000)))
        pos = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 6) if k % 10 else np.zeros(3)
        args = (VehicleState(0, np.array([1.0, 0, 0, 0]), np.zeros(3), pos, np.zeros(3)), None, None, None, None, 0.0,
                0.0, StepContext(True, FlightMode.ALTCTL, origin=origin))
        expected = ulog.data(4, topic.pack(k, vt.global_position(args[0], origin)))
        assert fast(k, args, fast_step.state_floats(args)) == expected == ulog.data(4, topic.pack(k, build(*args)))


# ---- the step kernel (autopilot/ulog/step_kernel.py, fast_step.StepGroup) ---------------------------

def _spiked(rng: np.random.Generator, v: np.ndarray) -> np.ndarray:
    """`v` with some entries NaN, +-inf, beyond float32 or -0.0."""
    v = np.array(v, dtype=np.float64)
    for i in range(len(v)):
        if rng.random() < 0.15:
            v[i] = rng.choice([math.nan, math.inf, -math.inf, 4e38, -1e39, -0.0, 3.4028235e38, 1e-46])
    return v


def _kernel_step(rng: np.random.Generator, k: int, t: int, armed: bool, spikes: bool) -> tuple:
    state, sp, out, imu, health, compute_us, period_us, ctx = _step(rng, k, False)
    if imu is not None and rng.random() < 0.9:  # Python floats, as the vehicle's (else the per-topic way)
        imu = ImuSample(t, tuple(np.asarray(imu.accel_frd_m_s2).tolist()), tuple(np.asarray(imu.gyro_frd_rad_s).tolist()))
    if ctx.origin is not None and rng.random() < 0.9:
        o = ctx.origin
        ctx = ctx._replace(origin=GeodeticOrigin(float(o.lat_deg), float(o.lon_deg), float(o.alt_amsl_m)))
    if spikes and rng.random() < 0.3:
        state = VehicleState(t, _spiked(rng, state.q_ned_frd), _spiked(rng, state.omega_frd_rad_s),
                             _spiked(rng, state.pos_ned_m), _spiked(rng, state.vel_ned_m_s))
    if out is not None and not isinstance(out, ControlOutput):
        out = None  # the kernel's case is the vehicle's ControlOutput; extras are covered above
    if armed and out is None:
        out = ControlOutput(rng.uniform(0, 1100, 4), rng.uniform(0, 1100, 4), rng.normal(size=8), False,
                            rng.normal(size=12))
    if not armed:
        out = None
    elif spikes and rng.random() < 0.3:
        out = ControlOutput(_spiked(rng, out.rotor_omega_cmd_rad_s), _spiked(rng, out.prefilter_input_rad_s),
                            _spiked(rng, out.rho), out.rho_outside_box, _spiked(rng, out.x_ref))
    if spikes and imu is not None and rng.random() < 0.2:
        imu = ImuSample(t, tuple(_spiked(rng, imu.accel_frd_m_s2).tolist()), tuple(_spiked(rng, imu.gyro_frd_rad_s).tolist()))
    if spikes and rng.random() < 0.2:
        sp = AttitudeAltitudeSetpoint(sp.phi_rad, sp.theta_rad, sp.psi_rad, 5.0,
                                      body_rate_ff_rad_s=_spiked(rng, rng.normal(size=3) * 10.0 ** rng.uniform(-3, 40)))
    if spikes and health is not None and rng.random() < 0.1:
        health = EstimatorHealth(last_update_us=t, pos_horiz_accuracy_m=math.inf, pos_vert_accuracy_m=1e39)
    if spikes and ctx.origin is not None and rng.random() < 0.05:
        ctx = ctx._replace(origin=GeodeticOrigin(float(rng.uniform(-80, 80)), float(rng.uniform(-179, 179)), 1e39))
    return state, sp, out, imu, health, compute_us, period_us, ctx


def _flight(seed: int, n: int = 700):
    """A flight's step entries: jittered and repeated times, one step back, runs of disarmed steps,
    NaN / inf / float32-overflowing values in part of it; and a few samples of the kernel's topics
    written on their own (`Logger.write`), some newer than the steps."""
    rng = np.random.default_rng(seed)
    steps, t, armed = [], 1_000_000, True
    for k in range(n):
        t += int(rng.choice([4000, 4000, 4000, 4000, 3999, 4001, 0, 12000])) if k != 300 else -9000
        if rng.random() < 0.02:
            armed = not armed
        steps.append((t, _kernel_step(rng, k, t, armed, spikes=200 <= k < 450)))
    extra = {int(k): (TopicId.VEHICLE_ATTITUDE if k % 2 else TopicId.LPV_REFERENCE) for k in rng.integers(0, n, 6)}
    return steps, extra


def _fly_log(root, fast: bool, steps, extra, profiles, toggle: bool = False):
    logger = Logger(root, threaded=False, fast_steps=fast, clock=lambda: 0.0)
    switch = len(steps) // len(profiles)
    for k, (t, args) in enumerate(steps):
        if k % switch == 0 and k // switch < len(profiles):
            logger.start(t, utc_us=UTC + k, profile=profiles[k // switch])  # a profile change: a new file
        if toggle and k % 97 == 0:
            logger.fast_steps = not logger.fast_steps  # the readable way in between (same bytes)
        logger.write_step(t, CONTROL_STEP_PLAN, *args)
        if k in extra:
            topic = extra[k]
            logger.write(topic, t + 6000, _random_values(TOPICS[topic], random.Random(k)))
        if k % 7 == 0:
            logger.work()
    logger.close()
    return [log.path.read_bytes() for log in list_logs(root)], logger.stats()


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_step_kernel_writes_the_readable_steps_bytes(tmp_path, monkeypatch, seed):
    """Steps where only some topics are due, time jitter and a step back, profile changes, NaN, inf
    and values beyond float32, disarmed steps without a ControlOutput, samples written on their own:
    the files of the fast way (the kernel taken for most steps) equal the readable way's."""
    results = []
    real = fast_step.StepGroup.encode

    def counted(self, t, args, mask):
        result = real(self, t, args, mask)
        results.append((mask, result & self.all_slots))
        return result
    monkeypatch.setattr(fast_step.StepGroup, "encode", counted)
    steps, extra = _flight(seed)
    profiles = [int(LogProfile.DEFAULT), ALL_PROFILES, int(LogProfile.DEFAULT | LogProfile.ESTIMATOR_REPLAY)]
    fast, fast_stats = _fly_log(tmp_path / "fast", True, steps, extra, profiles)
    readable, readable_stats = _fly_log(tmp_path / "readable", False, steps, extra, profiles)
    assert len(fast) == len(readable) == 3
    for a, b in zip(fast, readable):
        assert a == b
    assert fast_stats == readable_stats and fast_stats.rejected > 0  # the overflows were refused both ways
    asked, written = (sum(bits.bit_count() for bits in column) for column in zip(*results))
    assert written > asked // 2  # the kernel wrote most of the messages asked of it
    assert any(done == mask for mask, done in results)  # whole steps among them
    assert any(done != mask for mask, done in results)  # and left some (overflow, NaN quaternion) to the others
    toggled, _ = _fly_log(tmp_path / "toggled", True, steps, extra, profiles, toggle=True)
    assert toggled == fast


def test_the_kernel_messages_equal_the_fast_builders(tmp_path):
    """Each slot's message against its per-topic fast builder's (itself tested equal to the
    readable one), on random values with NaN, inf, -0.0 and float32 overflows, with and without
    an origin, IMU sample, health and ControlOutput."""
    logger = Logger(tmp_path, threaded=False, clock=lambda: 0.0)
    logger.start(0, utc_us=UTC, profile=ALL_PROFILES)
    rng = np.random.default_rng(9)
    logger.write_step(0, CONTROL_STEP_PLAN, *_kernel_step(rng, 0, 0, True, False))
    logger.work()
    (_, (prepare, entries, group)), = logger._compiled.values()
    assert set(group.slot_of) == {TopicId.VEHICLE_ATTITUDE, TopicId.VEHICLE_RATES_SETPOINT, TopicId.VEHICLE_ANGULAR_VELOCITY,
                                  TopicId.VEHICLE_LOCAL_POSITION, TopicId.VEHICLE_GLOBAL_POSITION,
                                  TopicId.SENSOR_COMBINED, TopicId.LPV_SCHEDULE, TopicId.LPV_REFERENCE}
    slotted = [(topic, fast, slot) for topic, fast, _, slot in entries if slot >= 0]
    written = refused = 0
    for k in range(3000):
        t = 4000 * k + int(rng.integers(0, 1000))
        args = _kernel_step(rng, k, t, bool(rng.random() < 0.9), spikes=True)
        every = sum(1 << slot for _, _, slot in slotted)
        result = group.encode(t, args, every)
        done, ends = result & group.all_slots, group.ends.tolist()
        assert result >> group.n_slots == ends[-1]
        f = prepare(args)
        for topic, fast, slot in slotted:
            try:
                expected = fast(t, args, f)
            except Exception:  # struct refuses a value: the kernel must have left it
                expected = False
            if done >> slot & 1:
                got = bytes(group.view[ends[slot - 1] if slot else 0:ends[slot]])
                assert got == expected, (TOPICS[topic].name, k)
                written += 1
            else:  # nothing to log, a value struct refuses, or not the kernel's types: the per-topic way
                refused += 1
    assert written > 10000 and refused > 100


def test_math_degrees_is_the_kernels_product():
    from autopilot.ulog import step_kernel

    rng = np.random.default_rng(4)
    for x in rng.normal(size=5000) * 10.0 ** rng.uniform(-8, 3, 5000):
        assert math.degrees(float(x)) == float(x) * step_kernel.RAD_TO_DEG


# ---- the per-topic fast builders of the seldom topics (attitude setpoint, estimator status and innovations)

class _Health(EstimatorHealth):
    """Another health type: its own `flags` (the fast builder leaves it to the readable one)."""

    @property
    def flags(self):
        return 0x7FFF


def _odd_angle(rng: np.random.Generator):
    kind = rng.integers(0, 8)
    if kind == 0:
        return float(rng.choice([math.nan, math.inf, -math.inf, 1e300, -0.0, 0.0]))
    if kind == 1:
        return np.float32(rng.normal())
    if kind == 2:
        return np.float64(rng.normal())
    if kind == 3:
        return int(rng.integers(-3, 4))
    return float(rng.normal() * 10.0 ** rng.uniform(-6, 2))


def _seldom_args(rng: np.random.Generator, k: int, innovations: tuple) -> tuple:
    state, sp, out, imu, health, compute_us, period_us, ctx = _step(rng, k, False)
    rates = None if rng.random() < 0.3 else _spiked(rng, rng.normal(size=3))
    sp = AttitudeAltitudeSetpoint(_odd_angle(rng), _odd_angle(rng), _odd_angle(rng), 5.0, body_rate_ff_rad_s=rates)
    if out is not None and rng.random() < 0.3:
        out = ControlOutput(_spiked(rng, out.rotor_omega_cmd_rad_s), out.prefilter_input_rad_s, out.rho,
                            out.rho_outside_box, out.x_ref)
    if rng.random() < 0.1:
        ctx = ctx._replace(omega_max_rad_s=float(rng.choice([0.0, math.inf, math.nan, 1e-300])))
    if rng.random() > 0.1:
        flags = {name: bool(rng.random() < 0.5) for name in (
            "attitude_ok", "velocity_horiz_ok", "velocity_vert_ok", "position_horiz_ok", "position_vert_ok",
            "global_position_ok", "gps_glitch", "const_pos_mode")}
        floats = {name: float(rng.choice([rng.uniform(0, 3), math.nan, math.inf, 1e39])) if rng.random() < 0.2
                  else float(rng.uniform(0, 3)) for name in (
            "pos_horiz_accuracy_m", "pos_vert_accuracy_m", "mag_ratio", "vel_ratio", "pos_horiz_ratio",
            "pos_vert_ratio")}
        kind = _Health if rng.random() < 0.1 else EstimatorHealth
        health = kind(last_update_us=k, innovations=innovations, **flags, **floats)
    else:
        health = None
    return state, sp, out, imu, health, compute_us, period_us, ctx


def test_the_seldom_topics_fast_builders_equal_the_readable_ones():
    """vehicle_attitude_setpoint (the quaternion written out), estimator_status (flags on ints) and
    estimator_innovations (kept while the innovations are the same tuple) against the readable
    builder and `SessionEncoder.sample`'s packing, on random values with NaN, inf, float32, ints,
    float32 overflows, no ControlOutput, no health, another health type, innovations shared by many
    steps and changed."""
    rng = np.random.default_rng(21)
    builds = dict(CONTROL_STEP_PLAN)
    topics = (TopicId.VEHICLE_ATTITUDE_SETPOINT, TopicId.ESTIMATOR_STATUS, TopicId.ESTIMATOR_INNOVATIONS)
    fasts = {topic: fast_step.CONTROL_STEP_FAST[topic](TOPICS[topic], 3, builds[topic], None) for topic in topics}
    assert not any(f.__qualname__.startswith("readable") for f in fasts.values())
    innovations = ()
    compared = failed = 0
    for k in range(4000):
        if rng.random() < 0.1:
            names = rng.choice(TOPICS[TopicId.ESTIMATOR_INNOVATIONS].live_names + ("unknown",),
                               size=int(rng.integers(0, 5)))
            innovations = tuple((str(n), float(rng.normal())) for n in names)
        args = _seldom_args(rng, k, innovations if rng.random() < 0.9 else tuple(innovations))
        t = 4000 * k
        for topic in topics:
            try:
                values = builds[topic](*args)
                expected = None if values is None else ulog.data(3, TOPICS[topic].pack(t, values))
            except Exception:
                expected = False  # the readable way rejects it
            try:
                got = fasts[topic](t, args, None)
            except Exception:
                got = False  # the logger then takes the readable way
            assert got == expected, (TOPICS[topic].name, k)
            compared += expected is not False
            failed += expected is False
    assert compared > 10000 and failed > 50


def test_the_estimator_flags_are_the_intflags_value():
    """Every combination of the eight health bits."""
    build = dict(CONTROL_STEP_PLAN)[TopicId.ESTIMATOR_STATUS]
    fast = fast_step.estimator_status(TOPICS[TopicId.ESTIMATOR_STATUS], 3, build, None)
    for bits in range(256):
        names = ("attitude_ok", "velocity_horiz_ok", "velocity_vert_ok", "position_horiz_ok", "global_position_ok",
                 "position_vert_ok", "gps_glitch", "const_pos_mode")
        health = EstimatorHealth(**{n: bool(bits >> i & 1) for i, n in enumerate(names)})
        args = (None, None, None, None, health, 0.0, 0.0, None)
        expected = ulog.data(3, TOPICS[TopicId.ESTIMATOR_STATUS].pack(5, vt.estimator_status(health)))
        assert fast(5, args, None) == expected
