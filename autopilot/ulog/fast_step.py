"""A control step's samples encoded the fast way (docs/logs.md, "Encoding cost per step").

A `StepPlan` is a step plan as `Logger.write_step` takes it (the readable `(topic, build)` pairs,
which stay the reference) that also names, for some of its topics, a *fast builder factory*, and
optionally a `prepare(args)` whose value every fast builder of the step gets (conversions the
step's topics share, done once):

    factory(topic, msg_id, build, context) -> fast
    fast(t, args, prepared) -> bytes | None

`topic` and `msg_id` are the file's subscription, `build` the readable builder of that plan entry,
`context` the session's derive context (the LPV box). `fast` returns the complete 'D' message of
the sample `build(*args)` describes, or None where `build` logs nothing. It reads the same
attributes and does the same arithmetic as the readable builder; what it leaves out cannot change
a byte: the `float()` of a value bound for a float field (`struct.pack` converts a number exactly
as `float()` does, and raises for anything else), the tuples of `vehicle_topics`, the reordering
of `Topic.pack` and the bookkeeping of `SessionEncoder.sample`. When `fast` raises, the logger
encodes that sample the readable way, which then logs it or counts it as it always did.

Two kinds of fast builders:
- `readable`: the readable builder, then the topic's generated `Topic.data_packer` (one call and
  one `struct.pack` instead of `sample`); for the topics logged every 10 ms or less often.
- the per-step topics' own (`@wire(signature)`): one `WireStruct.pack` of the values in wire
  order, the fixed runs passed as pre-packed bytes, the few functions they need written out
  (the design state, the projection: copies of `autopilot.control.state.design_state_values`
  and `quadrotor.frames.geodetic_from_ned`, tested equal to the float). The signature is the
  layout the builder is written for; a topic whose layout differs (a registry change) gets
  `readable` instead.

`compile_plan(plan, session)` binds the factories to one file's subscriptions (once per file), and
for a plan with `group` set (`CONTROL_STEP_PLAN`) a `StepGroup`: the eight frequent topics that
`autopilot.ulog.step_kernel` writes in one compiled call from the step's arrays, the fast
builders above then being what the logger falls back on for a topic the kernel leaves out.
tests/ulog/test_fast_step.py compares both ways byte for byte on random steps.
"""
from __future__ import annotations

import dataclasses
import math
import operator
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from autopilot.control.state import design_state_values
from autopilot.ulog import step_kernel as sk
from autopilot.ulog import vehicle_topics as vt
from autopilot.ulog.format import UlogEncodeError
from autopilot.ulog.registry import N_DOMINANT_VERTICES, TopicId
from autopilot.control.interface import ControlOutput
from autopilot.estimation.interface import EstimatorHealth
from autopilot.ulog.topic import DATA_TYPE, FieldKind, Topic, WireStruct
from quadrotor.frames import EARTH_RADIUS_M, GeodeticOrigin

NAN = math.nan
D = DATA_TYPE
Fast = Callable[[int, tuple, Any], "bytes | None"]
Factory = Callable[[Topic, int, Callable[..., Any], Any], Fast]

_NDARRAY = np.ndarray
_F64 = np.dtype(np.float64)


class StepPlan(tuple):
    """`(topic, build)` pairs (a plain step plan, iterated as one) plus `fast`: {topic: factory}
    for the topics that have a fast builder, and `prepare(args)` (must not raise) or None."""

    fast: Mapping[int, Factory]
    prepare: Callable[[tuple], Any] | None
    group: bool  # its per-step topics go through `StepGroup` (the plan is `CONTROL_STEP_PLAN`'s kind)

    def __new__(cls, pairs: Sequence[tuple[int, Callable[..., Any]]], fast: Mapping[int, Factory],
                prepare: Callable[[tuple], Any] | None = None, group: bool = False) -> "StepPlan":
        self = super().__new__(cls, pairs)
        self.fast, self.prepare, self.group = dict(fast), prepare, group
        return self


def compile_plan(plan: Sequence, session) -> tuple[Callable[[tuple], Any] | None, tuple, Any] | None:
    """(prepare, entries, group): `entries` holds (topic, fast, build, slot) for each entry of
    `plan`, `fast` None where the plan has no factory, the file does not subscribe the topic or its
    messages cannot be generated (the readable way then), `slot` the topic's slot in `group` (a
    `StepGroup`, for a plan whose `group` is set; -1: not in it). None for a plan naming a topic
    the file does not have (the readable loop counts it)."""
    factories = getattr(plan, "fast", {})
    entries = []
    for topic, build in plan:
        if type(topic) is not int and not isinstance(topic, TopicId) or not 0 <= topic < len(session.topics):
            return None
        factory, msg_id, fast = factories.get(topic), session.msg_ids.get(topic), None
        if factory is not None and msg_id is not None:
            try:
                fast = factory(session.topics[topic], msg_id, build, session.start.box)
            except UlogEncodeError:
                fast = None
        entries.append((topic, fast, build))
    group = None
    if getattr(plan, "group", False):
        topics = [topic for topic, _, _ in entries]
        if len(set(topics)) == len(topics):  # each topic once
            try:
                group = StepGroup(session, [topic for topic, fast, _ in entries if fast is not None])
            except Exception:  # pragma: no cover - a layout the kernel cannot take: the per-topic way
                group = None
            if group is not None:
                order = [group.slot_of[topic] for topic in topics if topic in group.slot_of]
                if not order or order != sorted(order):  # the kernel writes its slots in plan order
                    group = None
    slots = group.slot_of if group is not None else {}
    return (getattr(plan, "prepare", None), tuple((topic, fast, build, slots.get(topic, -1))
                                                  for topic, fast, build in entries), group)


_CACHE: dict[tuple[str, int, int], tuple[Topic, Any]] = {}


def _cached(kind: str, topic: Topic, msg_id: int, make: Callable[[int], Any]) -> Any:
    """`make(msg_id)` once per process and topic (a new file generates nothing again)."""
    key = (kind, id(topic), msg_id)
    hit = _CACHE.get(key)
    if hit is None or hit[0] is not topic:
        hit = _CACHE[key] = (topic, make(msg_id))
    return hit[1]


def data_packer(topic: Topic, msg_id: int) -> Callable[..., bytes]:
    return _cached("data", topic, msg_id, topic.data_packer)


def wire_struct(topic: Topic, msg_id: int) -> WireStruct:
    return _cached("wire", topic, msg_id, topic.wire_struct)


def wire(signature: str) -> Callable[[Callable[..., Fast]], Factory]:
    """A factory `f(ws, build, topic, context)` that packs with `WireStruct` `ws` in the layout
    `signature` (`WireStruct.signature`); `readable` for a topic laid out otherwise."""
    def decorate(factory: Callable[..., Fast]) -> Factory:
        def checked(topic: Topic, msg_id: int, build, context) -> Fast:
            ws = wire_struct(topic, msg_id)
            if ws.signature != signature:
                return readable(topic, msg_id, build, context)
            return factory(ws, build, topic, context)
        checked.__doc__, checked.__name__, checked.signature = factory.__doc__, factory.__name__, signature
        return checked
    return decorate


def state_floats(args: tuple) -> tuple | None:
    """`CONTROL_STEP_PLAN`'s `prepare`: the step's VehicleState (`args[0]`) as Python floats,
    (q, omega, pos, vel) lists, for all the topics of the step; None unless the four are float64
    ndarrays (each builder then converts as the readable one does). Never raises."""
    try:
        state = args[0]
        q, omega, pos, vel = state.q_ned_frd, state.omega_frd_rad_s, state.pos_ned_m, state.vel_ned_m_s
    except Exception:  # not a state: the builders' own conversions say what happens
        return None
    if (type(q) is _NDARRAY and type(omega) is _NDARRAY and type(pos) is _NDARRAY and type(vel) is _NDARRAY
            and q.dtype is _F64 and omega.dtype is _F64 and pos.dtype is _F64 and vel.dtype is _F64):
        return q.tolist(), omega.tolist(), pos.tolist(), vel.tolist()
    return None


def _entries(v) -> Sequence:
    """A small vector's entries for float fields: a tuple or list as it is, an ndarray's `tolist()`,
    anything else through `vehicle_topics._f`."""
    kind = type(v)
    if kind is tuple or kind is list:
        return v
    if kind is _NDARRAY:
        return v.tolist()
    return vt._f(v)


def _origin_terms(origin: GeodeticOrigin) -> tuple[float, ...]:
    """What `quadrotor.frames.geodetic_from_ned` computes from the reference point alone: lat0,
    lon0 [rad], the sine and cosine of lat0, alt0."""
    lat0, lon0 = math.radians(origin.lat_deg), math.radians(origin.lon_deg)
    return lat0, lon0, math.sin(lat0), math.cos(lat0), origin.alt_amsl_m


def _design_state_values(floats: tuple | None, state) -> list[float]:
    """`autopilot.control.state.design_state_values(state)` from `state_floats`'s lists, its
    operations in its order (with `quadrotor.frames.euler_zyx_from_quat_wxyz` and
    `euler_rates_from_body_rates_floats` written out); without them, or for a degenerate
    quaternion, that function itself."""
    if floats is None:
        return design_state_values(state)
    (w, x, y, z), (p, q, r), pos, vel = floats
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(n) and n > 1e-9):
        return design_state_values(state)
    w, x, y, z = w / n, x / n, y / n, z / n
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    sf, cf = math.sin(phi), math.cos(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return [-vel[2], -pos[2], p + sf * tt * q + cf * tt * r, phi, cf * q - sf * r, theta, (sf * q + cf * r) / ct, psi]


# ---- factories: the builders of `autopilot.ulog.step_plan.CONTROL_STEP_PLAN`; `args` is the step's
# (state, setpoint, output, imu, health, compute_us, period_us, ctx), `f` its `state_floats`

def readable(topic: Topic, msg_id: int, build, context) -> Fast:
    """Any topic: the readable builder, then the generated packer instead of `SessionEncoder.sample`."""
    pack, derive = data_packer(topic, msg_id), topic.derive

    def fast(t, args, f):
        values = build(*args)
        if values is None:
            return None
        if type(values) is not tuple and type(values) is not list:
            raise TypeError("not a tuple")  # the readable way decides what it is
        if derive is None:
            return pack(t, *values)
        return pack(t, *values, *derive(values, context))
    fast.plain = True  # does not read the step's `prepare` value
    return fast


@wire("timestamp timestamp_sample q *")
def attitude(ws, build, topic, context) -> Fast:
    pack, n, mid, (k0,) = ws.pack, ws.size, ws.msg_id, ws.fixed

    def fast(t, args, f):
        w, x, y, z = f[0] if f is not None else vt._f(args[0].q_ned_frd)
        return pack(n, D, mid, t, t, w, x, y, z, k0)
    return fast


@wire("timestamp timestamp_sample xyz *")
def angular_velocity(ws, build, topic, context) -> Fast:
    pack, n, mid, (k0,) = ws.pack, ws.size, ws.msg_id, ws.fixed

    def fast(t, args, f):
        p, q, r = f[1] if f is not None else vt._f(args[0].omega_frd_rad_s)
        return pack(n, D, mid, t, t, p, q, r, k0)
    return fast


@wire("timestamp timestamp_sample ref_timestamp ref_lat ref_lon x y z * vx vy vz z_deriv * ax ay az heading * "
      "ref_alt * eph epv * xy_valid z_valid v_xy_valid v_z_valid * xy_global z_global *")
def local_position(ws, build, topic, context) -> Fast:
    """`step_plan._local_position` (`vehicle_topics.local_position` with the health's accuracies)."""
    pack, n, mid, (k0, k1, k2, k3, k4, k5, k6) = ws.pack, ws.size, ws.msg_id, ws.fixed
    atan2, nan = math.atan2, NAN

    def fast(t, args, f):
        health, ctx = args[4], args[7]
        if health is not None:
            eph, epv = health.pos_horiz_accuracy_m, health.pos_vert_accuracy_m
        else:
            eph = epv = nan
        if f is not None:
            (w, qx, qy, qz), _, (x, y, z), (vx, vy, vz) = f
        else:
            state = args[0]
            x, y, z = vt._f(state.pos_ned_m)
            vx, vy, vz = vt._f(state.vel_ned_m_s)
            w, qx, qy, qz = vt._f(state.q_ned_frd)
        heading = atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))  # ZYX yaw
        origin = ctx.origin
        if origin is None:
            ref_us, lat, lon, alt, known = 0, nan, nan, nan, False
        else:
            ref_us, lat, lon, alt, known = (int(ctx.origin_time_us), origin.lat_deg, origin.lon_deg,
                                            origin.alt_amsl_m, True)
        return pack(n, D, mid, t, t, ref_us, lat, lon, x, y, z, k0, vx, vy, vz, vz, k1, nan, nan, nan, heading, k2,
                    alt, k3, eph, epv, k4, True, True, True, True, k5, known, known, k6)
    return fast


@wire("timestamp timestamp_sample lat lon alt * eph epv * lat_lon_valid alt_valid *")
def global_position(ws, build, topic, context) -> Fast:
    """`vehicle_topics.global_position(state, ctx.origin)`; a `GeodeticOrigin`'s projection of
    the position's floats with the origin's terms computed once per origin (it is frozen)."""
    pack, n, mid, (k0, k1, k2) = ws.pack, ws.size, ws.msg_id, ws.fixed
    nan, sqrt, sin, cos, asin, atan2, degrees = NAN, math.sqrt, math.sin, math.cos, math.asin, math.atan2, math.degrees
    cache: list = [None, None]  # the origin, its `_origin_terms`

    def fast(t, args, f):
        origin = args[7].origin
        if origin is None:
            return None
        if f is None or type(origin) is not GeodeticOrigin:
            lat, lon, alt = origin.to_geodetic(args[0].pos_ned_m)
            return pack(n, D, mid, t, t, lat, lon, alt, k0, nan, nan, k1, True, True, k2)
        if origin is not cache[0]:
            cache[0], cache[1] = origin, _origin_terms(origin)
        lat0, lon0, sin_lat0, cos_lat0, alt0_m = cache[1]
        n_m, e_m, d_m = f[2]  # quadrotor.frames.geodetic_from_ned, its operations in its order:
        x_rad, y_rad = n_m / EARTH_RADIUS_M, e_m / EARTH_RADIUS_M
        c = sqrt(x_rad * x_rad + y_rad * y_rad)
        if c > 0.0:
            sin_c, cos_c = sin(c), cos(c)
            lat = asin(cos_c * sin_lat0 + x_rad * sin_c * cos_lat0 / c)
            lon = lon0 + atan2(y_rad * sin_c, c * cos_lat0 * cos_c - x_rad * sin_lat0 * sin_c)
        else:
            lat, lon = lat0, lon0
        return pack(n, D, mid, t, t, degrees(lat), degrees(lon), alt0_m - d_m, k0, nan, nan, k1, True, True, k2)
    return fast


@wire("timestamp gyro_rad gyro_integral_dt * accelerometer_m_s2 accelerometer_integral_dt *")
def sensor_combined(ws, build, topic, context) -> Fast:
    pack, n, mid, (k0, k1) = ws.pack, ws.size, ws.msg_id, ws.fixed

    def fast(t, args, f):
        imu = args[3]
        if imu is None:
            return None
        gyro, accel, period = imu.gyro_frd_rad_s, imu.accel_frd_m_s2, args[7].imu_period_us
        dt = int(period) if period > 0 else 0
        gx, gy, gz = gyro if type(gyro) is tuple else _entries(gyro)
        ax, ay, az = accel if type(accel) is tuple else _entries(accel)
        return pack(n, D, mid, t, gx, gy, gz, dt, k0, ax, ay, az, dt, k1)
    return fast


@wire("timestamp rho gain_norm vertex_weight vertex_index outside_box")
def lpv_schedule(ws, build, topic, context) -> Fast:
    """`vehicle_topics.lpv_schedule` and the topic's derived vertices (from the same values)."""
    pack, n, mid, derive, k = ws.pack, ws.size, ws.msg_id, topic.derive, N_DOMINANT_VERTICES
    # no box: the vertices are unknown whatever rho is (`registry._schedule_vertices`), once
    unknown = derive((NAN,) * topic.n_live, None) if context is None else None
    if unknown is not None:
        w0, w1, w2, w3, i0, i1, i2, i3 = (*unknown[k:], *unknown[:k]) if len(unknown) == 2 * k == 8 else (None,) * 8

    def fast(t, args, f):
        out = args[2]
        if out is None:
            return None
        rho = out.rho
        r0, r1, r2, r3, r4, r5, r6, r7 = rho = rho.tolist() if type(rho) is _NDARRAY and rho.dtype is _F64 else vt._f(rho)
        outside, gain = bool(out.rho_outside_box), float(getattr(out, "gain_norm", NAN))
        if unknown is None:
            vertices = derive((*rho, outside, gain), context)  # (index, ..., weight, ...)
            return pack(n, D, mid, t, *rho, gain, *vertices[k:], *vertices[:k], outside)
        return pack(n, D, mid, t, r0, r1, r2, r3, r4, r5, r6, r7, gain, w0, w1, w2, w3, i0, i1, i2, i3, outside)
    return fast


@wire("timestamp x_ref x error w_rad_s scheme")
def lpv_reference(ws, build, topic, context) -> Fast:
    """`step_plan._reference`: x = ControlOutput.x_aug or the design state and the rotor commands,
    error = ControlOutput.error or x - x_ref (an x_aug or error other than a float64 array goes
    through the readable builder)."""
    pack, n, mid, sub = ws.pack, ws.size, ws.msg_id, operator.sub
    given = data_packer(topic, ws.msg_id)

    def fast(t, args, f):
        out = args[2]
        if out is None:
            return None
        x_aug, error = getattr(out, "x_aug", None), getattr(out, "error", None)
        if x_aug is None:
            x = _design_state_values(f, args[0]) + out.rotor_omega_cmd_rad_s.tolist()
        elif type(x_aug) is _NDARRAY and x_aug.dtype is _F64:
            x = x_aug.tolist()
        else:
            return given(t, *build(*args))
        x_ref = out.x_ref.tolist()
        if error is None:
            error = map(sub, x, x_ref)
        elif type(error) is _NDARRAY and error.dtype is _F64:
            error = error.tolist()
        else:
            return given(t, *build(*args))
        return pack(n, D, mid, t, *x_ref, *x, *error, *_entries(out.prefilter_input_rad_s), int(args[7].scheme))
    return fast


def attitude_setpoint(topic: Topic, msg_id: int, build, context) -> Fast:
    """`step_plan._attitude_setpoint`: `quadrotor.frames.quat_from_euler_zyx` written out (its
    operations in its order, on Python floats instead of an array: the same doubles) and the
    collective of `step_plan._collective` (the same list, `sum` and division)."""
    if topic.derive is not None:  # pragma: no cover - a layout this builder is not written for
        return readable(topic, msg_id, build, context)
    pack, cos, sin, nan = data_packer(topic, msg_id), math.cos, math.sin, NAN

    def fast(t, args, f):
        sp, out = args[1], args[2]
        phi, theta, psi = sp.phi_rad, sp.theta_rad, sp.psi_rad
        cr, sr = cos(0.5 * phi), sin(0.5 * phi)
        cp, sp_ = cos(0.5 * theta), sin(0.5 * theta)
        cy, sy = cos(0.5 * psi), sin(0.5 * psi)
        rates = sp.body_rate_ff_rad_s
        yaw_ff = rates[2] if rates is not None else 0.0
        if out is None:
            collective = nan
        else:
            omega_max = args[7].omega_max_rad_s
            c = [w / omega_max for w in out.rotor_omega_cmd_rad_s.tolist()]
            collective = sum(c) / len(c)
        return pack(t, float(phi), float(theta), float(psi), float(yaw_ff), cr * cp * cy + sr * sp_ * sy,
                    sr * cp * cy - cr * sp_ * sy, cr * sp_ * cy + sr * cp * sy, cr * cp * sy - sr * sp_ * cy,
                    0.0, 0.0, -float(collective))
    fast.plain = True
    return fast


def estimator_status(topic: Topic, msg_id: int, build, context) -> Fast:
    """`vehicle_topics.estimator_status(health)` with the flags as `EstimatorHealth.flag_bits` (the
    same bits, without `enum.IntFlag`'s arithmetic); another health type the readable way."""
    plain = readable(topic, msg_id, build, context)
    if topic.derive is not None:  # pragma: no cover - a layout this builder is not written for
        return plain
    pack = data_packer(topic, msg_id)

    def fast(t, args, f):
        h = args[4]
        if type(h) is not EstimatorHealth:
            return plain(t, args, f)  # None, or another type: its own `flags`
        flags = h.flag_bits
        return pack(t, float(h.pos_horiz_accuracy_m), float(h.pos_vert_accuracy_m), float(h.mag_ratio),
                    float(h.vel_ratio), float(h.pos_horiz_ratio), float(h.pos_vert_ratio), flags & 0xFFFF)
    fast.plain = True
    return fast


def estimator_innovations(topic: Topic, msg_id: int, build, context) -> Fast:
    """The readable builder's values kept while `health.innovations` is the same tuple (the EKF
    hands the same object until a value changes; a tuple of (str, float) pairs cannot change)."""
    if topic.derive is not None:  # pragma: no cover - a layout this builder is not written for
        return readable(topic, msg_id, build, context)
    pack = data_packer(topic, msg_id)
    cache: list = [None, None]  # the innovations tuple, the builder's values for it

    def fast(t, args, f):
        h = args[4]
        if h is None:
            return None
        innovations = h.innovations
        if innovations is not cache[0] or cache[0] is None:
            values = build(*args)
            if type(values) is not tuple and type(values) is not list:
                raise TypeError("not a tuple")  # the readable way decides what it is
            immutable = type(innovations) is tuple and all(
                type(p) is tuple and len(p) == 2 and type(p[0]) is str and type(p[1]) is float for p in innovations)
            if not immutable:
                return pack(t, *values)
            cache[0], cache[1] = innovations, tuple(values)
        return pack(t, *cache[1])
    fast.plain = True
    return fast


CONTROL_STEP_FAST: dict[int, Factory] = {
    TopicId.VEHICLE_ATTITUDE: attitude,
    TopicId.VEHICLE_ANGULAR_VELOCITY: angular_velocity,
    TopicId.VEHICLE_LOCAL_POSITION: local_position,
    TopicId.VEHICLE_GLOBAL_POSITION: global_position,
    TopicId.SENSOR_COMBINED: sensor_combined,
    TopicId.LPV_SCHEDULE: lpv_schedule,
    TopicId.LPV_REFERENCE: lpv_reference,
    TopicId.VEHICLE_ATTITUDE_SETPOINT: attitude_setpoint,
    TopicId.ESTIMATOR_STATUS: estimator_status,
    TopicId.ESTIMATOR_INNOVATIONS: estimator_innovations,
    **{topic: readable for topic in (
        TopicId.VEHICLE_RATES_SETPOINT, TopicId.ACTUATOR_MOTORS, TopicId.ACTUATOR_OUTPUTS, TopicId.VEHICLE_STATUS,
        TopicId.OFFBOARD_CONTROL_MODE, TopicId.LPV_LOOP)},
}


# ---- the whole step's per-step topics in one compiled call (`autopilot.ulog.step_kernel`) -----------

_GROUP_TOPICS = (  # (topic, slot, the wire layout the kernel is written for: the factory's signature)
    (TopicId.VEHICLE_ATTITUDE, sk.ATTITUDE, attitude.signature),
    (TopicId.VEHICLE_RATES_SETPOINT, sk.RATES_SETPOINT, "timestamp roll pitch yaw thrust_body *"),
    (TopicId.VEHICLE_ANGULAR_VELOCITY, sk.ANGULAR_VELOCITY, angular_velocity.signature),
    (TopicId.VEHICLE_LOCAL_POSITION, sk.LOCAL_POSITION, local_position.signature),
    (TopicId.VEHICLE_GLOBAL_POSITION, sk.GLOBAL_POSITION, global_position.signature),
    (TopicId.SENSOR_COMBINED, sk.SENSOR_COMBINED, sensor_combined.signature),
    (TopicId.LPV_SCHEDULE, sk.LPV_SCHEDULE, lpv_schedule.signature),
    (TopicId.LPV_REFERENCE, sk.LPV_REFERENCE, lpv_reference.signature),
)
_ATT, _RATES, _ANG, _LOCAL, _GLOBAL, _SENSOR, _SCHEDULE, _REFERENCE = (1 << k for k in range(sk.N_SLOTS))
_NAN3 = np.full(3, NAN)
_TRUE4 = (True,) * 4
_CONSECUTIVE = {  # slot: (field, next field, floats in the first) that the kernel writes as one run
    sk.RATES_SETPOINT: (("roll", "pitch", 1), ("pitch", "yaw", 1), ("yaw", "thrust_body", 1)),
    sk.LPV_SCHEDULE: (("rho", "gain_norm", 8),),
    sk.LPV_REFERENCE: (("x_ref", "x", 12), ("x", "error", 12), ("error", "w_rad_s", 12)),
}
_OUTPUT_EXTRAS = {f.name for f in dataclasses.fields(ControlOutput)} & {"x_aug", "error", "gain_norm"}
_F64_ARRAY_1D = np.zeros(1)  # a stand-in for arrays a step does not have (no ControlOutput)


def _token_offsets(topic: Topic) -> dict[str, int]:
    """Byte offset of each non-fixed wire field in the whole 'D' message (header included)."""
    offsets, o = {}, 5
    for f in topic.wire:
        if f.kind is FieldKind.PADDING:
            continue
        offsets.setdefault(f.name, o)
        o += f.size
    return offsets


def _template(topic: Topic, ws: WireStruct, constants: Mapping[str, Any]) -> bytes:
    """`ws`'s message with `constants` in their fields (a tuple for an array), zeros in the others."""
    width = {f.name: f.width for f in topic.wire}
    values, fixed = [], iter(ws.fixed)
    for token in ws.signature.split():
        if token == "*":
            values.append(next(fixed))
            continue
        v = constants.get(token, 0)
        values += list(v) if isinstance(v, tuple) else [v] * width[token]
    return ws.pack(ws.size, D, ws.msg_id, *values)


class StepGroup:
    """The topics of a file that `step_kernel.encode_group` encodes, bound to its subscriptions.
    `encode(t, args, mask)` -> the mask of slots encoded plus their bytes << `n_slots` (their
    messages in `view`, slot k ending at `ends[k]`); 0 when the step's values are not all of the
    kernel's types."""

    def __init__(self, session, plan_topics: Sequence[int]) -> None:
        sk.ready()
        self.kernel = sk.encode_group
        self.slot_of: dict[int, int] = {}
        tab = np.zeros((sk.TAB_ROWS, sk.N_COLUMNS), np.int64)
        templates = []
        box = session.start.box
        for topic, slot, signature in _GROUP_TOPICS:
            msg_id = session.msg_ids.get(topic)
            if msg_id is None or topic not in plan_topics or (topic == TopicId.LPV_SCHEDULE and box is not None):
                continue
            t = session.topics[topic]
            try:
                ws = wire_struct(t, msg_id)
            except UlogEncodeError:
                continue
            if ws.signature != signature or (slot == sk.GLOBAL_POSITION and sk.EARTH_RADIUS_M != EARTH_RADIUS_M):
                continue
            constants: dict[str, Any] = {"ax": NAN, "ay": NAN, "az": NAN, "eph": NAN, "epv": NAN}
            constants.update(dict(zip(("xy_valid", "z_valid", "v_xy_valid", "v_z_valid"), _TRUE4)))
            constants.update(lat_lon_valid=True, alt_valid=True)
            if topic == TopicId.LPV_SCHEDULE:
                unknown = t.derive((NAN,) * t.n_live, None)
                k = N_DOMINANT_VERTICES
                if len(unknown) != 2 * k:
                    continue
                constants.update(vertex_weight=tuple(unknown[k:]), vertex_index=tuple(unknown[:k]))
            offsets = _token_offsets(t)
            if any(offsets[b] - offsets[a] != 4 * n for a, b, n in _CONSECUTIVE.get(slot, ())):
                continue  # the kernel writes these runs of floats in one copy
            tab[slot, 1] = 3 + ws.size
            tab[slot, 2:2 + len(sk.TOKENS[slot])] = [offsets[name] for name in sk.TOKENS[slot]]
            templates.append((slot, _template(t, ws, constants)))
            self.slot_of[topic] = slot
        size = sum(len(m) for _, m in templates)  # the messages, then the templates
        self.out = np.zeros(2 * size, np.uint8)
        o = size
        for slot, message in templates:
            tab[slot, 0] = o
            self.out[o:o + len(message)] = np.frombuffer(message, np.uint8)
            o += len(message)
        self.tab = tab
        self.view = memoryview(self.out)
        self.ends = tab[sk.N_SLOTS, :sk.N_SLOTS]
        self.geo = tab[sk.N_SLOTS + 1:].view(np.float64).reshape(-1)  # the kernel's `geo`
        self.schedule: Any = None  # the logger's, for this file and plan
        self.n_slots, self.all_slots = sk.N_SLOTS, (1 << sk.N_SLOTS) - 1
        self._ctx: Any = None
        self._ctx_off = 0
        self._none = (_F64_ARRAY_1D,) * 4

    def _terms(self, ctx) -> int:
        """What the kernel takes from a StepContext: the mask of the slots it rules out; its
        origin's values written into `geo`, ref_us, dt and the scheme into `tab`
        (`step_kernel.TERMS`); once per context (a NamedTuple: the vehicle builds a new one when a
        value changes; an origin is frozen)."""
        off = 0
        origin, ref_us = ctx.origin, 0
        values = [NAN] * 8 + [0.0, NAN]
        if origin is None:
            off |= _GLOBAL  # no global position
        elif type(origin) is GeodeticOrigin and type(origin.lat_deg) is float and type(origin.lon_deg) is float \
                and type(origin.alt_amsl_m) is float:
            values = [origin.lat_deg, origin.lon_deg, origin.alt_amsl_m, *_origin_terms(origin), 1.0, NAN]
            ref_us = int(ctx.origin_time_us)
            if not 0 <= ref_us < 1 << 63:
                off |= _LOCAL
                ref_us = 0
        else:
            off |= _LOCAL | _GLOBAL
        period = ctx.imu_period_us
        dt = int(period) if period > 0 else 0
        if not 0 <= dt < 1 << 32:
            off |= _SENSOR
            dt = 0
        scheme = int(ctx.scheme)
        if not 0 <= scheme <= 255:
            off |= _REFERENCE
            scheme = 0
        omega_max = ctx.omega_max_rad_s
        if type(omega_max) is float:
            values[9] = omega_max
        else:
            off |= _RATES
        self.geo[:sk.GEO_VALUES] = values
        self.tab[sk.N_SLOTS, sk.TERMS:sk.TERMS + 3] = ref_us, dt, scheme
        self._ctx, self._ctx_off = ctx, off
        return off

    def encode(self, t: int, args: tuple, mask: int) -> int:
        """`step_kernel.encode_group`'s result for the slots in `mask`: the mask of those written
        plus their bytes << `n_slots`. Never raises: 0 when anything is not as the kernel expects
        (the per-topic way then)."""
        try:
            state, sp, out, imu, health, compute_us, period_us, ctx = args
            if not 0 <= t < 1 << 63:
                return 0
            mask &= ~(self._ctx_off if ctx is self._ctx else self._terms(ctx))
            if health is None:
                eph = epv = NAN
            else:
                eph, epv = health.pos_horiz_accuracy_m, health.pos_vert_accuracy_m
                if not (type(eph) is float and type(epv) is float):
                    mask &= ~_LOCAL
                    eph = epv = NAN
            gx = gy = gz = ax = ay = az = 0.0
            if imu is None:
                mask &= ~_SENSOR
            elif mask & _SENSOR:
                gyro, accel = imu.gyro_frd_rad_s, imu.accel_frd_m_s2
                if type(gyro) is tuple and type(accel) is tuple and len(gyro) == 3 == len(accel):
                    gx, gy, gz = gyro
                    ax, ay, az = accel
                    if not (type(gx) is float and type(gy) is float and type(gz) is float and type(ax) is float
                            and type(ay) is float and type(az) is float):
                        mask &= ~_SENSOR
                        gx = gy = gz = ax = ay = az = 0.0
                else:
                    mask &= ~_SENSOR
            outside = has_output = False
            if type(out) is ControlOutput and not _OUTPUT_EXTRAS:
                rot, pre, rho, xref = out.rotor_omega_cmd_rad_s, out.prefilter_input_rad_s, out.rho, out.x_ref
                outside, has_output = bool(out.rho_outside_box), True
            else:  # None while disarmed (the rates setpoint's collective is NaN then), or x_aug / error
                if out is not None:
                    mask &= ~_RATES
                mask &= ~(_SCHEDULE | _REFERENCE)
                rot, pre, rho, xref = self._none
            rates = _NAN3
            if mask & _RATES:
                rates = sp.body_rate_ff_rad_s
                if rates is None:
                    rates = _NAN3
                elif type(rates) is not np.ndarray or rates.dtype is not _F64:
                    mask &= ~_RATES
                    rates = _NAN3
            if not mask:
                return 0
            return self.kernel(self.out, self.tab, mask, t, state.q_ned_frd, state.omega_frd_rad_s, state.pos_ned_m,
                               state.vel_ned_m_s, rot, pre, rho, xref, rates, eph, epv, gx, gy, gz, ax, ay, az,
                               outside, has_output)
        except Exception:  # not the kernel's types: the per-topic way says what happens
            return 0
