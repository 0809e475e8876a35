"""What the plant sends when: sensor rate gates and the per-sample message bundle.

A `RateGate` fires at multiples of its period in simulated time (integer µs, no drift). The
`Sampler` reads the plant truth once per sample and packs, in this order, HIL_STATE_QUATERNION
(when due, and unless `ground_truth=False`), HIL_GPS (when one is delivered) and HIL_SENSOR last:
the autopilot steps on HIL_SENSOR, so everything it needs has arrived before it.

GPS latency: a solution is computed at each GPS instant t_k from the truth at t_k and delivered
with the first sample at or after t_k + `GpsNoise.latency_s`, stamped with its delivery time (so
the HIL_GPS at time t carries the solution of t - latency, as a real receiver's). GPS outages
(`gps_outages`, sim-time intervals [start, end) in s) drop the solutions due for delivery then.
`samples()` gives the typed bundle (for in-process flights); `messages()` packs it.

Failures (`sitl.failures.FailureInjector`, when given) act on the samples as they leave the
sensors; the battery (when given) is drained at every sample instant by the rotors' power and
read at `battery_hz` (BATTERY_STATUS before HIL_SENSOR).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from px4 import hil_frames
from sitl import fast_lockstep
from sitl.battery import Battery, BatteryReading
from sitl.failures import FailureInjector
from sitl.hil_bridge import HilCodec
from sitl.plant import Plant
from sitl.sensors import BaroSample, GpsSample, ImuSample, MagSample, SensorSuite
from sitl.truth import PlantTruth

_FULL_THRUST = np.ones(4)  # every motor at its full thrust (no failure injector)
_NO_LANE = object()


@dataclass(frozen=True)
class SampleRates:
    """Sensor output rates [Hz]. `state_hz` None: HIL_STATE_QUATERNION with every sample."""

    imu_hz: float = 250.0
    mag_hz: float = 100.0
    baro_hz: float = 50.0
    gps_hz: float = 10.0
    state_hz: float | None = None
    battery_hz: float = 10.0

    def __post_init__(self) -> None:
        for name in ("imu_hz", "mag_hz", "baro_hz", "gps_hz", "state_hz", "battery_hz"):
            v = getattr(self, name)
            if v is None and name == "state_hz":
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"SampleRates.{name} must be a positive rate, got {v!r}")


class RateGate:
    """Fires once per `1 / rate_hz` of simulated time, starting at t = 0."""

    def __init__(self, rate_hz: float | None) -> None:
        self.period_us = None if rate_hz is None else max(1, int(round(1e6 / rate_hz)))
        self.next_us = 0

    def reset(self) -> None:
        self.next_us = 0

    def due(self, time_us: int) -> bool:
        """True (and re-armed) when `time_us` reached the next firing time; None rate: always."""
        if self.period_us is None:
            return True
        if time_us < self.next_us:
            return False
        self.next_us += self.period_us
        if self.next_us <= time_us:  # fell behind by more than a period: skip to the grid, do not burst
            self.next_us = (time_us // self.period_us + 1) * self.period_us
        return True


@dataclass(frozen=True, slots=True)
class SampleBundle:
    """What one sample instant sends: the truth (when HIL_STATE_QUATERNION is due), a delivered
    GPS solution, the IMU with the mag/baro readings that are new in it (None otherwise) and which
    of its accel/gyro groups are present, and a battery reading when one is due."""

    truth: PlantTruth
    state_due: bool
    gps: GpsSample | None
    imu: ImuSample | None
    mag: MagSample | None
    baro: BaroSample | None
    accel_ok: bool = True
    gyro_ok: bool = True
    battery: BatteryReading | None = None


def parse_outages(text: str) -> tuple[tuple[float, float], ...]:
    """'START,END[;START,END...]' in seconds of sim time -> ((start, end), ...)."""
    out = []
    for part in text.split(";"):
        if not part.strip():
            continue
        try:
            start, end = (float(v) for v in part.split(","))
        except ValueError:
            raise ValueError(f"GPS outage must be START,END in seconds, got {part!r}") from None
        if not (math.isfinite(start) and math.isfinite(end) and 0.0 <= start < end):
            raise ValueError(f"GPS outage needs 0 <= START < END, got {part!r}")
        out.append((start, end))
    return tuple(out)


class Sampler:
    """Turns the plant's current truth into the samples (and datagrams) of one sample instant.

    Parameters
    ----------
    plant, sensors, codec, rates : the plant, its sensors, the HIL codec, the sensor rates
    imu_every_sample : lockstep: an IMU sample (HIL_SENSOR) at every call
    ground_truth : send HIL_STATE_QUATERNION (False: the autopilot must fly on its sensors)
    gps_outages : sim-time intervals [start, end) [s] in which no GPS solution is delivered
    failures : the plant's injected failures (None: none can be injected)
    battery : the flight battery (None: no BATTERY_STATUS)
    """

    def __init__(self, plant: Plant, sensors: SensorSuite, codec: HilCodec, rates: SampleRates, imu_every_sample: bool,
                 *, ground_truth: bool = True, gps_outages: tuple[tuple[float, float], ...] = (),
                 failures: FailureInjector | None = None, battery: Battery | None = None, fast: bool = True) -> None:
        self.plant, self.sensors, self.codec, self.rates = plant, sensors, codec, rates
        # fast needs the compiled plant (a stand-in plant, e.g. a replayed clock, takes the reference)
        self.fast = bool(fast and getattr(plant, "fast", False) and codec.fast)
        # the compiled sensor lane: noiseless sensors, an IMU sample every sample, byte-sized ids
        self._lane = None
        if (self.fast and plant.frame_lane and sensors.noiseless and imu_every_sample
                and 0 <= codec.system_id <= 255 and 0 <= codec.component_id <= 255):
            ip = np.zeros(fast_lockstep.N_IP, np.int64)
            ip[fast_lockstep.IP_SYSID], ip[fast_lockstep.IP_COMPID] = codec.system_id, codec.component_id
            ip[fast_lockstep.IP_BUILD] = 1
            self._lane = (np.zeros(fast_lockstep.N_SP), ip, np.zeros(fast_lockstep.N_IO),
                          np.zeros(16 + hil_frames.HIL_SENSOR.size, np.uint8), [None, None])
        self.failures, self.battery = failures, battery
        self.battery_gate = RateGate(rates.battery_hz)
        self._battery_t_us = 0
        self.ground_truth = ground_truth
        self.gps_outages_us = tuple((int(round(a * 1e6)), int(round(b * 1e6))) for a, b in gps_outages)
        self.gps_latency_us = int(round(sensors.config.gps.latency_s * 1e6))
        self.imu = RateGate(None if imu_every_sample else rates.imu_hz)
        self.state = RateGate(rates.state_hz if rates.state_hz is not None else (None if imu_every_sample else rates.imu_hz))
        self.gps = RateGate(rates.gps_hz)
        self.mag = RateGate(rates.mag_hz)
        self.baro = RateGate(rates.baro_hz)
        self._gps_pending: deque = deque()  # (delivery time_us, solution)
        self.counts = {"state": 0, "gps": 0, "sensor": 0}
        if self._lane is not None:
            self._lane_constants()

    def reset(self) -> None:
        for g in (self.imu, self.state, self.gps, self.mag, self.baro, self.battery_gate):
            g.reset()
        self._gps_pending.clear()
        self._battery_t_us = 0
        if self.failures is not None:
            self.failures.reset()
        if self.battery is not None:
            self.battery.reset()
        if self._lane is not None:
            self._lane_constants()  # the sensors drew their biases again

    def _gps_delivered(self, t_us: int, truth: PlantTruth, gps_due: bool) -> GpsSample | None:
        if gps_due:
            self._gps_pending.append((truth.time_us + self.gps_latency_us, self.sensors.gps(truth)))
        pending = self._gps_pending
        out = None
        while pending and pending[0][0] <= t_us:
            _, sol = pending.popleft()
            out = sol  # more than one due (a GPS faster than the samples): the newest wins
        if out is None or any(a <= t_us < b for a, b in self.gps_outages_us):
            return None
        if out.time_us != t_us:
            out = GpsSample(t_us, out.lat_deg, out.lon_deg, out.alt_msl_m, out.vel_ned_m_s, out.eph_m, out.epv_m,
                            out.fix_type, out.satellites_visible)
        return out

    def samples(self, truth: PlantTruth | None = None) -> SampleBundle | None:
        """The samples due now (None when nothing is due); `truth`: the plant's, if already read."""
        t_us = self.plant.time_us
        state_due, gps_due, imu_due = self.state.due(t_us), self.gps.due(t_us), self.imu.due(t_us)
        battery_due = self.battery is not None and self.battery_gate.due(t_us)
        release_due = bool(self._gps_pending) and self._gps_pending[0][0] <= t_us
        if not (state_due or gps_due or imu_due or release_due or battery_due):
            return None
        if truth is None:
            truth = self.plant.truth()
        gps = self._gps_delivered(t_us, truth, gps_due) if (gps_due or release_due) else None
        imu = mag = baro = None
        accel_ok = gyro_ok = True
        if imu_due:
            mag = self.sensors.mag(truth) if self.mag.due(t_us) else None
            baro = self.sensors.baro(truth) if self.baro.due(t_us) else None
            imu = self.sensors.imu(truth, self.plant.take_impact_dv_down())
        f = self.failures
        if f is not None:
            gps, mag, baro = f.gps(gps), f.mag(mag), f.baro(baro)
            if imu is not None:
                imu, accel_ok, gyro_ok = f.imu(imu)
        battery = None
        if self.battery is not None:
            self.battery.step((t_us - self._battery_t_us) * 1e-6, truth.rotor_omega_rad_s)
            self._battery_t_us = t_us
            if battery_due and not (f is not None and f.battery_off):
                battery = self.battery.reading(t_us)
        return SampleBundle(truth, state_due and self.ground_truth, gps, imu, mag, baro, accel_ok, gyro_ok, battery)

    def messages(self) -> list[bytes]:
        """Datagrams due now (state, gps, battery, sensor order); empty when nothing is due."""
        if self.fast:
            return self._messages_fast(None)
        return self._pack(self.samples())

    def advance(self, n_steps: int) -> list[bytes]:
        """`plant.step(n_steps)`, then `messages()`: one lockstep period and the sample that closes
        it (fast: `Plant.step_truth` and `_messages_fast`)."""
        if self.fast:
            return self._messages_fast(self.plant.step_truth(n_steps))
        self.plant.step(n_steps)
        return self._pack(self.samples())

    def advance_frame(self, frame: bytes, n_steps: int) -> tuple[int, list[bytes]] | None:
        """The lockstep period of one datagram: if `frame` is exactly one valid HIL_ACTUATOR_CONTROLS
        frame, its rotor command (`HilCodec.rotor_command_from_frame`, the failures' thrust
        fractions, `Plant.set_command`) held for `n_steps` physics steps and the sample that closes
        it; returns (controls clipped, datagrams). None: not such a frame, nothing done. Fast: the
        decoding, the command, the steps and the truth in one compiled call
        (`Plant.step_truth_frame`)."""
        plant, codec, f = self.plant, self.codec, self.failures
        if not (self.fast and plant.frame_lane):
            cmd = codec.rotor_command_from_frame(frame)
            if cmd is None:
                return None
            plant.set_command(cmd.rotor_omega_cmd_rad_s if f is None else f.rotor_command(cmd.rotor_omega_cmd_rad_s))
            return cmd.n_clipped, self.advance(n_steps)
        thrust = _FULL_THRUST if f is None else f.thrust_array
        if self._lane is not None:
            done = self._sensor_lane(frame, n_steps, thrust)
            if done is not _NO_LANE:
                return done
        r = plant.step_truth_frame(frame, codec.omega_max_rad_s, thrust, n_steps)
        if r is None:
            return None
        return r[0], self._messages_fast(r[1])

    def _lane_constants(self) -> None:
        """The compiled sensor lane's constants (`fast_lockstep.period`'s `sp`), from the sensors."""
        sp, sensors = self._lane[0], self.sensors
        imu = sensors.config.imu
        sp[fast_lockstep.SP_ACCEL_RANGE], sp[fast_lockstep.SP_GYRO_RANGE] = imu.accel_range_m_s2, imu.gyro_range_rad_s
        sp[fast_lockstep.SP_MAG_FIELD:fast_lockstep.SP_MAG_FIELD + 3] = sensors.config.mag_field_ned_gauss
        sp[fast_lockstep.SP_HOME_ALT] = sensors.config.home.alt_msl_m
        sp[fast_lockstep.SP_ACCEL_BIAS:fast_lockstep.SP_ACCEL_BIAS + 3] = sensors._accel_bias
        sp[fast_lockstep.SP_GYRO_BIAS:fast_lockstep.SP_GYRO_BIAS + 3] = sensors._gyro_bias
        sp[fast_lockstep.SP_MAG_BIAS:fast_lockstep.SP_MAG_BIAS + 3] = sensors._mag_bias
        sp[fast_lockstep.SP_BARO_BIAS] = sensors._baro_bias

    def _sensor_lane(self, frame: bytes, n_steps: int, thrust):
        """`advance_frame` with the noiseless sensors' HIL_SENSOR built in the same compiled call, for
        the samples that send nothing else but HIL_STATE_QUATERNION (no GPS solution or battery
        reading due, no sensor failure): the same datagrams and state changes as `_messages_fast`.
        `_NO_LANE` when the sample is not such a one (nothing done)."""
        plant, codec, f = self.plant, self.codec, self.failures
        if f is not None and not f.sensors_nominal:
            return _NO_LANE
        t_us = int((plant.steps + n_steps) * 1_000_000 // plant.physics_hz)  # the sample's `plant.time_us`
        g = self.gps  # peek at the gates: nothing is consumed unless the lane runs
        if g.period_us is None or t_us >= g.next_us:
            return _NO_LANE
        pending = self._gps_pending
        if pending and pending[0][0] <= t_us:
            return _NO_LANE
        battery = self.battery
        g = self.battery_gate
        if battery is not None and (g.period_us is None or t_us >= g.next_us):
            return _NO_LANE
        state, mag_gate, baro_gate = self.state, self.mag, self.baro
        state_due = state.period_us is None or t_us >= state.next_us
        mag_due = mag_gate.period_us is None or t_us >= mag_gate.next_us
        baro_due = baro_gate.period_us is None or t_us >= baro_gate.next_us
        hqs = state_due and self.ground_truth
        sp, ip, io, buf, refs = self._lane
        if codec._last_mag is not refs[0]:  # changed outside the lane: copy it in
            io[fast_lockstep.IO_MAG:fast_lockstep.IO_MAG + 3] = refs[0] = codec._last_mag
        if codec._last_baro is not refs[1]:
            io[fast_lockstep.IO_BARO:fast_lockstep.IO_BARO + 3] = refs[1] = codec._last_baro
        last_imu = self.sensors._imu_t_us
        seq = codec.mav.seq
        sensor_seq = (seq + 1) % 256 if hqs else seq
        ip[0], ip[1], ip[2], ip[3], ip[4] = t_us, -1 if last_imu is None else last_imu, mag_due, baro_due, sensor_seq
        r = plant.step_truth_frame(frame, codec.omega_max_rad_s, thrust, n_steps, (sp, ip, io, buf))
        if r is None:
            return None
        clipped, v, length = r
        if length == 0:  # the sensor part was left to Python (a value it could not pack)
            return clipped, self._messages_fast(v)
        # what samples() and _messages_fast change, in the lane's sample
        if state.period_us is not None and state_due:
            state.due(t_us)
        if mag_due and mag_gate.period_us is not None:
            mag_gate.due(t_us)
        if baro_due and baro_gate.period_us is not None:
            baro_gate.due(t_us)
        plant._impact[0] = 0.0  # plant.take_impact_dv_down()
        self.sensors._imu_t_us = t_us
        a = io.tolist()
        mag = baro = None
        if mag_due:
            field = (a[0], a[1], a[2])
            mag = MagSample(t_us, field)
            codec._last_mag = refs[0] = field
        if baro_due:
            baro = BaroSample(t_us, a[3], a[4], a[5])
            codec._last_baro = refs[1] = (a[3], a[4], a[5])
        if f is not None:
            f.remember((a[6], a[7], a[8]), (a[9], a[10], a[11]), mag, baro, None)
        vals = v.tolist()
        if battery is not None:
            battery.step4((t_us - self._battery_t_us) * 1e-6, vals[19], vals[20], vals[21], vals[22])
            self._battery_t_us = t_us
        counts, out = self.counts, []
        if hqs:
            out.append(codec.hil_state_quaternion_values(t_us, vals))
            counts["state"] += 1
        out.append(buf[:length].tobytes())
        codec.mav.seq = (sensor_seq + 1) % 256
        counts["sensor"] += 1
        return clipped, out

    def _truth(self, v) -> PlantTruth:
        """The `PlantTruth` of truth values `v` (`Plant.truth`'s own construction)."""
        return PlantTruth(self.plant.time_us, v[0:3], v[3:6], v[6:9], v[9:13], v[13:16], v[16:19], v[19:23])

    def _messages_fast(self, v) -> list[bytes]:
        """`_pack(samples())` for truth values `v` (None: read when needed), the same datagrams and
        the same state changes, for the common case: no sensor failure active (else the reference
        for this sample). Skips the bundle and sample objects of the IMU, works on floats, and packs
        through the codec's value methods. Held equal to the reference by
        tests/sitl/test_lockstep_fast.py."""
        f = self.failures
        if f is not None and not f.sensors_nominal:
            return self._pack(self.samples(None if v is None else self._truth(v)))
        plant = self.plant
        t_us = plant.time_us
        # g.due(t_us), called only when it can fire (a None period always does, without a state)
        g = self.state
        state_due = g.period_us is None or (t_us >= g.next_us and g.due(t_us))
        g = self.gps
        gps_due = g.period_us is None or (t_us >= g.next_us and g.due(t_us))
        g = self.imu
        imu_due = g.period_us is None or (t_us >= g.next_us and g.due(t_us))
        battery = self.battery
        g = self.battery_gate
        battery_due = battery is not None and (g.period_us is None or (t_us >= g.next_us and g.due(t_us)))
        pending = self._gps_pending
        release_due = bool(pending) and pending[0][0] <= t_us
        if not (state_due or gps_due or imu_due or release_due or battery_due):
            return []
        if v is None:
            v = plant.truth_values()
        vals = v.tolist()
        gps = None
        if gps_due:
            gps = self._gps_delivered(t_us, self._truth(v), True)
        elif release_due:
            gps = self._gps_delivered(t_us, None, False)
        accel = gyro = mag = baro = None
        if imu_due:
            sensors = self.sensors
            q = vals[9:13]
            g = self.mag
            mag = sensors.mag_at(t_us, q) if g.period_us is None or (t_us >= g.next_us and g.due(t_us)) else None
            g = self.baro
            baro = sensors.baro_at(t_us, vals[2]) if g.period_us is None or (t_us >= g.next_us and g.due(t_us)) \
                else None
            accel, gyro = sensors.imu_values(t_us, vals[16:19], vals[13:16], q, plant.take_impact_dv_down())
        if f is not None:
            f.remember(accel, gyro, mag, baro, gps)
        reading = None
        if battery is not None:
            battery.step4((t_us - self._battery_t_us) * 1e-6, vals[19], vals[20], vals[21], vals[22])
            self._battery_t_us = t_us
            if battery_due:
                reading = battery.reading(t_us)
        codec, counts, out = self.codec, self.counts, []
        if state_due and self.ground_truth:
            out.append(codec.hil_state_quaternion_values(t_us, vals))
            counts["state"] += 1
        if gps is not None:
            out.append(codec.hil_gps(gps))
            counts["gps"] += 1
        if reading is not None:
            out.append(codec.battery_status(reading))
        if accel is not None:
            out.append(codec.hil_sensor_values(t_us, accel, gyro, None if mag is None else mag.field_frd_gauss, baro))
            counts["sensor"] += 1
        return out

    def _pack(self, b: SampleBundle | None) -> list[bytes]:
        """The datagrams of a bundle (state, gps, battery, sensor order)."""
        if b is None:
            return []
        out = []
        if b.state_due:
            out.append(self.codec.hil_state_quaternion(b.truth, b.truth.specific_force_frd_m_s2))
            self.counts["state"] += 1
        if b.gps is not None:
            out.append(self.codec.hil_gps(b.gps))
            self.counts["gps"] += 1
        if b.battery is not None:
            out.append(self.codec.battery_status(b.battery))
        if b.imu is not None:
            out.append(self.codec.hil_sensor(b.imu, b.mag, b.baro, b.accel_ok, b.gyro_ok))
            self.counts["sensor"] += 1
        return out
