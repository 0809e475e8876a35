"""The plant's lockstep period compiled: one HIL_ACTUATOR_CONTROLS frame in, the truth of the sample out.

`Plant.step_truth_frame` calls `period` once per lockstep datagram instead of decoding the frame
(`HilCodec.rotor_command_from_frame`: header, CRC, struct unpack, the clip of the controls),
scaling it by the failures' thrust fractions (`FailureInjector.rotor_command`), holding it
(`Plant.set_command`) and stepping (`Plant.step_truth`) in Python: one dispatch instead of a dozen
calls, which matters most when the plant wakes with cold caches after the autopilot's step
(docs/sitl.md, "Tests and benchmark"). The same arithmetic in the same order as those readable
references:

- the frame: exactly one unsigned MAVLink 2 frame of HIL_ACTUATOR_CONTROLS (`px4.hil_frames`:
  0xFD, incompat flags 0, length = datagram - 12, at most the payload size, message id, CRC-16/MCRF4XX
  over the bytes after 0xFD plus `crc_extra`), payload zero-padded; anything else returns NOT_A_FRAME
  before touching any state (the caller then takes the generic pymavlink path);
- controls[0..3] (float32, payload bytes 16..31): NaN -> 0, < 0 -> 0, > 1 -> 1 (each counted), times
  the codec's `omega_max`; times sqrt(k) where a motor keeps a thrust fraction k != 1; saturated to
  [0, OMEGA_MAX] of the plant (NOT_FINITE, nothing changed, if a value is not finite: the caller
  raises as `set_command` does);
- `fast_physics._steps` and the model's truth kernel;
- with `ip[IP_BUILD]` (noiseless sensors, `Sampler._sensor_lane`): the IMU, magnetometer and
  barometer readings and the HIL_SENSOR frame (`_sensor_frame`: `SensorSuite.imu_values`, `mag_at`,
  `baro_at`, `HilCodec.hil_sensor_values`).

One compiled entry point (`period`) for both: each entry costs start-up time (numba compiles or
loads it when the plant starts).

`tests/sitl/test_lockstep_fast.py` holds it equal to the references on random frames (NaN, infinities,
out-of-range controls, truncated payloads, corrupt bytes) and through whole flights.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from px4 import hil_frames
from sitl import fast_physics
from sitl.fast_physics import STEP_OK, _steps, rigid_truth, thesis_truth

NOT_A_FRAME = -1  # `period`'s results below 0 (>= 0: the number of controls clipped)
NOT_FINITE = -2
DEGENERATE = -3  # DEGENERATE - k: step k of the period degenerated
_LAYOUT = hil_frames.HIL_ACTUATOR_CONTROLS
MSG_ID = _LAYOUT.msg_id
CRC_EXTRA = _LAYOUT.crc_extra
PAYLOAD_SIZE = _LAYOUT.size
CONTROLS_OFFSET = 16  # wire order '<QQ16fB': time_usec, flags, then controls[16]
assert _LAYOUT.payload.format == "<QQ16fB", _LAYOUT.payload.format


@njit(cache=True)
def crc_accumulate(crc, byte):
    """One byte into a CRC-16/MCRF4XX (MAVLink's `crc_accumulate`)."""
    tmp = (byte ^ (crc & 0xFF)) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


@njit(cache=True)
def frame_controls(frame, out):
    """out[0:4] <- controls[0..3] (as float64) of `frame` if it is exactly one valid unsigned
    HIL_ACTUATOR_CONTROLS frame; returns True, else False (out untouched)."""
    n = len(frame)
    if n < 13 or frame[0] != 0xFD or frame[2] != 0:
        return False
    plen = frame[1]
    if n != 12 + plen or plen > PAYLOAD_SIZE:
        return False
    if (frame[7] | (frame[8] << 8) | (frame[9] << 16)) != MSG_ID:
        return False
    crc = 0xFFFF
    for i in range(1, n - 2):
        crc = crc_accumulate(crc, frame[i])
    crc = crc_accumulate(crc, CRC_EXTRA)
    if crc != (frame[n - 2] | (frame[n - 1] << 8)):
        return False
    bits = np.zeros(4, np.uint32)
    for k in range(4):
        w = 0
        for j in range(4):
            off = CONTROLS_OFFSET + 4 * k + j
            if off < plen:  # a truncated payload reads as zeros
                w |= np.uint32(frame[10 + off]) << np.uint32(8 * j)
        bits[k] = w
    vals = bits.view(np.float32)
    for k in range(4):
        out[k] = np.float64(vals[k])
    return True


@njit(cache=True)
def _period(rigid, frame, omega_per_control, thrust, omax, x, u, c, windy, steady, gusts, steps0, dt, n, lag, ground,
            impact, t_end, g, truth_out):
    """One lockstep period from a datagram. Returns the number of controls clipped (>= 0) after
    `n` steps and the truth at `t_end` into `truth_out`; NOT_A_FRAME / NOT_FINITE with nothing
    changed; or DEGENERATE - k when step k degenerated (x: the last good state, `u` already held)."""
    ctl = np.empty(4)
    if not frame_controls(frame, ctl):
        return NOT_A_FRAME
    cmd = np.empty(4)
    clipped = 0
    for k in range(4):
        v = ctl[k]
        if v != v:
            v = 0.0
            clipped += 1
        elif v < 0.0:
            v = 0.0
            clipped += 1
        elif v > 1.0:
            v = 1.0
            clipped += 1
        w = v * omega_per_control
        if thrust[k] != 1.0:
            w = w * math.sqrt(thrust[k])
        if not math.isfinite(w):
            return NOT_FINITE
        cmd[k] = w
    for k in range(4):
        w = cmd[k]
        u[k] = 0.0 if w < 0.0 else omax if w > omax else w
    status = _steps(rigid, x, u, c, windy, steady, gusts, steps0, dt, n, lag, omax, ground, impact)
    if status != STEP_OK:
        return DEGENERATE - status
    if rigid:
        rigid_truth(x, u, t_end, c, windy, steady, gusts, lag, g, truth_out)
    else:
        thesis_truth(x, u, t_end, c, windy, steady, gusts, lag, g, truth_out)
    return clipped


SENSOR = hil_frames.HIL_SENSOR
assert SENSOR.payload.format == "<Q" + "f" * 13 + "IB", SENSOR.payload.format
SENSOR_ID, SENSOR_CRC_EXTRA, SENSOR_SIZE = SENSOR.msg_id, SENSOR.crc_extra, SENSOR.size
FIELDS_IMU, FIELDS_MAG, FIELDS_BARO = 0x3F, 0x1C0, 0x1A00  # sitl.hil_bridge.FIELDS_*
# `period`'s integer inputs `ip` and float constants `sp`
IP_TIME_US, IP_LAST_IMU_US, IP_MAG_DUE, IP_BARO_DUE, IP_SEQ, IP_SYSID, IP_COMPID, IP_BUILD = range(8)
N_IP = 8
SP_ACCEL_RANGE, SP_GYRO_RANGE, SP_MAG_FIELD, SP_HOME_ALT, SP_ACCEL_BIAS, SP_GYRO_BIAS, SP_MAG_BIAS, SP_BARO_BIAS = (
    0, 1, 2, 5, 6, 9, 12, 15)
N_SP = 16
# `io`: the last mag field and baro values (in, and out when new), accel and gyro (out)
IO_MAG, IO_BARO, IO_ACCEL, IO_GYRO = 0, 3, 6, 9
N_IO = 12


@njit(cache=True)
def _to_body(qw, qx, qy, qz, a, b, c):
    """`sitl.sensors._rotate_to_body`: R^T v, R = dcm_frd_to_ned(q) (the same expression)."""
    return ((1 - 2 * (qy * qy + qz * qz)) * a + 2 * (qx * qy + qw * qz) * b + 2 * (qx * qz - qw * qy) * c,
            2 * (qx * qy - qw * qz) * a + (1 - 2 * (qx * qx + qz * qz)) * b + 2 * (qy * qz + qw * qx) * c,
            2 * (qx * qz + qw * qy) * a + 2 * (qy * qz - qw * qx) * b + (1 - 2 * (qx * qx + qy * qy)) * c)


@njit(cache=True)
def _clip(v, limit):
    """`sitl.sensors._saturate` of one axis: max(-limit, min(limit, v))."""
    v = v if v < limit else limit
    return v if v > -limit else -limit


@njit(cache=True)
def _put_f32(buf, off, v):
    """buf[off:off+4] <- v as float32 little endian; False if it overflows (struct.pack raises)."""
    f = np.empty(1, np.float32)
    f[0] = np.float32(v)
    if math.isinf(f[0]) and not math.isinf(v):
        return False
    bits = f.view(np.uint32)[0]
    for j in range(4):
        buf[off + j] = (bits >> np.uint32(8 * j)) & np.uint32(0xFF)
    return True


@njit(cache=True)
def _sensor_frame(truth, impact, sp, ip, io, buf):
    """The noiseless sensors' HIL_SENSOR frame of the sample in `truth` into `buf`; its length, or 0
    (nothing usable: the Python path then builds the sample). `SensorSuite.imu_values`,
    `mag_at`, `baro_at` with no noise (biases as given, white noise 0.0 added as the reference adds
    it) and `HilCodec.hil_sensor_values` / `FrameLayout.pack`."""
    t_us = ip[IP_TIME_US]
    qw, qx, qy, qz = truth[9], truth[10], truth[11], truth[12]
    f0, f1, f2 = truth[16], truth[17], truth[18]
    last_us = ip[IP_LAST_IMU_US]
    dv = impact[0]
    if dv > 0.0 and last_us >= 0 and t_us > last_us:
        up = -dv / ((t_us - last_us) * 1e-6)
        r0, r1, r2 = _to_body(qw, qx, qy, qz, 0.0, 0.0, up)
        f0, f1, f2 = f0 + r0, f1 + r1, f2 + r2
    fields = FIELDS_IMU
    mag0, mag1, mag2 = io[IO_MAG], io[IO_MAG + 1], io[IO_MAG + 2]
    if ip[IP_MAG_DUE]:
        i0, i1, i2 = _to_body(qw, qx, qy, qz, sp[SP_MAG_FIELD], sp[SP_MAG_FIELD + 1], sp[SP_MAG_FIELD + 2])
        mag0 = i0 + sp[SP_MAG_BIAS] + 0.0
        mag1 = i1 + sp[SP_MAG_BIAS + 1] + 0.0
        mag2 = i2 + sp[SP_MAG_BIAS + 2] + 0.0
        fields |= FIELDS_MAG
    p_hpa, alt, temp = io[IO_BARO], io[IO_BARO + 1], io[IO_BARO + 2]
    if ip[IP_BARO_DUE]:
        alt = sp[SP_HOME_ALT] - truth[2] + sp[SP_BARO_BIAS]
        alt += 0.0
        base = 1.0 - 0.0065 * alt / 288.15
        if base < 0.0:  # Python's float power would give a complex number: the reference decides
            return 0
        p_hpa = 101325.0 * base ** 5.2559 / 100.0
        temp = 15.0 - 0.0065 * alt
        fields |= FIELDS_BARO
    lim_a, lim_g = sp[SP_ACCEL_RANGE], sp[SP_GYRO_RANGE]
    a0 = _clip(f0 + sp[SP_ACCEL_BIAS] + 0.0, lim_a)
    a1 = _clip(f1 + sp[SP_ACCEL_BIAS + 1] + 0.0, lim_a)
    a2 = _clip(f2 + sp[SP_ACCEL_BIAS + 2] + 0.0, lim_a)
    g0 = _clip(truth[13] + sp[SP_GYRO_BIAS] + 0.0, lim_g)
    g1 = _clip(truth[14] + sp[SP_GYRO_BIAS + 1] + 0.0, lim_g)
    g2 = _clip(truth[15] + sp[SP_GYRO_BIAS + 2] + 0.0, lim_g)
    # payload: time_usec, 13 floats, fields_updated, id
    for j in range(8):
        buf[10 + j] = (t_us >> (8 * j)) & 0xFF
    vals = (a0, a1, a2, g0, g1, g2, mag0, mag1, mag2, p_hpa, 0.0, alt, temp)
    for k in range(13):
        if not _put_f32(buf, 18 + 4 * k, vals[k]):
            return 0
    for j in range(4):
        buf[70 + j] = (fields >> (8 * j)) & 0xFF
    buf[74] = 0
    plen = SENSOR_SIZE
    while plen > 1 and buf[10 + plen - 1] == 0:  # MAVLink 2 payload truncation
        plen -= 1
    seq = ip[IP_SEQ]
    buf[0], buf[1], buf[2], buf[3] = 0xFD, plen, 0, 0
    buf[4], buf[5], buf[6] = seq & 0xFF, ip[IP_SYSID], ip[IP_COMPID]
    buf[7], buf[8], buf[9] = SENSOR_ID & 0xFF, (SENSOR_ID >> 8) & 0xFF, SENSOR_ID >> 16
    crc = 0xFFFF
    for i in range(1, 10 + plen):
        crc = crc_accumulate(crc, buf[i])
    crc = crc_accumulate(crc, SENSOR_CRC_EXTRA)
    buf[10 + plen], buf[11 + plen] = crc & 0xFF, crc >> 8
    io[IO_MAG], io[IO_MAG + 1], io[IO_MAG + 2] = mag0, mag1, mag2
    io[IO_BARO], io[IO_BARO + 1], io[IO_BARO + 2] = p_hpa, alt, temp
    io[IO_ACCEL], io[IO_ACCEL + 1], io[IO_ACCEL + 2] = a0, a1, a2
    io[IO_GYRO], io[IO_GYRO + 1], io[IO_GYRO + 2] = g0, g1, g2
    return 12 + plen


@njit(cache=True)
def period(rigid, frame, omega_per_control, thrust, omax, x, u, c, windy, steady, gusts, steps0, dt, n, lag, ground,
           impact, t_end, g, truth_out, sp, ip, io, buf):
    """`_period`, then (when it succeeded and ip[IP_BUILD]) the noiseless HIL_SENSOR frame of the new
    sample (`_sensor_frame`). Returns `_period`'s result r; when r >= 0, r + 16 * (frame length,
    0: not built). One entry point for both uses: every compiled entry costs start-up time."""
    r = _period(rigid, frame, omega_per_control, thrust, omax, x, u, c, windy, steady, gusts, steps0, dt, n, lag,
                ground, impact, t_end, g, truth_out)
    if r < 0 or ip[IP_BUILD] == 0:
        return r
    return r + 16 * _sensor_frame(truth_out, impact, sp, ip, io, buf)


def no_sensor_frame() -> tuple:
    """(sp, ip, io, buf) for `period` without the sensor frame (ip[IP_BUILD] = 0)."""
    return np.zeros(N_SP), np.zeros(N_IP, np.int64), np.zeros(N_IO), np.zeros(96, np.uint8)


def warm_up() -> None:
    """Compile (or load from the cache) `period` once."""
    cfl = np.zeros(16)
    cfl[14] = math.inf
    steady, gusts = np.zeros(3), np.zeros((1, 4))
    for rigid, m in ((True, 17), (False, 16)):
        x = np.zeros(m)
        if rigid:
            x[6] = 1.0
        period(rigid, b"\x00" * 13, 1.0, np.ones(4), 1.0, x, np.zeros(4), cfl, False, steady, gusts, 0, 0.001, 1,
               False, math.inf, np.zeros(1), 0.001, 9.8, np.empty(fast_physics.N_TRUTH), *no_sensor_frame())
