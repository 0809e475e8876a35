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
"""
from __future__ import annotations

from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from autopilot.clock import VehicleClock
from autopilot.battery import BatteryReading, battery_reading_from_mavlink
from autopilot.estimation.imu_health import ImuMonitor
from autopilot.estimation.interface import Estimator
from autopilot.estimation.samples import (HIL_SENSOR_ACCEL, HIL_SENSOR_GYRO, GpsSample, ImuSample,
                                          gps_sample_from_hil_gps, imu_sample_from_hil_sensor, normalised_quaternion,
                                          truth_sample_from_hil_state)
from autopilot.mavlink.faults import FaultCounter, InputFault
from autopilot.mavlink.link import Link

HIL_LOCKSTEP_FLAG = 1  # HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
LOCKSTEP_RESEND_US = 200_000  # lockstep: no sensor for this long -> resend the last actuator message
MAX_CHUNKS = 64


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
    """

    def __init__(self, link: Link, lockstep: bool, clock: VehicleClock, wall_us: Callable[[], int],
                 estimator: Estimator, faults: FaultCounter) -> None:
        self.link = link
        self.lockstep = lockstep
        self.clock = clock
        self._wall_us = wall_us
        self.estimator = estimator
        self.faults = faults
        self.sensor_steps = 0
        self.plant_step_us: int | None = None  # lockstep: time step between HIL_SENSOR samples
        self.last_imu_fields: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], float] | None = None
        self.last_gps: GpsSample | None = None
        self.last_imu: ImuSample | None = None
        self.lockstep_resends = 0
        self._sensor_time_raw_us = 0  # echoed in the lockstep answer
        self._last_actuator_msg = None
        self._last_sensor_wall_us: int | None = None
        self._last_resend_wall_us = 0
        self.imu_monitor = ImuMonitor()
        self.on_battery: Callable[[BatteryReading], None] = lambda reading: None
        self.on_command_ack: Callable[[object], None] = lambda msg: None
        self._handlers = {"HIL_STATE_QUATERNION": self._on_hil_state, "HIL_GPS": self._on_hil_gps,
                          "BATTERY_STATUS": self._on_battery_status,
                          "COMMAND_ACK": lambda msg: self.on_command_ack(msg)}

    def set_estimator(self, estimator: Estimator) -> None:
        self.estimator = estimator

    def fileno(self) -> int:
        return self.link.fileno()

    # ---- input --------------------------------------------------------------------------------
    def poll(self, step: Callable[[], None], max_chunks: int = MAX_CHUNKS) -> int:
        """Read plant messages; in lockstep call `step()` (the control step, which sends the
        answer) once per HIL_SENSOR. Returns the steps run."""
        link = self.link
        steps = 0
        before = link.counters.bad_frames
        for msg in link.poll(max_chunks):
            mtype = msg.get_type()
            if mtype == "HIL_SENSOR":
                self._on_hil_sensor(msg)
                if self.lockstep:
                    step()
                    steps += 1
            elif mtype in self._handlers:
                self._handlers[mtype](msg)
            elif mtype.startswith("UNKNOWN_"):
                self.faults.record(InputFault.UNKNOWN_MESSAGE)
        self.faults.record(InputFault.BAD_FRAME, n=link.counters.bad_frames - before)
        return steps

    def _vehicle_time_us(self, time_usec: int) -> int:
        return self.clock.on_sensor(int(time_usec), self._wall_us())

    def _on_hil_state(self, msg) -> None:
        t = self._vehicle_time_us(msg.time_usec)
        _, _, normalised = normalised_quaternion(msg.attitude_quaternion)
        sample = truth_sample_from_hil_state(msg, t)
        rejection = self.estimator.on_truth(sample)
        if rejection is not None:
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, rejection.value)
        elif normalised:
            self.faults.record(InputFault.SANITISED_PLANT_SAMPLE)

    def _on_hil_gps(self, msg) -> None:
        sample = gps_sample_from_hil_gps(msg, self.clock.sample_time_us(int(msg.time_usec), self._wall_us()))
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

    def _on_hil_sensor(self, msg) -> bool:
        raw = int(msg.time_usec)
        if raw > self._sensor_time_raw_us:  # the plant's lockstep step (a restart goes backwards)
            self.plant_step_us = raw - self._sensor_time_raw_us
        self._sensor_time_raw_us = raw
        t = self._vehicle_time_us(raw)
        sample = imu_sample_from_hil_sensor(msg, t)
        fields = int(msg.fields_updated)
        accel_ok = fields & HIL_SENSOR_ACCEL == HIL_SENSOR_ACCEL
        gyro_ok = fields & HIL_SENSOR_GYRO == HIL_SENSOR_GYRO
        self.imu_monitor.update(accel_ok, sample.accel_frd_m_s2, gyro_ok, sample.gyro_frd_rad_s)
        self._last_sensor_wall_us = self._wall_us()
        if not (accel_ok and gyro_ok):
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, "HIL_SENSOR without accel or gyro")
            return False
        rejection = self.estimator.on_imu(sample)
        if rejection is not None:
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, rejection.value)
            return False
        self.last_imu = sample
        self.last_imu_fields = (sample.accel_frd_m_s2, sample.gyro_frd_rad_s,
                                (float(msg.xmag), float(msg.ymag), float(msg.zmag)), float(msg.pressure_alt))
        self.sensor_steps += 1
        return True

    # ---- output -------------------------------------------------------------------------------
    def send_actuators(self, controls, armed: bool, now_us: int) -> None:
        """HIL_ACTUATOR_CONTROLS with `controls` (4 values in [0, 1]); in lockstep stamped with the
        last sensor's own time, else with vehicle time `now_us`."""
        mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        time_us = self._sensor_time_raw_us if self.lockstep else now_us
        msg = mavlink.MAVLink_hil_actuator_controls_message(
            int(time_us), [float(c) for c in controls] + [0.0] * 12, mode, HIL_LOCKSTEP_FLAG if self.lockstep else 0)
        self._last_actuator_msg = msg
        self.link.send(msg)

    def send(self, msg) -> None:
        self.link.send(msg)

    def keepalive(self) -> None:
        """Lockstep: resend the last HIL_ACTUATOR_CONTROLS after LOCKSTEP_RESEND_US of silence."""
        if not self.lockstep or self._last_actuator_msg is None or self._last_sensor_wall_us is None:
            return
        wall = self._wall_us()
        if (wall - self._last_sensor_wall_us > LOCKSTEP_RESEND_US
                and wall - self._last_resend_wall_us > LOCKSTEP_RESEND_US):
            self._last_resend_wall_us = wall
            self.lockstep_resends += 1
            self.link.send(self._last_actuator_msg)

    def close(self) -> None:
        self.link.close()
