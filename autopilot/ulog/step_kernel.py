"""The per-step topics of `CONTROL_STEP_PLAN` encoded in one compiled call (docs/logs.md,
"Encoding cost per step").

`encode_group` writes the complete 'D' messages of up to eight topics (vehicle_attitude,
vehicle_rates_setpoint, vehicle_angular_velocity, vehicle_local_position, vehicle_global_position, sensor_combined,
lpv_schedule with an unknown box, lpv_reference without x_aug / error) into one byte buffer, in
plan order, from the step's arrays as they are (no `tolist()`, no Python float per value). Each
message starts from a template (the header, the fixed runs and the constant fields packed once per
file by the topic's `WireStruct`) and the kernel writes the live fields at their offsets. It does
what the fast builders of `autopilot.ulog.fast_step` do, operation for operation (the same libm
functions, the same order of floating-point operations), and packs as `struct.pack` does: a float
field is the C cast to float32 (a finite value that overflows is refused, as `struct` raises), a
double its bits. A topic it cannot encode exactly (wrong lengths, an overflow, a degenerate
quaternion for the design state) is left out of the returned mask, and the logger encodes it the
per-topic way (which logs or rejects it as before).

The signature is fixed (float64 C-contiguous vectors): an array of any other type raises
TypeError at the call, and the logger then encodes the whole step the per-topic way.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadrotor.frames import EARTH_RADIUS_M

RAD_TO_DEG = 180.0 / math.pi  # math.degrees(x) is x * (180 / pi) (tested)

# slots (bit k of the mask), in plan order
(ATTITUDE, RATES_SETPOINT, ANGULAR_VELOCITY, LOCAL_POSITION, GLOBAL_POSITION, SENSOR_COMBINED, LPV_SCHEDULE,
 LPV_REFERENCE) = range(8)
N_SLOTS = 8
# the live tokens of each slot, in the column order of the offset table (`tab[slot, 2 + i]`)
TOKENS = (
    ("timestamp", "timestamp_sample", "q"),
    ("timestamp", "roll", "pitch", "yaw", "thrust_body"),
    ("timestamp", "timestamp_sample", "xyz"),
    ("timestamp", "timestamp_sample", "ref_timestamp", "ref_lat", "ref_lon", "x", "y", "z", "vx", "vy", "vz",
     "z_deriv", "heading", "ref_alt", "eph", "epv", "xy_global", "z_global"),
    ("timestamp", "timestamp_sample", "lat", "lon", "alt"),
    ("timestamp", "gyro_rad", "gyro_integral_dt", "accelerometer_m_s2", "accelerometer_integral_dt"),
    ("timestamp", "rho", "gain_norm", "outside_box"),
    ("timestamp", "x_ref", "x", "error", "w_rad_s", "scheme"),
)
N_COLUMNS = 2 + max(len(t) for t in TOKENS)
TERMS = N_SLOTS  # tab[N_SLOTS, TERMS:TERMS + 3]: ref_us, dt, scheme (after the N_SLOTS end offsets)
assert TERMS + 3 <= N_COLUMNS
GEO_VALUES = 10
GEO_SIZE = GEO_VALUES + 34  # 10 values, then scratch: 2, the 12 of lpv_reference's x, 40 float32
GEO_ROWS = -(-GEO_SIZE // N_COLUMNS)  # rows of `tab` that hold it
TAB_ROWS = N_SLOTS + 1 + GEO_ROWS


@njit(cache=True, inline="always")
def _u(out, o, v, n):
    """n little-endian bytes of the non-negative integer v."""
    for i in range(n):
        out[o + i] = (v >> (8 * i)) & 0xFF


@njit(cache=True, inline="always")
def _f32(out, o, x, s32, b32):
    """`struct.pack('<f', x)`; False (nothing written) when a finite x overflows float32."""
    y = np.float32(x)
    if np.isinf(y) and not np.isinf(x):
        return False
    s32[0] = y
    for i in range(4):
        out[o + i] = b32[i]
    return True


@njit(cache=True, inline="always")
def _f64(out, o, x, s64, b64):
    s64[0] = x
    for i in range(8):
        out[o + i] = b64[i]


@njit(cache=True, inline="always")
def _atan2(y, x):
    """CPython's `math.atan2` (Modules/mathmodule.c m_atan2): NaN (positive) for a NaN argument,
    C99's values for the infinite and zero cases, else the libm function."""
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if math.isinf(y):
        if math.isinf(x):
            return math.copysign(0.25 * math.pi, y) if math.copysign(1.0, x) == 1.0 else \
                math.copysign(0.75 * math.pi, y)
        return math.copysign(0.5 * math.pi, y)
    if math.isinf(x) or y == 0.0:
        return math.copysign(0.0, y) if math.copysign(1.0, x) == 1.0 else math.copysign(math.pi, y)
    return math.atan2(y, x)


@njit(cache=True, inline="always")
def _domain_error(r, x):
    """Whether CPython's `math.sin` / `cos` / `asin` of x, giving r, raises ValueError (math_1: a NaN
    from a number, or an infinity from a finite number)."""
    return (math.isnan(r) and not math.isnan(x)) or (math.isinf(r) and not math.isinf(x) and not math.isnan(x))


@njit(cache=True, inline="always")
def _stage(st32, i, x):
    """st32[i] = float32(x); False when a finite x overflows (`struct.pack('<f', x)` raises)."""
    y = np.float32(x)
    st32[i] = y
    return not (np.isinf(y) and not np.isinf(x))


@njit(cache=True, inline="always")
def _put(out, o, stb, n):
    """The first n staged float32 (4 n bytes) to out[o:]."""
    for i in range(4 * n):
        out[o + i] = stb[i]


@njit(cache=True, inline="always")
def _f32s(out, o, v, n, st32, stb):
    ok = True
    for i in range(n):
        ok = _stage(st32, i, v[i]) and ok
    _put(out, o, stb, n)
    return ok


@njit(cache=True)
def encode_group(out, tab, mask, t, q, om, pos, vel, rot, pre, rho, xref, rates, eph, epv,
                 gx, gy, gz, ax, ay, az, outside, has_output):
    """Write the messages of the slots in `mask` into `out` from offset 0, in slot order, and
    `tab[N_SLOTS, k]` = the end offset of slot k's message. Returns the mask of the slots written
    plus (the bytes written) << N_SLOTS.

    out: the messages, then the templates (slot k's at out[tab[k, 0]:][:tab[k, 1]]); tab[k, 2:]:
    the offsets of slot k's `TOKENS`; tab[N_SLOTS, TERMS:TERMS + 3]: the step context's origin time
    ref_us, IMU period dt and scheme (written once per context); rows N_SLOTS + 1 on: `geo`
    (float64), the origin's lat_deg, lon_deg, alt_amsl_m and
    `fast_step._origin_terms` (lat0, lon0, sin lat0, cos lat0, alt0), NaN and known = geo[8] == 0
    without one, the rotor speed of command 1.0 (geo[9]), then scratch; gx..az: the IMU sample;
    rates: the setpoint's body-rate feed-forward (NaN: none); has_output: a ControlOutput (rot ..
    xref are its arrays, else stand-ins)."""
    geo = tab[N_SLOTS + 1:].view(np.float64).reshape(GEO_ROWS * N_COLUMNS)
    s32 = geo[GEO_VALUES:GEO_VALUES + 1].view(np.float32)[:1]
    b32 = s32.view(np.uint8)
    s64 = geo[GEO_VALUES + 1:GEO_VALUES + 2]
    b64 = s64.view(np.uint8)
    st32 = geo[GEO_VALUES + 14:GEO_SIZE].view(np.float32)  # 40 float32 staged for one copy
    stb = st32.view(np.uint8)
    ends = tab[N_SLOTS]
    ref_us, dt, scheme = ends[TERMS], ends[TERMS + 1], ends[TERMS + 2]
    gain = math.nan  # lpv_schedule's gain_norm: the kernel takes no ControlOutput that has one
    o = 0
    done = 0
    for k in range(N_SLOTS):
        if not (mask >> k) & 1:
            ends[k] = o
            continue
        start, size = tab[k, 0], tab[k, 1]
        for i in range(size):  # the template (a loop: a slice copy within one array makes a temporary)
            out[o + i] = out[start + i]
        c = tab[k]
        ok = True
        _u(out, o + c[2], t, 8)
        if k == ATTITUDE:
            if q.size != 4:
                ok = False
            else:
                _u(out, o + c[3], t, 8)
                ok = _f32s(out, o + c[4], q, 4, st32, stb)
        elif k == RATES_SETPOINT:
            # step_plan's rates setpoint: the feed-forward, thrust_body = (0, 0, -collective), the
            # collective the mean of rotor speed / omega_max (Python's sum from 0, then / count)
            coll = math.nan
            if rates.size != 3:
                ok = False
            elif has_output:
                n, omax = rot.size, geo[9]
                if n == 0 or omax == 0.0:  # Python's division raises: the per-topic way
                    ok = False
                else:
                    acc = 0.0
                    for i in range(n):
                        acc += rot[i] / omax
                    coll = acc / n
            if ok:
                for i in range(3):
                    ok = _stage(st32, i, rates[i]) and ok
                ok = _stage(st32, 3, 0.0) and ok
                ok = _stage(st32, 4, 0.0) and ok
                ok = _stage(st32, 5, -coll) and ok
                _put(out, o + c[3], stb, 6)
        elif k == ANGULAR_VELOCITY:
            if om.size != 3:
                ok = False
            else:
                _u(out, o + c[3], t, 8)
                ok = _f32s(out, o + c[4], om, 3, st32, stb)
        elif k == LOCAL_POSITION:
            if q.size != 4 or pos.size != 3 or vel.size != 3:
                ok = False
            else:
                w, qx, qy, qz = q[0], q[1], q[2], q[3]
                heading = _atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
                _u(out, o + c[3], t, 8)
                _u(out, o + c[4], ref_us, 8)
                _f64(out, o + c[5], geo[0], s64, b64)
                _f64(out, o + c[6], geo[1], s64, b64)
                ok = _f32(out, o + c[7], pos[0], s32, b32) and ok
                ok = _f32(out, o + c[8], pos[1], s32, b32) and ok
                ok = _f32(out, o + c[9], pos[2], s32, b32) and ok
                ok = _f32(out, o + c[10], vel[0], s32, b32) and ok
                ok = _f32(out, o + c[11], vel[1], s32, b32) and ok
                ok = _f32(out, o + c[12], vel[2], s32, b32) and ok
                ok = _f32(out, o + c[13], vel[2], s32, b32) and ok
                ok = _f32(out, o + c[14], heading, s32, b32) and ok
                ok = _f32(out, o + c[15], geo[2], s32, b32) and ok
                ok = _f32(out, o + c[16], eph, s32, b32) and ok
                ok = _f32(out, o + c[17], epv, s32, b32) and ok
                known = 1 if geo[8] != 0.0 else 0
                out[o + c[18]] = known
                out[o + c[19]] = known
        elif k == GLOBAL_POSITION:
            if pos.size != 3:
                ok = False
            else:
                lat0, lon0, sin_lat0, cos_lat0, alt0_m = geo[3], geo[4], geo[5], geo[6], geo[7]
                n_m, e_m, d_m = pos[0], pos[1], pos[2]
                x_rad, y_rad = n_m / EARTH_RADIUS_M, e_m / EARTH_RADIUS_M
                cc = math.sqrt(x_rad * x_rad + y_rad * y_rad)
                if cc > 0.0:
                    sin_c, cos_c = math.sin(cc), math.cos(cc)
                    arg = cos_c * sin_lat0 + x_rad * sin_c * cos_lat0 / cc
                    lat = math.asin(arg)
                    lon = lon0 + _atan2(y_rad * sin_c, cc * cos_lat0 * cos_c - x_rad * sin_lat0 * sin_c)
                    # where Python's math raises, the per-topic way (which then rejects the sample)
                    ok = not (_domain_error(sin_c, cc) or _domain_error(cos_c, cc) or _domain_error(lat, arg))
                else:
                    lat, lon = lat0, lon0
                _u(out, o + c[3], t, 8)
                _f64(out, o + c[4], lat * RAD_TO_DEG, s64, b64)
                _f64(out, o + c[5], lon * RAD_TO_DEG, s64, b64)
                ok = _f32(out, o + c[6], alt0_m - d_m, s32, b32) and ok
        elif k == SENSOR_COMBINED:
            ok = _f32(out, o + c[3], gx, s32, b32)
            ok = _f32(out, o + c[3] + 4, gy, s32, b32) and ok
            ok = _f32(out, o + c[3] + 8, gz, s32, b32) and ok
            _u(out, o + c[4], dt, 4)
            ok = _f32(out, o + c[5], ax, s32, b32) and ok
            ok = _f32(out, o + c[5] + 4, ay, s32, b32) and ok
            ok = _f32(out, o + c[5] + 8, az, s32, b32) and ok
            _u(out, o + c[6], dt, 4)
        elif k == LPV_SCHEDULE:
            if rho.size != 8:
                ok = False
            else:
                for i in range(8):  # rho and gain_norm: 9 consecutive floats
                    ok = _stage(st32, i, rho[i]) and ok
                ok = _stage(st32, 8, gain) and ok
                _put(out, o + c[3], stb, 9)
                out[o + c[5]] = 1 if outside else 0
        else:
            if q.size != 4 or om.size != 3 or pos.size != 3 or vel.size != 3 or rot.size != 4 \
                    or xref.size != 12 or pre.size != 4:
                ok = False
            else:
                # fast_step._design_state_values, its operations in its order
                w, x, y, z = q[0], q[1], q[2], q[3]
                nq = math.sqrt(w * w + x * x + y * y + z * z)
                if not (math.isfinite(nq) and nq > 1e-9):
                    ok = False  # the design state's NaN case: the per-topic way
                else:
                    p, qq, r = om[0], om[1], om[2]
                    w, x, y, z = w / nq, x / nq, y / nq, z / nq
                    phi = _atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
                    s = 2.0 * (w * y - z * x)
                    m = 1.0  # Python's max(-1.0, min(1.0, s))
                    if s < m:
                        m = s
                    lim = -1.0
                    if m > lim:
                        lim = m
                    theta = math.asin(lim)
                    psi = _atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
                    sf, cf = math.sin(phi), math.cos(phi)
                    ct, tt = math.cos(theta), math.tan(theta)
                    if ct == 0.0:  # Python's division raises: the per-topic way
                        ok = False
                    xs = geo[GEO_VALUES + 2:GEO_VALUES + 14]
                    xs[0] = -vel[2]
                    xs[1] = -pos[2]
                    xs[2] = p + sf * tt * qq + cf * tt * r
                    xs[3] = phi
                    xs[4] = cf * qq - sf * r
                    xs[5] = theta
                    xs[6] = (sf * qq + cf * r) / ct
                    xs[7] = psi
                    for i in range(4):
                        xs[8 + i] = rot[i]
                    for i in range(12):  # x_ref, x, error, w_rad_s: 40 consecutive floats
                        ok = _stage(st32, i, xref[i]) and ok
                    for i in range(12):
                        ok = _stage(st32, 12 + i, xs[i]) and ok
                    for i in range(12):
                        ok = _stage(st32, 24 + i, xs[i] - xref[i]) and ok
                    for i in range(4):
                        ok = _stage(st32, 36 + i, pre[i]) and ok
                    _put(out, o + c[3], stb, 40)
                    out[o + c[7]] = scheme
        if ok:
            o += size
            done |= 1 << k
        ends[k] = o
    return done | (o << N_SLOTS)


_ready = False


def ready() -> None:
    """`warm_up()` once, then no more compiling: `encode_group` takes only the types it was made
    for (a float32 or 2-D array raises TypeError instead of compiling a float32 version)."""
    global _ready
    if not _ready:
        warm_up()
        encode_group.disable_compile()
        _ready = True


def warm_up() -> None:
    """Compile (or load from the cache) the kernel."""
    z = np.zeros
    tab = z((TAB_ROWS, N_COLUMNS), np.int64)
    tab[:N_SLOTS, 0], tab[:N_SLOTS, 1] = 1024, 200
    encode_group(z(2048, np.uint8), tab, (1 << N_SLOTS) - 1, 1, np.array([1.0, 0, 0, 0]), z(3), z(3), z(3), z(4),
                 z(4), z(8), z(12), z(3), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, True)
