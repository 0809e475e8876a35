"""MAVLink HIL bridge: packs sensor/state samples, unpacks actuator commands.

The only plant module that imports pymavlink (MAVLink 2, `pymavlink.dialects.v20.common`, one
`MAVLink` instance whose sequence number advances with every frame). The four hot messages are
packed and unpacked by `px4.hil_frames` (pre-built structs, byte-identical to pymavlink's frames);
`fast=False` keeps pymavlink's generic encoder as the readable reference, and every other message
(HEARTBEAT, anything unexpected from the peer) always goes through pymavlink. Units are PX4's:

- HIL_SENSOR: accel m/s^2 and gyro rad/s (FRD), mag gauss, abs_pressure hPa, pressure_alt m,
  temperature degC; `fields_updated` sets whole groups (accel 0x7, gyro 0x38, mag 0x1C0,
  baro 0x1A00 = abs_pressure | pressure_alt | temperature).
- HIL_GPS: lat/lon degE7, alt mm (MSL), eph/epv cm, velocities cm/s, cog cdeg.
- HIL_STATE_QUATERNION: quaternion (w, x, y, z, NED->FRD attitude), body rates rad/s,
  lat/lon degE7, alt mm, NED velocity cm/s, specific force in mG.
- BATTERY_STATUS (10 Hz): pack voltage in cell 0 [mV], current [cA], consumed [mAh].
- COMMAND_LONG MAV_CMD_INJECT_FAILURE from the autopilot, answered by COMMAND_ACK.
- HIL_ACTUATOR_CONTROLS: `controls[0..3]` in [0, 1] for rotors 1..4, rotor speed command
  `controls * OMEGA_MAX`; NaN, inf and out-of-range values are clipped (NaN -> 0) and counted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from px4 import hil_frames
from quadrotor.state import VehicleState
from quadrotor import frames
from sitl.battery import BatteryReading
from sitl.sensors import BaroSample, GpsSample, Home, ImuSample, MagSample
from sitl.truth import PlantTruth

FIELDS_ACCEL = 0x7
FIELDS_GYRO = 0x38
FIELDS_MAG = 0x1C0
FIELDS_BARO = 0x1A00
G0_M_S2 = 9.80665

MSG_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
MSG_HIL_ACTUATOR_CONTROLS = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
MSG_COMMAND_LONG = mavlink.MAVLINK_MSG_ID_COMMAND_LONG
MSG_BAD_DATA = -1


@dataclass(frozen=True, slots=True)
class RotorCommand:
    """A decoded HIL_ACTUATOR_CONTROLS: rotor speed command and how many controls were clipped."""

    time_usec: int
    rotor_omega_cmd_rad_s: tuple[float, float, float, float]
    n_clipped: int
    flags: int
    mode: int


def rotor_command_from_controls(controls, omega_max_rad_s: float) -> tuple[tuple[float, ...], int]:
    """`controls[0..3]` (0..1) -> rotor speeds [rad/s]; returns (command, number of values clipped).

    NaN -> 0, -inf / negative -> 0, +inf / > 1 -> 1, each counted once.
    """
    out = []
    clipped = 0
    for c in controls[:4]:
        c = float(c)
        if c != c:  # NaN
            c, clipped = 0.0, clipped + 1
        elif c < 0.0:
            c, clipped = 0.0, clipped + 1
        elif c > 1.0:
            c, clipped = 1.0, clipped + 1
        out.append(c * omega_max_rad_s)
    while len(out) < 4:
        out.append(0.0)
    return tuple(out), clipped


def _i16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


def _u16(v: float) -> int:
    return max(0, min(65535, int(round(v))))


class HilCodec:
    """Packs and parses the HIL messages of one link (one `MAVLink` instance: one sequence counter).

    Parameters
    ----------
    home : geodetic origin of NED (for HIL_GPS and HIL_STATE_QUATERNION)
    omega_max_rad_s : rotor speed for `controls = 1`
    system_id, component_id : the plant's MAVLink identity
    fast : pack/unpack the HIL messages with `px4.hil_frames` (same bytes as pymavlink's encoder)
    """

    def __init__(self, home: Home, omega_max_rad_s: float, system_id: int = 1, component_id: int = 25,
                 fast: bool = True) -> None:
        self.home = home
        self.omega_max_rad_s = float(omega_max_rad_s)
        self.fast = fast
        self.system_id, self.component_id = system_id, component_id
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._parser = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._parser.robust_parsing = True
        self._last_mag = (0.0, 0.0, 0.0)
        self._last_baro = (0.0, 0.0, 0.0)

    # -- outgoing -----------------------------------------------------------------------------
    def _next_seq(self) -> int:
        """The sequence number of the frame being packed (then advanced, modulo 256)."""
        seq = self.mav.seq
        self.mav.seq = (seq + 1) % 256
        return seq

    def _packed(self, msg) -> bytes:
        """pymavlink's generic encoder with this link's sequence number."""
        data = msg.pack(self.mav)
        self._next_seq()
        return data

    def heartbeat(self) -> bytes:
        return self._packed(self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE))

    def hil_sensor(self, imu: ImuSample, mag: MagSample | None, baro: BaroSample | None,
                   accel_ok: bool = True, gyro_ok: bool = True) -> bytes:
        """HIL_SENSOR at `imu.time_us`; mag/baro groups flagged only when a new sample is given,
        accel/gyro groups unless the sensor is off (a failure)."""
        fields = (FIELDS_ACCEL if accel_ok else 0) | (FIELDS_GYRO if gyro_ok else 0)
        if mag is not None:
            self._last_mag = mag.field_frd_gauss
            fields |= FIELDS_MAG
        if baro is not None:
            self._last_baro = (baro.abs_pressure_hpa, baro.pressure_alt_m, baro.temperature_degc)
            fields |= FIELDS_BARO
        a, w, m, b = imu.accel_frd_m_s2, imu.gyro_frd_rad_s, self._last_mag, self._last_baro
        if self.fast:
            return hil_frames.HIL_SENSOR.pack(self._next_seq(), self.system_id, self.component_id, imu.time_us,
                                              a[0], a[1], a[2], w[0], w[1], w[2], m[0], m[1], m[2], b[0], 0.0, b[1],
                                              b[2], fields, 0)
        return self._packed(self.mav.hil_sensor_encode(
            imu.time_us, a[0], a[1], a[2], w[0], w[1], w[2], m[0], m[1], m[2], b[0], 0.0, b[1], b[2], fields, 0))

    def hil_sensor_values(self, time_us: int, accel, gyro, mag_field, baro: BaroSample | None) -> bytes:
        """`hil_sensor` (fast codec) from the accel and gyro tuples, the new mag field (or None)
        and the new baro sample (or None), both groups present: the sampler's fast path."""
        fields = FIELDS_ACCEL | FIELDS_GYRO
        if mag_field is not None:
            self._last_mag = mag_field
            fields |= FIELDS_MAG
        if baro is not None:
            self._last_baro = (baro.abs_pressure_hpa, baro.pressure_alt_m, baro.temperature_degc)
            fields |= FIELDS_BARO
        m, b = self._last_mag, self._last_baro
        seq = self.mav.seq
        self.mav.seq = (seq + 1) % 256
        return hil_frames.HIL_SENSOR.pack(seq, self.system_id, self.component_id, time_us, accel[0], accel[1],
                                          accel[2], gyro[0], gyro[1], gyro[2], m[0], m[1], m[2], b[0], 0.0, b[1],
                                          b[2], fields, 0)

    def hil_state_quaternion_values(self, time_us: int, v) -> bytes:
        """`hil_state_quaternion` (fast codec) from the truth values `v` (floats in
        `sitl.fast_physics.TRUTH_LAYOUT`): the same arithmetic, the sampler's fast path."""
        h = self.home
        n, e, d, vn, ve, vd = v[0], v[1], v[2], v[3], v[4], v[5]
        lat, lon, alt = frames.geodetic_from_ned(n, e, d, h.lat_deg, h.lon_deg, h.alt_msl_m)
        k = 1000.0 / G0_M_S2
        speed_cm_s = _u16(100.0 * math.sqrt(vn * vn + ve * ve + vd * vd))
        seq = self.mav.seq
        self.mav.seq = (seq + 1) % 256
        return hil_frames.HIL_STATE_QUATERNION.pack(
            seq, self.system_id, self.component_id, time_us, v[9], v[10], v[11], v[12], v[13], v[14], v[15],
            int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000.0)), _i16(vn * 100.0),
            _i16(ve * 100.0), _i16(vd * 100.0), speed_cm_s, speed_cm_s, _i16(v[16] * k), _i16(v[17] * k),
            _i16(v[18] * k))

    def hil_gps(self, gps: GpsSample) -> bytes:
        vn, ve, vd = gps.vel_ned_m_s
        speed = math.hypot(vn, ve)
        cog_cdeg = _u16(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0) % 36000 if speed > 0.05 else 65535
        lat, lon, alt = int(round(gps.lat_deg * 1e7)), int(round(gps.lon_deg * 1e7)), int(round(gps.alt_msl_m * 1000.0))
        eph, epv, vel = _u16(gps.eph_m * 100.0), _u16(gps.epv_m * 100.0), _u16(speed * 100.0)
        vn_cm, ve_cm, vd_cm = _i16(vn * 100.0), _i16(ve * 100.0), _i16(vd * 100.0)
        if self.fast:
            return hil_frames.HIL_GPS.pack(self._next_seq(), self.system_id, self.component_id, gps.time_us, lat, lon,
                                           alt, eph, epv, vel, vn_cm, ve_cm, vd_cm, cog_cdeg, gps.fix_type,
                                           gps.satellites_visible, 0, 0)
        return self._packed(self.mav.hil_gps_encode(gps.time_us, gps.fix_type, lat, lon, alt, eph, epv, vel, vn_cm,
                                                    ve_cm, vd_cm, cog_cdeg, gps.satellites_visible, 0, 0))

    def hil_state_quaternion(self, state: VehicleState | PlantTruth, specific_force_frd_m_s2) -> bytes:
        """HIL_STATE_QUATERNION from the truth (or its controller view) and the specific force."""
        h = self.home
        n, e, d = state.pos_ned_m.tolist()
        vn, ve, vd = state.vel_ned_m_s.tolist()
        lat, lon, alt = frames.geodetic_from_ned(n, e, d, h.lat_deg, h.lon_deg, h.alt_msl_m)
        p, q, r = state.omega_frd_rad_s.tolist()
        fx, fy, fz = (float(c) * (1000.0 / G0_M_S2) for c in specific_force_frd_m_s2)
        speed_cm_s = _u16(100.0 * math.sqrt(vn * vn + ve * ve + vd * vd))
        qw, qx, qy, qz = state.q_ned_frd.tolist()
        lat_e7, lon_e7, alt_mm = int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000.0))
        vn_cm, ve_cm, vd_cm = _i16(vn * 100.0), _i16(ve * 100.0), _i16(vd * 100.0)
        fx_mg, fy_mg, fz_mg = _i16(fx), _i16(fy), _i16(fz)
        if self.fast:
            return hil_frames.HIL_STATE_QUATERNION.pack(
                self._next_seq(), self.system_id, self.component_id, state.time_us, qw, qx, qy, qz, p, q, r, lat_e7,
                lon_e7, alt_mm, vn_cm, ve_cm, vd_cm, speed_cm_s, speed_cm_s, fx_mg, fy_mg, fz_mg)
        return self._packed(self.mav.hil_state_quaternion_encode(
            state.time_us, [qw, qx, qy, qz], p, q, r, lat_e7, lon_e7, alt_mm, vn_cm, ve_cm, vd_cm, speed_cm_s,
            speed_cm_s, fx_mg, fy_mg, fz_mg))

    def battery_status(self, reading: BatteryReading) -> bytes:
        """BATTERY_STATUS as a power module measures it: the pack voltage in cell 0 (mV), current
        (cA), charge drawn (mAh); remaining unknown (-1), estimated by the autopilot."""
        mv = max(0, min(65534, int(round(reading.voltage_v * 1000.0))))
        return self._packed(self.mav.battery_status_encode(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, [mv] + [65535] * 9,
            max(-1, min(32767, int(round(reading.current_a * 100.0)))), int(round(reading.consumed_mah)), -1, -1))

    def command_ack(self, command: int, result: int, target_system: int, target_component: int) -> bytes:
        return self._packed(self.mav.command_ack_encode(command, result, 0, 0, target_system, target_component))

    # -- incoming -----------------------------------------------------------------------------
    def parse(self, data: bytes) -> list:
        """All messages in one datagram; corrupt bytes come back as `MAVLink_bad_data` (never raises).

        A UDP datagram carries whole frames, so an unfinished frame at its end is dropped rather
        than glued to the next datagram (which could otherwise swallow a good message).
        """
        parser = self._parser
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises MAVError on some malformed frames even when robust
            msgs = [mavlink.MAVLink_bad_data(bytearray(data), "unparseable")]
        if parser.buf_len():
            msgs.append(mavlink.MAVLink_bad_data(bytearray(parser.buf[parser.buf_index:]), "truncated frame"))
        parser.buf = bytearray()
        parser.buf_index = 0
        parser.expected_length = mavlink.HEADER_LEN_V1 + 2
        parser.have_prefix_error = False
        return msgs

    def rotor_command(self, msg) -> RotorCommand:
        """Decode a HIL_ACTUATOR_CONTROLS message."""
        cmd, clipped = rotor_command_from_controls(msg.controls, self.omega_max_rad_s)
        return RotorCommand(int(msg.time_usec), cmd, clipped, int(msg.flags), int(msg.mode))

    def rotor_command_from_frame(self, data: bytes) -> RotorCommand | None:
        """The fast path of `parse` + `rotor_command`: the command of a datagram that is exactly one
        valid HIL_ACTUATOR_CONTROLS frame, else None (the datagram then takes the generic path)."""
        if not self.fast or hil_frames.frame_msg_id(data) != MSG_HIL_ACTUATOR_CONTROLS:
            return None
        v = hil_frames.HIL_ACTUATOR_CONTROLS.unpack(data)  # time_usec, flags, controls[16], mode
        if v is None:
            return None
        cmd, clipped = rotor_command_from_controls(v[2:6], self.omega_max_rad_s)
        return RotorCommand(v[0], cmd, clipped, v[1], v[18])


def vehicle_state_from_hil_state_quaternion(msg, home: Home) -> VehicleState:
    """Inverse of `HilCodec.hil_state_quaternion` (position to 1e-7 deg, velocity to 1 cm/s)."""
    n, e, d = frames.ned_from_geodetic(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, home.lat_deg, home.lon_deg, home.alt_msl_m)
    return VehicleState(
        time_us=int(msg.time_usec),
        q_ned_frd=np.array(msg.attitude_quaternion, dtype=float),
        omega_frd_rad_s=np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed]),
        pos_ned_m=np.array([n, e, d]),
        vel_ned_m_s=np.array([msg.vx, msg.vy, msg.vz], dtype=float) * 0.01,
    )
