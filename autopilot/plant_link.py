"""The plant link: HIL messages in and out (docs/mavlink.md, "Lockstep and real time").

In: HIL_SENSOR, HIL_GPS and HIL_STATE_QUATERNION are decoded into typed samples (SI units,
vehicle time from the `VehicleClock`) and handed to the estimator; rejected samples are counted.
Every HIL_SENSOR also goes to the IMU monitor (a HIL_SENSOR without its accel or gyro group, a
failed sensor, is not given to the estimator); BATTERY_STATUS goes to the battery monitor and
COMMAND_ACK to the failure-injection relay (`on_battery`, `on_command_ack`).
Out: HIL_ACTUATOR_CONTROLS (`controls[0..3]` = rotor commands 0..1, `flags` = lockstep bit in
lockstep) and the 1 Hz HEARTBEAT.

Lockstep: every HIL_SENSOR runs one control step (the `step` callback) and is answered by exactly
one HIL_ACTUATOR_CONTROLS carrying the sample's own `time_usec`; a sample the estimator rejected is
counted and the step runs on the estimate it kept, so the loop keeps its rate. A lost datagram would stall lockstep for ever, so after
`LOCKSTEP_RESEND_US` of wall time without a sensor message the last HIL_ACTUATOR_CONTROLS is sent
again (`keepalive`).

Fast path (`fast=True`, default; docs/timing.md, "Lockstep speed"): on a datagram transport the
link's datagrams are read here, and one that is exactly a valid unsigned HIL_SENSOR, HIL_GPS or
HIL_STATE_QUATERNION frame is decoded by `px4.hil_frames` straight into the typed sample;
HIL_ACTUATOR_CONTROLS is packed by `actuator_frame` (one struct and one CRC pass, the bytes of
`px4.hil_frames`), with the link's own sequence counter. Every other
datagram is parsed by the link's pymavlink parser under the `Link.poll` rules (one datagram at a
time, bad and truncated frames counted). `fast=False` is the readable reference: `Link.poll` and
`Link.send` with pymavlink messages throughout; the two give the same samples and the same bytes
(tests/autopilot/test_plant_link_fast.py). The plant link is never signed, so this stays apart from
the GCS links' `Link` class.
(About 340 lines: the readable pymavlink path and the fast frame path side by side, so
that each fast handler sits next to the reference it must equal.)
"""
from __future__ import annotations

import struct
from typing import Callable

from fastcrc.crc16 import mcrf4xx
from pymavlink.dialects.v20 import common as mavlink

from autopilot.clock import VehicleClock
from autopilot.battery import BatteryReading, battery_reading_from_mavlink
from autopilot.estimation.imu_health import ImuMonitor
from autopilot.estimation.interface import Estimator
from autopilot.estimation.samples import (HIL_SENSOR_ACCEL, HIL_SENSOR_GYRO, GpsSample, ImuSample,
                                          gps_sample_from_hil_gps, gps_sample_from_hil_gps_values,
                                          imu_sample_from_hil_sensor, imu_sample_from_hil_sensor_values,
                                          normalised_quaternion, truth_sample_from_hil_state,
                                          truth_sample_from_hil_state_values)
from autopilot.mavlink.faults import FaultCounter, InputFault
from autopilot.mavlink.link import Link
from px4 import hil_frames

HIL_LOCKSTEP_FLAG = 1  # HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
LOCKSTEP_RESEND_US = 200_000  # lockstep: no sensor for this long -> resend the last actuator message
MAX_CHUNKS = 64
MODE_ARMED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
MODE_DISARMED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
UNUSED_CONTROLS = (0.0,) * 12

# HIL_ACTUATOR_CONTROLS as one struct: the MAVLink 2 header, the payload (time_usec, flags,
# controls[0..3], controls[4..15] = 0.0 as 48 zero bytes, mode) and the message's crc_extra byte,
# which the CRC covers last and the CRC then replaces (`actuator_frame`).
_ACTUATORS = hil_frames.HIL_ACTUATOR_CONTROLS
if _ACTUATORS.payload.format != "<QQ16fB":
    raise ImportError(f"HIL_ACTUATOR_CONTROLS layout changed: {_ACTUATORS.payload.format}")
_ACTUATOR_FRAME = struct.Struct("<BBBBBBBHB" + "QQ4f48xB" + "B")
_STX, _LEN = hil_frames.STX_V2, _ACTUATORS.size  # the payload is never truncated (below)
_ID_LO, _ID_HI, _CRC_EXTRA = _ACTUATORS.msg_id & 0xFFFF, _ACTUATORS.msg_id >> 16, _ACTUATORS.crc_extra


def actuator_frame(seq: int, sysid: int, compid: int, time_us: int, flags: int, controls: tuple[float, ...],
                   mode: int) -> bytes:
    """The HIL_ACTUATOR_CONTROLS frame `hil_frames.HIL_ACTUATOR_CONTROLS.pack` builds for the four
    `controls` (the other twelve 0.0), in one struct and one CRC pass. The payload's last byte is
    `mode`: MAVLink 2 drops trailing zero bytes, so a mode of 0 (never sent here) takes the generic
    packer (tests/autopilot/test_plant_link_fast.py compares the two)."""
    if not mode:
        return _ACTUATORS.pack(seq, sysid, compid, time_us, flags, *controls, *UNUSED_CONTROLS, mode)
    c0, c1, c2, c3 = controls
    body = _ACTUATOR_FRAME.pack(_STX, _LEN, 0, 0, seq & 0xFF, sysid, compid, _ID_LO, _ID_HI, time_us, flags,
                                c0, c1, c2, c3, mode, _CRC_EXTRA)
    return body[:-1] + mcrf4xx(body[1:]).to_bytes(2, "little")


class PlantLink:
    """HIL traffic of one plant link (module docstring).

    Parameters
    ----------
    link : the MAVLink link to the plant
    lockstep : run one control step per HIL_SENSOR and answer each one
    clock : vehicle time
    wall_us : the wall clock [µs] (monotonic)
    estimator : the estimator the samples go to (`set_estimator` replaces it)
    faults : the vehicle's bad-input counter
    fast : the `px4.hil_frames` fast path (module docstring); False: pymavlink throughout
    """

    def __init__(self, link: Link, lockstep: bool, clock: VehicleClock, wall_us: Callable[[], int],
                 estimator: Estimator, faults: FaultCounter, fast: bool = True) -> None:
        self.link = link
        self.fast = fast and not link.transport.stream
        self.lockstep = lockstep
        self.clock = clock
        self._wall_us = wall_us
        self.estimator = estimator
        self.faults = faults
        self.sensor_steps = 0
        self.samples_in = 0  # samples handed to the estimator (its health can only change then)
        self.plant_step_us: int | None = None  # lockstep: time step between HIL_SENSOR samples
        self.last_imu_fields: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], float] | None = None
        self.last_gps: GpsSample | None = None
        self.last_imu: ImuSample | None = None
        self.lockstep_resends = 0
        self._sensor_time_raw_us = 0  # echoed in the lockstep answer
        self._last_actuator: tuple[int, tuple[float, ...], int, int] | None = None  # time, controls, mode, flags
        self._last_sensor_wall_us: int | None = None
        self._last_resend_wall_us = 0
        self.imu_monitor = ImuMonitor()
        self.on_battery: Callable[[BatteryReading], None] = lambda reading: None
        self.on_command_ack: Callable[[object], None] = lambda msg: None
        self._handlers = {"HIL_STATE_QUATERNION": self._on_hil_state, "HIL_GPS": self._on_hil_gps,
                          "BATTERY_STATUS": self._on_battery_status,
                          "COMMAND_ACK": lambda msg: self.on_command_ack(msg)}
        # the fast path's hot frames; anything else (BATTERY_STATUS, COMMAND_ACK, ...) goes through pymavlink
        self._frame_handlers = {
            hil_frames.HIL_SENSOR.msg_id: (hil_frames.HIL_SENSOR.unpack, self._on_hil_sensor_values),
            hil_frames.HIL_GPS.msg_id: (hil_frames.HIL_GPS.unpack, self._on_hil_gps_values),
            hil_frames.HIL_STATE_QUATERNION.msg_id: (hil_frames.HIL_STATE_QUATERNION.unpack, self._on_hil_state_values),
        }

    def set_estimator(self, estimator: Estimator) -> None:
        self.estimator = estimator
        self.samples_in += 1  # a new estimator: a new health

    def fileno(self) -> int:
        return self.link.fileno()

    # ---- input --------------------------------------------------------------------------------
    def poll(self, step: Callable[[], None], max_chunks: int = MAX_CHUNKS) -> int:
        """Read plant messages; in lockstep call `step()` (the control step, which sends the
        answer) once per HIL_SENSOR. Returns the steps run."""
        counters = self.link.counters
        before = counters.bad_frames
        if self.fast:
            steps = self._poll_datagrams(step, max_chunks)
        else:
            steps = sum(self._on_message(msg, step) for msg in self.link.poll(max_chunks))
        bad = counters.bad_frames - before
        if bad > 0:  # (`record` ignores n <= 0)
            self.faults.record(InputFault.BAD_FRAME, n=bad)
        return steps

    def _on_message(self, msg, step: Callable[[], None]) -> int:
        """One pymavlink message; in lockstep a HIL_SENSOR runs the step. Returns the steps run."""
        mtype = msg.get_type()
        if mtype == "HIL_SENSOR":
            self._on_hil_sensor(msg)
            if self.lockstep:
                step()
                return 1
        elif mtype in self._handlers:
            self._handlers[mtype](msg)
        elif mtype.startswith("UNKNOWN_"):
            self.faults.record(InputFault.UNKNOWN_MESSAGE)
        return 0

    def _poll_datagrams(self, step: Callable[[], None], max_chunks: int) -> int:
        """The fast path's read loop: each datagram handled as it is read, a hot frame decoded
        here (in lockstep a HIL_SENSOR steps at once), any other datagram through pymavlink."""
        link = self.link
        transport, counters, handlers = link.transport, link.counters, self._frame_handlers
        steps = 0
        adopt = getattr(transport, "follow_sender", True)
        read = transport.read
        for _ in range(max_chunks):
            try:
                data = read()
            except OSError:
                counters.bad_frames += 1
                break
            if data is None:
                break
            if not data:
                continue
            counters.bytes_in += len(data)
            entry = handlers.get(hil_frames.frame_msg_id(data))
            values = entry[0](data) if entry is not None else None
            if values is None:
                for msg in self._parse_datagram(data):
                    steps += self._on_message(msg, step)
                continue
            counters.frames_in += 1
            if adopt:  # until a partner is adopted (then `adopt_sender` does nothing)
                transport.adopt_sender()
                adopt = getattr(transport, "follow_sender", True)
            if entry[1](values) and self.lockstep:
                step()
                steps += 1
                break  # the answer is out; the plant sends nothing more before it has it
        return steps

    def _parse_datagram(self, data: bytes) -> list:
        """One datagram through the link's pymavlink parser, as `Link.poll` parses it: the parser
        reset first, bad data and a truncated frame at the end counted as bad frames."""
        link = self.link
        parser, counters = link.parser, link.counters
        parser.buf, parser.buf_index = bytearray(), 0
        parser.expected_length, parser.have_prefix_error = mavlink.HEADER_LEN_V1 + 2, False
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises on some malformed payloads even when robust
            counters.bad_frames += 1
            return []
        out = []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                counters.bad_frames += 1
            else:
                counters.frames_in += 1
                out.append(m)
                if not m.get_type().startswith("UNKNOWN_"):
                    link.transport.adopt_sender()
        if parser.buf_len() > 0:
            counters.bad_frames += 1  # truncated frame at the end of the datagram
        return out

    def _vehicle_time_us(self, time_usec: int) -> int:
        return self.clock.on_sensor(int(time_usec), self._wall_us())

    # the readable path: pymavlink message objects
    def _on_hil_state(self, msg) -> None:
        t = self._vehicle_time_us(msg.time_usec)
        self._use_truth(truth_sample_from_hil_state(msg, t), msg.attitude_quaternion)

    def _on_hil_gps(self, msg) -> None:
        self._use_gps(gps_sample_from_hil_gps(msg, self.clock.sample_time_us(int(msg.time_usec), self._wall_us())))

    def _on_hil_sensor(self, msg) -> bool:
        t = self._sensor_time(int(msg.time_usec))
        return self._use_imu(imu_sample_from_hil_sensor(msg, t), int(msg.fields_updated),
                             (float(msg.xmag), float(msg.ymag), float(msg.zmag)), float(msg.pressure_alt))

    # the fast path: `px4.hil_frames` payload tuples (wire order); True: a HIL_SENSOR was used
    def _on_hil_state_values(self, v: tuple) -> bool:
        self._use_truth(truth_sample_from_hil_state_values(v, self._vehicle_time_us(v[0])), v[1:5])
        return False

    def _on_hil_gps_values(self, v: tuple) -> bool:
        self._use_gps(gps_sample_from_hil_gps_values(v, self.clock.sample_time_us(v[0], self._wall_us())))
        return False

    def _on_hil_sensor_values(self, v: tuple) -> bool:
        wall = self._wall_us()  # one wall reading serves the clock and the keepalive's silence timer
        self._use_imu(imu_sample_from_hil_sensor_values(v, self._sensor_time(v[0], wall)), v[14], (v[7], v[8], v[9]),
                      v[12], wall)
        return True

    # shared by both paths
    def _use_truth(self, sample, quaternion) -> None:
        self.samples_in += 1
        _, _, normalised = normalised_quaternion(quaternion)
        rejection = self.estimator.on_truth(sample)
        if rejection is not None:
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, rejection.value)
        elif normalised:
            self.faults.record(InputFault.SANITISED_PLANT_SAMPLE)

    def _use_gps(self, sample: GpsSample) -> None:
        self.samples_in += 1
        self.last_gps = sample
        rejection = self.estimator.on_gps(sample)
        if rejection is not None:
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, rejection.value)

    def _on_battery_status(self, msg) -> None:
        reading = battery_reading_from_mavlink(msg, self.clock.now(self._wall_us()))
        if reading is None:
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, "battery without a voltage")
            return
        self.on_battery(reading)

    def _sensor_time(self, raw: int, wall_us: int | None = None) -> int:
        """The vehicle time of a HIL_SENSOR stamped `raw` arriving at `wall_us` (None: read the
        wall clock now), and the plant's lockstep step."""
        if raw > self._sensor_time_raw_us:  # the plant's lockstep step (a restart goes backwards)
            self.plant_step_us = raw - self._sensor_time_raw_us
        self._sensor_time_raw_us = raw
        return self.clock.on_sensor(int(raw), self._wall_us() if wall_us is None else wall_us)

    def _use_imu(self, sample: ImuSample, fields: int, mag_gauss: tuple[float, float, float],
                 pressure_alt_m: float, wall_us: int | None = None) -> bool:
        """One HIL_SENSOR: the IMU monitor sees it; the estimator only when accel and gyro are
        both flagged (a failed sensor's plant clears its bits, docs/safety.md). `wall_us`: the
        sample's arrival (the fast path reads the wall clock once per sample; None: read it now)."""
        self.samples_in += 1
        accel_ok = fields & HIL_SENSOR_ACCEL == HIL_SENSOR_ACCEL
        gyro_ok = fields & HIL_SENSOR_GYRO == HIL_SENSOR_GYRO
        self.imu_monitor.update(accel_ok, sample.accel_frd_m_s2, gyro_ok, sample.gyro_frd_rad_s)
        self._last_sensor_wall_us = self._wall_us() if wall_us is None else wall_us
        if not (accel_ok and gyro_ok):
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, "HIL_SENSOR without accel or gyro")
            return False
        rejection = self.estimator.on_imu(sample)
        if rejection is not None:
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, rejection.value)
            return False
        self.last_imu = sample
        self.last_imu_fields = (sample.accel_frd_m_s2, sample.gyro_frd_rad_s, mag_gauss, pressure_alt_m)
        self.sensor_steps += 1
        return True

    # ---- output -------------------------------------------------------------------------------
    def send_actuators(self, controls, armed: bool, now_us: int) -> None:
        """HIL_ACTUATOR_CONTROLS with `controls` (4 values in [0, 1]); in lockstep stamped with the
        last sensor's own time, else with vehicle time `now_us`."""
        lockstep = self.lockstep
        c0, c1, c2, c3 = controls
        time_us = int(self._sensor_time_raw_us if lockstep else now_us)
        values = (float(c0), float(c1), float(c2), float(c3))
        mode, flags = MODE_ARMED if armed else MODE_DISARMED, HIL_LOCKSTEP_FLAG if lockstep else 0
        self._last_actuator = (time_us, values, mode, flags)
        self._send_actuator(time_us, values, mode, flags)

    def _send_actuator(self, time_us: int, controls: tuple[float, ...], mode: int, flags: int) -> None:
        link = self.link
        if not self.fast:
            link.send(mavlink.MAVLink_hil_actuator_controls_message(time_us, list(controls) + [0.0] * 12, mode, flags))
            return
        encoder = link.encoder
        seq = encoder.seq  # the link's own counter, advanced as `Link.send` does
        data = actuator_frame(seq, link.sysid, link.compid, time_us, flags, controls, mode)
        encoder.seq = (seq + 1) % 256
        try:
            link.transport.write(data)
            link.counters.frames_out += 1
        except OSError:
            link.counters.send_errors += 1

    def send(self, msg) -> None:
        self.link.send(msg)

    def keepalive(self) -> None:
        """Lockstep: resend the last HIL_ACTUATOR_CONTROLS after LOCKSTEP_RESEND_US of silence."""
        if not self.lockstep or self._last_actuator is None or self._last_sensor_wall_us is None:
            return
        wall = self._wall_us()
        if (wall - self._last_sensor_wall_us > LOCKSTEP_RESEND_US
                and wall - self._last_resend_wall_us > LOCKSTEP_RESEND_US):
            self._last_resend_wall_us = wall
            self.lockstep_resends += 1
            self._send_actuator(*self._last_actuator)

    def close(self) -> None:
        self.link.close()
