"""The plant's HIL codec fast path (`px4.hil_frames`) against its pymavlink reference
(`HilCodec(fast=False)`): the same bytes for random samples, the same decoded rotor commands for
random actuator frames (NaN, infinities and out-of-range controls included), and the sequence
number advancing once per frame."""
import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from quadrotor.airframe import BRESCIANI
from sitl.hil_bridge import HilCodec
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.sampler import SampleRates, Sampler
from sitl.sensors import REALISTIC, GpsSample, Home, SensorSuite

HOME = Home()


def _codecs():
    return (HilCodec(HOME, BRESCIANI.omega_max_rad_s, 3, 42, fast=False),
            HilCodec(HOME, BRESCIANI.omega_max_rad_s, 3, 42, fast=True))


def test_sampled_flight_gives_the_same_datagrams_as_the_reference_codec():
    streams = []
    for fast in (False, True):
        plant = Plant("rigid", initial=InitialCondition(d_m=-5.0, phi_rad=0.2, vn_m_s=3.0))
        sensors = SensorSuite(REALISTIC, seed=4)
        codec = HilCodec(HOME, BRESCIANI.omega_max_rad_s, fast=fast)
        sampler = Sampler(plant, sensors, codec, SampleRates(), imu_every_sample=True)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(300):
            out += sampler.messages()
            plant.advance(rng.uniform(200.0, 600.0, 4).tolist(), 4)
        streams.append(out)
    ref, fast = streams
    assert len(ref) > 600 and fast == ref
    seqs = [mavlink.MAVLink(None, 0, 0).parse_buffer(d)[0].get_seq() for d in fast[:300]]
    assert seqs == [k % 256 for k in range(300)]


def test_random_gps_and_truth_values_pack_identically():
    rng = np.random.default_rng(1)
    ref, fast = _codecs()
    plant = Plant("rigid", initial=InitialCondition(d_m=-3.0))
    for _ in range(300):
        vel = tuple(rng.normal(0.0, 10.0, 3) * rng.choice([0.0, 0.001, 1.0]))
        gps = GpsSample(int(rng.integers(0, 2**40)), float(rng.uniform(-90, 90)), float(rng.uniform(-180, 180)),
                        float(rng.normal(400, 300)), vel, float(rng.uniform(0.01, 700)), float(rng.uniform(0.01, 700)),
                        int(rng.integers(0, 7)), int(rng.integers(0, 30)))
        assert fast.hil_gps(gps) == ref.hil_gps(gps)
        plant.x[0:6] = rng.normal(0.0, 50.0, 6).tolist()
        truth = plant.truth()
        assert fast.hil_state_quaternion(truth, truth.specific_force_frd_m_s2) == \
            ref.hil_state_quaternion(truth, truth.specific_force_frd_m_s2)


def test_actuator_frames_decode_like_the_reference():
    rng = np.random.default_rng(2)
    ref, fast = _codecs()
    mav = mavlink.MAVLink(None, 1, 1)
    specials = [math.nan, math.inf, -math.inf, -1.0, 2.0, 0.0, 1.0]
    for k in range(400):
        controls = rng.uniform(-0.2, 1.2, 16).tolist()
        for i in rng.integers(0, 4, int(rng.integers(0, 3))):
            controls[i] = specials[int(rng.integers(len(specials)))]
        frame = mav.hil_actuator_controls_encode(int(rng.integers(0, 2**50)), controls, int(rng.integers(0, 256)),
                                                 int(rng.integers(0, 2**40))).pack(mav)
        [msg] = ref.parse(frame)
        a, b = ref.rotor_command(msg), fast.rotor_command_from_frame(frame)
        assert b is not None and (a.time_usec, a.n_clipped, a.flags, a.mode) == (b.time_usec, b.n_clipped, b.flags, b.mode)
        assert np.array_equal(a.rotor_omega_cmd_rad_s, b.rotor_omega_cmd_rad_s, equal_nan=True)
    heartbeat = mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav)
    for other in (heartbeat, frame[:-1], b"", b"\xfd" * 40):
        assert fast.rotor_command_from_frame(other) is None
    assert ref.rotor_command_from_frame(frame) is None  # the reference codec never takes the fast path
