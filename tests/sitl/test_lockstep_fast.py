"""The plant's lockstep fast path against its reference, and the wire output against its record.

- `Sampler.advance` / `messages` with `fast=True` (the fused steps-and-truth kernel, the float
  sensor cores, `Battery.step4`, the codec's value packers, `FailureInjector.remember`) against
  `fast=False` (`Plant.step`, `samples()`, the sample objects, `_pack`): the same datagrams, byte for
  byte, and the same state behind them (doubles compared exactly) through seeded flights with
  failures injected and repaired, garbage, NaN controls, GPS outages, wind, both models.
- Each piece on random inputs: `SensorSuite.imu_values`, `mag_at`, `baro_at` against `imu`, `mag`,
  `baro`; `HilCodec.hil_sensor_values` and `hil_state_quaternion_values` against `hil_sensor` and
  `hil_state_quaternion`; `Plant.step_truth` against `step` + `truth`; `FailureInjector.remember`
  against the sample pass-through.
- `GOLDEN`: the SHA-256 of the datagrams and final state of four seeded flights as the plant sent
  them before the fast path existed (commit 30b36f7), so the wire contract is held to the byte. A
  deliberate change of what the plant sends changes these hashes: recompute them with
  `stream_hash(*drive(argv, steps, seed))` and say why in the commit.
"""
import math

import numpy as np
import pytest

from quadrotor.airframe import BRESCIANI
from sitl.environment import Environment, Wind
from sitl.failures import FailureInjector
from sitl.hil_bridge import HilCodec
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.sensors import REALISTIC, BaroSample, GpsSample, Home, ImuSample, MagSample, SensorSuite
from sitl.truth import PlantTruth

from tests.sitl.lockstep_drive import drive, stream_hash

GOLDEN = [
    (["--no-ground-truth"], 1500, 1, "09880a1aa708d3053ae399c96f3f9ca57243fdd181fcad61d39dc8452c876a30"),
    (["--init", "alt=20", "--noise", "realistic", "--seed", "3", "--wind", "1,2,0", "--gust-std", "0.5",
      "--gps-outage", "1,1.5"], 1500, 2, "b302cf97bb67b3df7a174425527b60e1e320c6ce20f7a8162a00a422bd088aa1"),
    (["--model", "thesis", "--noise", "realistic", "--seed", "5", "--physics-hz", "500", "--state-hz", "50",
      "--no-battery"], 1000, 3, "751b6f856e754f8811ca3a9ce1b4e9942ef5b71d369ecc89408ec632ea1d4da2"),
    (["--init", "alt=5,phi=0.3", "--noise", "realistic", "--seed", "7", "--gps-hz", "25", "--mag-hz", "250",
      "--baro-hz", "100", "--control-hz", "200", "--battery-soc", "0.1"], 1500, 4,
     "07edce066837bea0dc788b8b129e5eba136bdcee0950022ce2b48faede0459ee"),
]


@pytest.mark.parametrize("argv, steps, seed, expected", GOLDEN, ids=[f"golden{k}" for k in range(len(GOLDEN))])
def test_the_plant_sends_the_recorded_bytes(argv, steps, seed, expected):
    for fast in (True, False):
        assert stream_hash(*drive(argv, steps, seed, fast=fast)) == expected, fast


RANDOM_FLIGHTS = [
    ["--init", "alt=3", "--noise", "realistic", "--seed", "11"],
    ["--noise", "realistic", "--seed", "12", "--no-ground-truth", "--wind", "0,-2,0.5", "--drag", "0.3"],
    ["--model", "thesis", "--init", "alt=8,theta=0.2", "--noise", "realistic", "--seed", "13", "--gps-outage",
     "0.5,0.8;2,2.4", "--gust-std", "1.0"],
    ["--init", "alt=0.5", "--param", "motor_tau_s=0.03", "--state-hz", "125", "--gps-hz", "7", "--baro-hz", "33"],
    ["--no-ground", "--init", "alt=10", "--physics-hz", "2000", "--noise", "realistic", "--seed", "14"],
]


@pytest.mark.parametrize("argv", RANDOM_FLIGHTS, ids=[f"flight{k}" for k in range(len(RANDOM_FLIGHTS))])
def test_fast_sampler_sends_what_the_reference_sends(argv):
    for seed in (21, 22):
        fast, fast_state = drive(argv, 800, seed, fast=True, digest_every=7)
        ref, ref_state = drive(argv, 800, seed, fast=False, digest_every=7)
        assert len(fast) > 800 and fast == ref
        assert fast_state == ref_state


NOISELESS_FLIGHTS = [
    ["--no-ground-truth", "--init", "alt=1"],
    ["--init", "alt=2,phi=0.2", "--wind", "2,0,0", "--gust-std", "0.7", "--seed", "4"],
    ["--model", "thesis", "--init", "alt=1", "--state-hz", "100", "--param", "motor_tau_s=0.02", "--sysid", "200",
     "--compid", "1"],
    ["--no-ground", "--init", "alt=30", "--mag-hz", "250", "--baro-hz", "250", "--gps-hz", "3", "--no-battery"],
]


@pytest.mark.parametrize("argv", NOISELESS_FLIGHTS, ids=[f"noiseless{k}" for k in range(len(NOISELESS_FLIGHTS))])
def test_compiled_sensor_lane_sends_what_the_reference_sends(argv):
    """Noiseless sensors and no failure: most samples take `fast_lockstep.period`'s sensor frame; falls to
    the ground give impacts."""
    for events in (False, True):
        fast, fast_state = drive(argv, 900, 31, events=events, fast=True, digest_every=5, drops=True)
        ref, ref_state = drive(argv, 900, 31, events=events, fast=False, digest_every=5, drops=True)
        assert len(fast) > 900 and fast == ref
        assert fast_state == ref_state


def test_compiled_baro_power_and_float32_pack_equal_python():
    """`fast_lockstep._sensor_frame`'s two library-dependent pieces on random values: the ISA power and the
    float32 packing (ties, subnormals, overflow detection)."""
    import struct
    from numba import njit
    from sitl.fast_lockstep import _put_f32
    from sitl.sensors import isa_pressure_pa

    @njit
    def isa(alt):
        return 101325.0 * (1.0 - 0.0065 * alt / 288.15) ** 5.2559 / 100.0

    rng = np.random.default_rng(10)
    for alt in np.concatenate([rng.uniform(-500.0, 44000.0, 4000), rng.normal(488.0, 5.0, 4000)]).tolist():
        assert isa(alt) == isa_pressure_pa(alt) / 100.0, alt
    buf = np.zeros(4, np.uint8)
    values = rng.normal(0.0, 1.0, 2000) * 10.0 ** rng.integers(-45, 39, 2000)
    for v in values.tolist() + [math.nan, math.inf, -math.inf, -0.0, 3.4028235e38, 3.4028236e38, 1e39, 1.4e-45]:
        try:
            want = struct.pack("<f", v)
        except OverflowError:
            want = None
        ok = _put_f32(buf, 0, v)
        assert (bytes(buf) if ok else None) == want, v


def _random_truths(rng, n):
    plant = Plant("rigid", initial=InitialCondition(d_m=-5.0))
    for k in range(n):
        plant.x[0:6] = rng.normal(0.0, 30.0, 6).tolist()
        q = rng.normal(0.0, 1.0, 4)
        plant.x[6:10] = (q / np.linalg.norm(q) * np.sign(q[0])).tolist()
        plant.x[10:13] = (rng.normal(0.0, 3.0, 3) * rng.choice([1.0, 20.0])).tolist()  # saturates the gyro sometimes
        plant.x[13:17] = rng.uniform(0.0, BRESCIANI.omega_max_rad_s, 4).tolist()
        plant.set_command(rng.uniform(0.0, BRESCIANI.omega_max_rad_s, 4).tolist())
        plant.steps = 4 * k
        yield plant.truth()


def _floats(a):
    return [float(c) for c in a]


@pytest.mark.parametrize("config", ["noiseless", "realistic"])
def test_float_sensor_cores_equal_the_sample_methods(config):
    rng = np.random.default_rng(3)
    cfg = REALISTIC if config == "realistic" else SensorSuite().config
    ref, fast = SensorSuite(cfg, seed=9), SensorSuite(cfg, seed=9)
    for truth in _random_truths(rng, 400):
        impact = float(rng.choice([0.0, 0.0, 0.3, 2.0]))
        if rng.random() < 0.05:  # an accelerometer shock past its range
            truth = PlantTruth(truth.time_us, truth.pos_ned_m, truth.vel_ned_m_s, truth.accel_ned_m_s2,
                               truth.q_ned_frd, truth.omega_frd_rad_s, truth.specific_force_frd_m_s2 * 1e3,
                               truth.rotor_omega_rad_s)
        q = _floats(truth.q_ned_frd)
        assert fast.mag_at(truth.time_us, q) == ref.mag(truth)
        assert fast.baro_at(truth.time_us, float(truth.pos_ned_m[2])) == ref.baro(truth)
        a = ref.imu(truth, impact)
        accel, gyro = fast.imu_values(truth.time_us, _floats(truth.specific_force_frd_m_s2),
                                      _floats(truth.omega_frd_rad_s), q, impact)
        assert (accel, gyro) == (a.accel_frd_m_s2, a.gyro_frd_rad_s)
        assert all(type(c) is float for c in accel + gyro)
        assert (fast._accel_bias, fast._gyro_bias, fast._baro_bias, fast._imu_t_us, fast._last_us) == \
            (ref._accel_bias, ref._gyro_bias, ref._baro_bias, ref._imu_t_us, ref._last_us)
    assert fast._rng.bit_generator.state == ref._rng.bit_generator.state


def test_imu_saturation_spelt_out_keeps_nan_and_signed_zero():
    from sitl.sensors import _saturate
    suite = SensorSuite()
    for v in (math.nan, -0.0, 0.0, 1e9, -1e9, math.inf, -math.inf, 3.0):
        accel, gyro = suite.imu_values(0, (v, -v, v), (v, v, -v), (1.0, 0.0, 0.0, 0.0))
        lim_a, lim_g = suite.config.imu.accel_range_m_s2, suite.config.imu.gyro_range_rad_s
        want_a = _saturate((v + 0.0 + 0.0, -v + 0.0 + 0.0, v + 0.0 + 0.0), lim_a)
        want_g = _saturate((v + 0.0 + 0.0, v + 0.0 + 0.0, -v + 0.0 + 0.0), lim_g)
        assert repr(accel) == repr(want_a) and repr(gyro) == repr(want_g), v


def test_codec_value_packers_equal_the_sample_packers():
    rng = np.random.default_rng(4)
    ref, fast = HilCodec(Home(), BRESCIANI.omega_max_rad_s, 2, 7), HilCodec(Home(), BRESCIANI.omega_max_rad_s, 2, 7)
    for truth in _random_truths(rng, 300):
        vals = np.concatenate([truth.pos_ned_m, truth.vel_ned_m_s, truth.accel_ned_m_s2, truth.q_ned_frd,
                               truth.omega_frd_rad_s, truth.specific_force_frd_m_s2, truth.rotor_omega_rad_s])
        assert fast.hil_state_quaternion_values(truth.time_us, vals.tolist()) == \
            ref.hil_state_quaternion(truth, truth.specific_force_frd_m_s2)
        imu = ImuSample(truth.time_us, tuple(rng.normal(0, 10, 3).tolist()), tuple(rng.normal(0, 2, 3).tolist()))
        mag = MagSample(truth.time_us, tuple(rng.normal(0, 0.5, 3).tolist())) if rng.random() < 0.4 else None
        baro = BaroSample(truth.time_us, *rng.normal(900, 50, 3).tolist()) if rng.random() < 0.2 else None
        assert fast.hil_sensor_values(imu.time_us, imu.accel_frd_m_s2, imu.gyro_frd_rad_s,
                                      None if mag is None else mag.field_frd_gauss, baro) == \
            ref.hil_sensor(imu, mag, baro)
    assert fast.mav.seq == ref.mav.seq == 600 % 256


@pytest.mark.parametrize("model", ["rigid", "thesis"])
@pytest.mark.parametrize("fast", [True, False])
def test_step_truth_equals_step_then_truth(model, fast):
    rng = np.random.default_rng(5)
    env = Environment(ground_down_m=0.0, drag_n_s_m=0.1, wind=Wind((1.0, -0.5, 0.2), 0.8, seed=3))
    vehicle = BRESCIANI.replace(motor_tau_s=0.02)
    a = Plant(model, vehicle, env, InitialCondition(d_m=-0.3, phi_rad=0.1), 1000.0, fast=fast)
    b = Plant(model, vehicle, env, InitialCondition(d_m=-0.3, phi_rad=0.1), 1000.0, fast=fast)
    for k in range(300):  # lands, rests, lifts off: ground impacts included
        cmd = rng.uniform(0.0, 1.1 * vehicle.omega_max_rad_s, 4).tolist() if k % 50 > 20 else [0.0] * 4
        n = int(rng.integers(1, 6))
        a.set_command(cmd)
        b.set_command(cmd)
        a.step(n)
        ta = a.truth()
        vb = b.step_truth(n)
        assert b.x == a.x and b.steps == a.steps and b.take_impact_dv_down() == a.take_impact_dv_down()
        assert np.array_equal(vb, np.concatenate([getattr(ta, name) for name in (
            "pos_ned_m", "vel_ned_m_s", "accel_ned_m_s2", "q_ned_frd", "omega_frd_rad_s",
            "specific_force_frd_m_s2", "rotor_omega_rad_s")]))


def test_step_truth_raises_on_a_degenerate_attitude_like_step():
    for fast in (False, True):
        plant = Plant("rigid", fast=fast, initial=InitialCondition(d_m=-10.0))
        plant.x[6:10] = [math.nan] * 4
        with pytest.raises(FloatingPointError):
            plant.step_truth(3)
        assert plant.steps == 0


def test_remember_keeps_what_the_pass_through_keeps():
    rng = np.random.default_rng(6)
    ref, fast = FailureInjector(30.0, 200.0), FailureInjector(30.0, 200.0)
    assert ref.sensors_nominal and fast.sensors_nominal
    for k in range(200):
        imu = ImuSample(k, tuple(rng.normal(0, 1, 3).tolist()), tuple(rng.normal(0, 1, 3).tolist()))
        mag = MagSample(k, tuple(rng.normal(0, 1, 3).tolist())) if rng.random() < 0.5 else None
        baro = BaroSample(k, 950.0, 500.0, 12.0) if rng.random() < 0.3 else None
        gps = GpsSample(k, 47.0, 8.0, 500.0, (0.0, 0.0, 0.0), 1.0, 1.0) if rng.random() < 0.1 else None
        with_imu = rng.random() < 0.9
        if with_imu:
            assert ref.imu(imu) == (imu, True, True)
        assert (ref.mag(mag), ref.baro(baro), ref.gps(gps)) == (mag, baro, gps)
        fast.remember(imu.accel_frd_m_s2 if with_imu else None, imu.gyro_frd_rad_s if with_imu else None,
                      mag, baro, gps)
        assert vars(fast).keys() == vars(ref).keys()
        for name in ("_last_accel", "_last_gyro", "_last_mag", "_last_baro", "_last_gps"):
            assert getattr(fast, name) == getattr(ref, name), (k, name)


def _actuator_frames(rng, n):
    """Random HIL_ACTUATOR_CONTROLS frames (specials, truncated payloads) and some that are not one."""
    from pymavlink.dialects.v20 import common as mavlink
    mav = mavlink.MAVLink(None, 1, 1)
    specials = [math.nan, math.inf, -math.inf, -1.0, 2.0, 0.0, -0.0, 1.0, 1e-40]
    for k in range(n):
        controls = rng.uniform(-0.2, 1.2, 16).tolist()
        for i in rng.integers(0, 4, int(rng.integers(0, 3))):
            controls[i] = specials[int(rng.integers(len(specials)))]
        if rng.random() < 0.15:  # trailing zeros: MAVLink 2 truncates the payload into the controls
            controls = controls[:int(rng.integers(0, 4))] + [0.0] * (16 - 0)
            controls = controls[:16]
        mode = int(rng.choice([0, 1]))
        flags = int(rng.integers(0, 2**40)) if rng.random() < 0.8 else 0
        frame = mav.hil_actuator_controls_encode(int(rng.integers(0, 2**50)) if mode else 0, controls, mode,
                                                 flags).pack(mav)
        r = rng.random()
        if r < 0.05:
            frame = frame[:-1]
        elif r < 0.1:
            b = bytearray(frame)
            b[int(rng.integers(len(b)))] ^= 1 << int(rng.integers(8))
            frame = bytes(b)
        elif r < 0.12:
            frame = mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav)
        elif r < 0.14:
            frame = frame + frame
        yield frame


@pytest.mark.parametrize("model", ["rigid", "thesis"])
def test_compiled_period_decodes_holds_and_steps_like_the_references(model):
    rng = np.random.default_rng(8)
    codec = HilCodec(Home(), 0.9 * BRESCIANI.omega_max_rad_s)  # the codec's scale need not be the plant's limit
    ref = Plant(model, initial=InitialCondition(d_m=-20.0))
    fast = Plant(model, initial=InitialCondition(d_m=-20.0))
    assert fast.frame_lane
    failures = FailureInjector(30.0, 200.0)
    taken = 0
    for k, frame in enumerate(_actuator_frames(rng, 600)):
        if k % 100 == 50:  # a motor keeps a thrust fraction, then all are repaired
            from px4.failure import FailureRequest, FailureType, FailureUnit
            failures.apply(FailureRequest(FailureUnit.SYSTEM_MOTOR, FailureType.WRONG, int(rng.integers(0, 5)),
                                          float(rng.uniform(0.1, 0.9))))
        elif k % 100 == 90:
            failures.reset()
        n = int(rng.integers(1, 5))
        cmd = codec.rotor_command_from_frame(frame)
        got = fast.step_truth_frame(frame, codec.omega_max_rad_s, failures.thrust_array, n)
        if cmd is None:
            assert got is None
            assert fast.x == ref.x and fast.command == ref.command
            continue
        taken += 1
        ref.set_command(failures.rotor_command(cmd.rotor_omega_cmd_rad_s))
        want = ref.step_truth(n)
        assert got[0] == cmd.n_clipped
        assert fast.command == ref.command and fast.x == ref.x and fast.steps == ref.steps, k
        assert np.array_equal(got[1], want), k
        assert fast.take_impact_dv_down() == ref.take_impact_dv_down()
    assert 400 < taken < 600


def test_compiled_crc_is_mavlinks():
    from fastcrc.crc16 import mcrf4xx
    from sitl.fast_lockstep import crc_accumulate
    rng = np.random.default_rng(9)
    for _ in range(50):
        data = bytes(rng.integers(0, 256, int(rng.integers(0, 300))).astype(np.uint8))
        crc = 0xFFFF
        for b in data:
            crc = crc_accumulate(crc, b)
        assert crc == mcrf4xx(data)
