"""The plant link's fast path (`px4.hil_frames`) against its reference (`PlantLink(fast=False)`:
`Link.poll` and pymavlink messages): the same samples reach the estimator, the same steps run,
the same frames and faults are counted, and the same HIL_ACTUATOR_CONTROLS bytes go out, on a
random datagram stream with garbage, truncated and corrupt frames, two frames in one datagram and
other messages in it. Samples are compared by `repr` (exact floats; NaN equal to NaN)."""
import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.clock import LockstepClock
from autopilot.estimation.samples import (SampleRejection, gps_sample_from_hil_gps, gps_sample_from_hil_gps_values,
                                          imu_sample_from_hil_sensor, imu_sample_from_hil_sensor_values,
                                          truth_sample_from_hil_state, truth_sample_from_hil_state_values)
from autopilot.mavlink.faults import FaultCounter
from autopilot.mavlink.link import Link, LinkMode
from autopilot.plant_link import (HIL_LOCKSTEP_FLAG, LOCKSTEP_RESEND_US, MODE_ARMED, MODE_DISARMED, UNUSED_CONTROLS,
                                  PlantLink, actuator_frame)
from px4 import hil_frames
from tests.autopilot.in_memory import MemoryTransport


class RecordingEstimator:
    """Keeps every sample it is given; refuses the ones with a NaN first accelerometer axis."""

    def __init__(self):
        self.seen = []

    def on_imu(self, s):
        self.seen.append(("imu", s))
        return SampleRejection.NON_FINITE if math.isnan(s.accel_frd_m_s2[0]) else None

    def on_gps(self, s):
        self.seen.append(("gps", s))

    def on_truth(self, s):
        self.seen.append(("truth", s))


def _datagrams(rng, n):
    mav = mavlink.MAVLink(None, 1, 25)
    out, t = [], 0
    for _ in range(n):
        t += int(rng.integers(1, 9000))
        f = rng.normal(0.0, 5.0, 13).tolist()
        if rng.random() < 0.05:
            f[0] = math.nan
        kind = rng.random()
        if kind < 0.45:
            msg = mav.hil_sensor_encode(t, *f, int(rng.choice([0x3F, 0x1FF, 0x1BFF, 0x1FFF])), 0)
        elif kind < 0.6:
            msg = mav.hil_gps_encode(t, int(rng.integers(0, 4)), *rng.integers(-10**9, 10**9, 3).tolist(),
                                     *rng.integers(0, 65536, 3).tolist(), *rng.integers(-32768, 32768, 3).tolist(),
                                     int(rng.integers(0, 65536)), int(rng.integers(0, 30)), 0, 0)
        elif kind < 0.75:
            q = rng.normal(0.0, 1.0, 4)
            msg = mav.hil_state_quaternion_encode(t, (q / np.linalg.norm(q) * rng.choice([1.0, 1.01])).tolist(),
                                                  *f[:3], *rng.integers(-10**9, 10**9, 3).tolist(),
                                                  *rng.integers(-32768, 32768, 3).tolist(), 0, 0,
                                                  *rng.integers(-32768, 32768, 3).tolist())
        elif kind < 0.8:
            msg = mav.heartbeat_encode(2, 12, 0, 0, 4)
        else:
            msg = None
        if msg is not None:
            data = msg.pack(mav)
            mav.seq = (mav.seq + 1) % 256
            if rng.random() < 0.1:  # damaged: truncated, corrupt, or two frames in one datagram
                data = [data[:-3], data[:12] + bytes([data[12] ^ 0xFF]) + data[13:], data + data][int(rng.integers(3))]
        else:
            data = bytes(rng.integers(0, 256, int(rng.integers(0, 80)), dtype=np.uint8))
        out.append(data)
    return out


def _run(fast, datagrams, controls):
    transport = MemoryTransport()
    link = Link("plant", LinkMode.PLANT, transport, 1, 1)
    clock = LockstepClock(0, 10**9)
    estimator = RecordingEstimator()
    faults = FaultCounter()
    plant = PlantLink(link, True, clock, lambda: 0, estimator, faults, fast=fast)
    steps = []
    it = iter(controls)

    def step():
        steps.append(plant.sensor_steps)
        plant.send_actuators(next(it), armed=len(steps) % 2 == 0, now_us=0)

    transport.inbox.extend(datagrams)
    for _ in range(len(datagrams) + 1):
        plant.poll(step)
    plant.keepalive()
    return estimator.seen, steps, transport.sent, vars(link.counters), sorted((k.name, v) for k, v in faults.counts.items()), plant.last_imu_fields


def test_fast_plant_link_equals_the_reference():
    rng = np.random.default_rng(5)
    datagrams = _datagrams(rng, 1500)
    controls = [rng.uniform(-0.1, 1.1, 4).tolist() for _ in range(1500)]
    ref, fast = _run(False, datagrams, controls), _run(True, datagrams, controls)
    seen, steps, sent = ref[0], ref[1], ref[2]
    assert len([k for k, _ in seen if k == "imu"]) > 500 and len(sent) == len(steps) > 500
    for r, f in zip(ref, fast):
        assert repr(f) == repr(r)  # repr: exact floats, and NaN equal to NaN


def test_value_decoders_equal_the_message_decoders():
    rng = np.random.default_rng(6)
    parser = mavlink.MAVLink(None, 0, 0)
    parser.robust_parsing = True
    layouts = {"HIL_SENSOR": (hil_frames.HIL_SENSOR, imu_sample_from_hil_sensor, imu_sample_from_hil_sensor_values),
               "HIL_GPS": (hil_frames.HIL_GPS, gps_sample_from_hil_gps, gps_sample_from_hil_gps_values),
               "HIL_STATE_QUATERNION": (hil_frames.HIL_STATE_QUATERNION, truth_sample_from_hil_state,
                                        truth_sample_from_hil_state_values)}
    checked = 0
    for data in _datagrams(rng, 800):
        try:
            msgs = parser.parse_buffer(data) or []
        except mavlink.MAVError:
            msgs = []
        parser.buf, parser.buf_index, parser.expected_length = bytearray(), 0, mavlink.HEADER_LEN_V1 + 2
        for msg in msgs:
            entry = layouts.get(msg.get_type())
            if entry is None or len(msgs) != 1:
                continue
            layout, by_message, by_values = entry
            values = layout.unpack(data)
            assert repr(by_values(values, 77)) == repr(by_message(msg, 77))
            checked += 1
    assert checked > 400


def _generic_actuator_frame(seq, sysid, compid, time_us, flags, controls, mode):
    """HIL_ACTUATOR_CONTROLS as `px4.hil_frames` packs any frame (the fast path's packer before
    `actuator_frame`)."""
    return hil_frames.HIL_ACTUATOR_CONTROLS.pack(seq, sysid, compid, time_us, flags, *controls, *UNUSED_CONTROLS, mode)


def test_actuator_frames_are_the_generic_packers_and_pymavlinks_bytes():
    """`actuator_frame` against the generic packer and pymavlink, on random commands (in and out
    of [0, 1], float32 rounding, tiny, NaN, infinities, -0.0, numpy scalars, ints), sequence
    numbers, ids, times, flags and modes (0 included: the truncated payload)."""
    rng = np.random.default_rng(8)
    specials = [math.nan, math.inf, -math.inf, -0.0, 0.0, 1.0, 1e-45, 3.4e38, 0.1, 2.0 / 3.0]
    for i in range(3000):
        kind = i % 4
        if kind == 0:
            controls = tuple(rng.uniform(-0.1, 1.1, 4).tolist())
        elif kind == 1:
            controls = tuple(specials[int(j)] for j in rng.integers(0, len(specials), 4))
        elif kind == 2:
            controls = tuple(np.float32(v) if j % 2 else np.float64(v) for j, v in enumerate(rng.normal(0.5, 0.3, 4)))
        else:
            controls = tuple(int(v) for v in rng.integers(-2, 3, 4))
        seq, sysid, compid = int(rng.integers(0, 256)), int(rng.integers(0, 256)), int(rng.integers(0, 256))
        pick = lambda options: options[int(rng.integers(len(options)))]  # noqa: E731 (exact ints, not numpy's floats)
        time_us = pick([0, 1, 2**63 - 1, 2**64 - 1, int(rng.integers(0, 2**62))])
        flags = pick([0, HIL_LOCKSTEP_FLAG, 2**64 - 1])
        mode = pick([MODE_ARMED, MODE_DISARMED, 0, 255, int(rng.integers(0, 256))])
        frame = actuator_frame(seq, sysid, compid, time_us, flags, controls, mode)
        assert frame == _generic_actuator_frame(seq, sysid, compid, time_us, flags, controls, mode)
        enc = mavlink.MAVLink(None, sysid, compid)
        enc.seq = seq
        msg = mavlink.MAVLink_hil_actuator_controls_message(time_us, [float(c) for c in controls] + [0.0] * 12, mode,
                                                            flags)
        assert frame == msg.pack(enc)


def test_the_link_sends_the_same_actuator_frames_as_before_and_resends_the_last():
    """`send_actuators` (lockstep and real time) and the keep-alive resend: frame for frame what
    the generic packer gives with the link's sequence counter, the last one sent again."""
    rng = np.random.default_rng(9)
    for lockstep in (True, False):
        transport, wall = MemoryTransport(), [0]
        link = Link("plant", LinkMode.PLANT, transport, 1, 1)
        plant = PlantLink(link, lockstep, LockstepClock(0, 10**9), lambda: wall[0], RecordingEstimator(),
                          FaultCounter())
        plant._on_hil_sensor_values((123_456, *([0.0] * 13), 0x1FFF, 0))  # a sensor time to echo
        expected = []
        for i in range(600):
            controls = rng.uniform(-0.1, 1.1, 4).tolist()
            armed, now_us = bool(rng.random() < 0.5), int(rng.integers(0, 2**40))
            plant.send_actuators(controls, armed, now_us)
            expected.append(_generic_actuator_frame(i % 256, 1, 1, 123_456 if lockstep else now_us,
                                                    HIL_LOCKSTEP_FLAG if lockstep else 0, controls,
                                                    MODE_ARMED if armed else MODE_DISARMED))
        wall[0] = LOCKSTEP_RESEND_US + 1
        plant.keepalive()
        if lockstep:
            expected.append(_generic_actuator_frame(600 % 256, 1, 1, 123_456, HIL_LOCKSTEP_FLAG, controls,
                                                    MODE_ARMED if armed else MODE_DISARMED))
        assert transport.sent == expected
