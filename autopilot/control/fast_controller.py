"""The three schemes with their step compiled (`autopilot.control.fast_kernel`):
`FastFeedbackFeedforward`, `FastModelReference` (the rigid-body reference model) and
`FastModelMatching`, the controllers `make_controller` builds (`fast=False` gives the plain-float
classes, the readable references they are tested against in `tests/control/test_fast_controller.py`;
scheme 2 with the design-model reference has only its plain form).

The controller's state lives in one flat float64 array that the kernel advances; the attributes
the plain-float controller has stay readable and writable with the same meaning: the numpy ones
(`x`, `x_ref`, `u_ref`, `acc_ref`, `w_ref`, `prefilter.xu`, `_target`, `reference_model_state`,
`reference_input`) are views into the array, the others (`steps`, `invalid_input_count`,
`integral.xi`, `generator.p`, ...) are properties over it. `reset` is the plain one (it runs once
per arming). Inputs the kernel does not take (arrays that are not float64, setpoints with values
that are not numbers) go through the plain-float measurement and the "unusable setpoint" rule, as
before. The common setpoint (no rates, no references) goes into the buffer with one `struct` call
(numbers only; anything else takes `_pack`, float() of each value), the integrator tuple comes out
with another.
"""
from __future__ import annotations

import math
import struct

import numpy as np

from autopilot.control import fast_kernel as fk
from autopilot.control.feedback_feedforward import FeedbackFeedforward
from autopilot.control.lpv_controller import LpvController
from autopilot.control.integral import IntegralAction, IntegratorLimits
from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from autopilot.control.limits import ReferenceLimits
from autopilot.control.model_matching import ModelMatching
from autopilot.control.model_reference import ModelReference
from autopilot.control.prefilter import DiscretePrefilter
from autopilot.control.reference import ReferenceGenerator, SetpointTarget, Trajectory
from autopilot.lpv.options import CHANNELS
from autopilot.lpv.parameterisation import Parameterisation
from autopilot.lpv.symmetry import Symmetry, orbits, quadrotor_candidates
from quadrotor.airframe import VehicleParams
from quadrotor.state import VehicleState

_WARM = False
_PACK_HEAD = struct.Struct(f"{fk.SP_HEAD}d")  # a setpoint's head into the buffer in one C call
_SP_OFFSET = fk.B_SP * 8
_INT_STATE = [struct.Struct(f"{n}d") for n in range(5)]  # the integrators out of the buffer as a tuple
_INT_OFFSET = (fk.B_OUT + fk.N_OUT_FIXED) * 8
# read every step: globals are cheaper than the module's attributes
_kernel_step = fk.step
_SP_PACKED = fk.SP_PACKED
_F_MEASURED, _F_STATUS_SHIFT, _F_HOLD = fk.F_MEASURED, fk.F_STATUS_SHIFT, fk.F_HOLD
_CODE_SP_ACCEPTED, _CODE_OUTSIDE, _CODE_SCHED_OUTSIDE = fk.CODE_SP_ACCEPTED, fk.CODE_OUTSIDE, fk.CODE_SCHED_OUTSIDE
_CODE_INV_SAT, _CODE_FROZEN = fk.CODE_INV_SAT, fk.CODE_FROZEN
_ROT, _PRE, _RHO, _XREF = slice(0, 4), slice(4, 8), slice(8, 16), slice(16, 28)  # ControlOutput's views of out


class _Slot:
    """An attribute stored at S[index] of the owner's `_S` (as float, int or bool)."""

    def __init__(self, index: int, kind=float) -> None:
        self.index, self.kind = index, kind

    def __get__(self, obj, cls=None):
        return self if obj is None else self.kind(obj._S[self.index])

    def __set__(self, obj, value) -> None:
        obj._S[self.index] = value


class _ListSlot:
    """A list attribute stored at S[index:index + n] (n fixed, or the owner's `_n`)."""

    def __init__(self, index: int, n: int | None = None) -> None:
        self.index, self.n = index, n

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        n = self.n if self.n is not None else obj._n
        return obj._S[self.index:self.index + n].tolist()

    def __set__(self, obj, value) -> None:
        n = self.n if self.n is not None else obj._n
        obj._S[self.index:self.index + n] = value


class _Generator(ReferenceGenerator):
    """The reference generator with its state in S (its step is the kernel's)."""

    p, v, a, j = (_ListSlot(i, 4) for i in (fk.GP, fk.GV, fk.GA, fk.GJ))

    def __init__(self, S: np.ndarray, C: np.ndarray, limits: ReferenceLimits, dt_s: float) -> None:
        self._S, self._C = S, C
        super().__init__(limits, dt_s)

    def step(self, target: np.ndarray) -> None:
        fk.generator_step(self._S, self._C, np.ascontiguousarray(target, dtype=float))


class _SetpointTarget(SetpointTarget):
    altitude_m = _Slot(fk.ALT_TGT)

    def __init__(self, S: np.ndarray, limits: ReferenceLimits, dt_s: float) -> None:
        self._S = S
        super().__init__(limits, dt_s)


class _Integral(IntegralAction):
    xi = _ListSlot(fk.XI)
    frozen = _Slot(fk.FROZEN, bool)
    frozen_steps = _Slot(fk.FROZEN_STEPS, int)

    def __init__(self, S: np.ndarray, channels: tuple[str, ...], dt_s: float, limits: IntegratorLimits) -> None:
        self._S, self._n = S, len(channels)
        super().__init__(channels, dt_s, limits)

    def update(self, e_state: list[float], held: bool, saturated: bool) -> list[float]:
        xi = super().update(e_state, held, saturated)  # works on a copy of the stored xi
        self.xi = xi
        return xi


class _Prefilter(DiscretePrefilter):
    last_command = _ListSlot(fk.LASTCMD, 4)

    def __init__(self, S: np.ndarray, pole_rad_s: float, dt_s: float, omega_max_rad_s: float, *,
                 clip_input: bool) -> None:
        self._S = S
        super().__init__(pole_rad_s, dt_s, omega_max_rad_s, clip_input=clip_input)
        self.xu = S[fk.XU:fk.XU + 4]


class _Compiled:
    """The compiled step for an `LpvController` scheme class (module docstring); put before it in
    the bases."""

    steps = _Slot(fk.STEPS, int)
    invalid_input_count = _Slot(fk.INV_IN, int)
    invalid_setpoint_count = _Slot(fk.INV_SP, int)
    last_input_valid = _Slot(fk.IN_VALID, bool)
    _or_ref = _Slot(fk.OR_REF)
    _saturated = _Slot(fk.SAT, bool)

    def __init__(self, schedule, polytope, model, vehicle: VehicleParams, limits: ReferenceLimits, loop_hz: float,
                 trajectory: Trajectory | None = None, t0_us: int | None = None, feedforward: str = "rigid",
                 integrator_limits: IntegratorLimits = IntegratorLimits()):
        global _WARM
        if not _WARM:
            fk.warm_up()
            _WARM = True
        self._B = B = np.zeros(fk.B_WORK + 4096)  # work <= 112 + 64 + 4 (512 + 64) floats for any box
        self._S = S = B[fk.B_S:fk.B_C]
        super().__init__(schedule, polytope, model, vehicle, limits, loop_hz, trajectory=trajectory, t0_us=t0_us,
                         feedforward=feedforward, integrator_limits=integrator_limits)
        channels = self.integral.channels
        if len(channels) > 4 or schedule.n_u != 4 or schedule.n_x != 12 + len(channels):
            raise ValueError("the compiled step needs 4 inputs and 12 + n_int (<= 4) states")
        self._C = C = pack_constants(self)
        self.generator = _Generator(S, C, limits, self.dt_s)
        self.setpoint_target = _SetpointTarget(S, limits, self.dt_s)
        self.integral = _Integral(S, channels, self.dt_s, integrator_limits)
        pf = self.prefilter
        self.prefilter = _Prefilter(S, model.prefilter_pole_rad_s, self.dt_s, vehicle.omega_max_rad_s,
                                    clip_input=pf.clip_input)
        self.x, self.x_ref, self.u_ref = S[fk.X:fk.X + 8], S[fk.XR:fk.XR + 8], S[fk.UR:fk.UR + 4]
        self.acc_ref, self.w_ref = S[fk.AR:fk.AR + 4], S[fk.WR:fk.WR + 4]
        self._target = S[fk.TGT:fk.TGT + 20].reshape(4, 5)
        self._kr, self._sym = gain_tables(schedule, polytope.box.parameterisation, channels)
        self._n_out = fk.N_OUT_FIXED + len(channels)
        self._use_tables(self._kr, self._sym)
        self._none3 = np.zeros(3)
        self._none4 = np.zeros(4)
        self._n_int = len(channels)
        self._unpack_int = _INT_STATE[self._n_int].unpack_from

    def _use_tables(self, kr: np.ndarray, sym: np.ndarray) -> None:
        """Step with the gain tables (kr, sym): the buffer sized for them, the state kept."""
        self._kr, self._sym = kr, sym
        size = fk.buffer_size(kr, sym)
        if self._B.size < size:
            raise ValueError("the gain tables need a larger work buffer")
        self._B[fk.B_C:fk.B_SP] = self._C
        self._out = self._B[fk.B_OUT:fk.B_OUT + self._n_out]
        self._sp = self._B[fk.B_SP:fk.B_TGT]
        self._tgt = self._B[fk.B_TGT:fk.B_OUT]

    def reset(self, state: VehicleState, setpoint: AttitudeAltitudeSetpoint) -> None:
        super().reset(state, setpoint)
        if self._pack(self._setpoint) != fk.SP_PACKED:  # pragma: no cover - reset keeps finite setpoints only
            raise ValueError("unusable setpoint")
        self._S[fk.SPG:fk.SPG + fk.SP_LEN] = self._sp
        self._S[fk.FROZEN] = 0.0

    def step(self, state: VehicleState, setpoint: AttitudeAltitudeSetpoint) -> ControlOutput:
        hold = _F_HOLD if self._hold_integrators else 0
        arrays = (state.q_ned_frd, state.omega_frd_rad_s, state.pos_ned_m, state.vel_ned_m_s)
        B = self._B
        if self.trajectory is None:
            if (setpoint.body_rate_ff_rad_s is None and setpoint.attitude_reference is None
                    and setpoint.altitude_reference is None):
                alt = setpoint.altitude_m
                try:  # the common setpoint, numbers only: `_pack` in one C call
                    _PACK_HEAD.pack_into(B, _SP_OFFSET, setpoint.phi_rad, setpoint.theta_rad, setpoint.psi_rad,
                                         0.0 if alt is None else 1.0, 0.0 if alt is None else alt,
                                         setpoint.climb_rate_m_s, 0.0, 0.0, 0.0)
                    status = _SP_PACKED
                except struct.error:
                    status = self._pack(setpoint)
            else:
                status = self._pack(setpoint)
            flags = status << _F_STATUS_SHIFT | hold  # not measured
        else:
            self._measure_any(state, arrays)
            t_s = (int(state.time_us) - int(self.t0_us or 0)) * 1e-6 if self.last_input_valid else self.steps * self.dt_s
            self._tgt.reshape(4, 5)[:] = self.trajectory.derivatives(t_s)
            flags = 1 | fk.TARGET_GIVEN << _F_STATUS_SHIFT | hold
        try:
            code = _kernel_step(B, self._kr, self._sym, *arrays, flags)
        except TypeError:  # not float64 arrays: the plain-float measurement, then the kernel
            if not flags & _F_MEASURED:
                LpvController_measure(self, state)
            n3 = self._none3
            code = _kernel_step(B, self._kr, self._sym, self._none4, n3, n3, n3, flags | _F_MEASURED)
        if code & _CODE_SP_ACCEPTED:
            self._setpoint = setpoint
        outside = bool(code & _CODE_OUTSIDE)
        if outside:
            self.polytope.clip_count += 1
        sched = self.schedule
        sched.last_outside = last_outside = bool(code & _CODE_SCHED_OUTSIDE)
        if last_outside:
            sched.polytope.clip_count += 1
        self.inverse.saturated = bool(code & _CODE_INV_SAT)
        o = self._out.copy()
        return ControlOutput(o[_ROT], o[_PRE], o[_RHO], outside, o[_XREF], self._unpack_int(B, _INT_OFFSET),
                             bool(code & _CODE_FROZEN))

    # -- helpers --------------------------------------------------------------------------------
    def _measure_any(self, state: VehicleState, arrays) -> None:
        try:
            fk.measure(self._S, *arrays)
        except TypeError:
            LpvController_measure(self, state)

    def _pack(self, sp: AttitudeAltitudeSetpoint) -> int:
        """The setpoint into `_sp` (`fast_kernel.SP_*`): SP_PACKED, or SP_UNUSABLE when a value is
        not a number (`_setpoint_finite` is False for it; the kernel checks finiteness)."""
        alt, rates = sp.altitude_m, sp.body_rate_ff_rad_s
        att, alt_ref = sp.attitude_reference, sp.altitude_reference
        try:
            head = (float(sp.phi_rad), float(sp.theta_rad), float(sp.psi_rad), 0.0 if alt is None else 1.0,
                    0.0 if alt is None else float(alt), float(sp.climb_rate_m_s), 0.0 if rates is None else 1.0,
                    0.0 if att is None else 1.0, 0.0 if alt_ref is None else 1.0)
            if rates is None and att is None and alt_ref is None:
                _PACK_HEAD.pack_into(self._B, _SP_OFFSET, *head)
                return fk.SP_PACKED
            rv = None if rates is None else [float(v) for v in rates]
            av = None if att is None else [float(v) for row in att for v in row]
            lv = None if alt_ref is None else [float(v) for v in alt_ref]
        except (TypeError, ValueError):
            return fk.SP_UNUSABLE
        self._sp[:fk.SP_HEAD] = head
        # the shapes the plain `SetpointTarget.update` needs (it raises on others, once finite)
        finite = all(math.isfinite(v) for v in (*head, *(rv or ()), *(av or ()), *(lv or ())))
        if rv is not None:
            if len(rv) != 3 and finite:
                raise ValueError(f"body_rate_ff_rad_s needs 3 values, got {len(rv)}")
            self._sp[fk.SP_RATES:fk.SP_RATES + 3] = rv if len(rv) == 3 else math.nan
        if av is not None:
            buf = self._sp[fk.SP_ATT_REF:fk.SP_ATT_REF + 15].reshape(3, 5)
            if finite:
                buf[:] = np.asarray(att, dtype=float)
            else:
                buf[:] = math.nan
        if lv is not None:
            buf = self._sp[fk.SP_ALT_REF:fk.SP_ALT_REF + 5]
            if finite:
                buf[:] = np.asarray(alt_ref, dtype=float)
            else:
                buf[:] = math.nan
        return fk.SP_PACKED


class FastFeedbackFeedforward(_Compiled, FeedbackFeedforward):
    """Scheme 1 (`FeedbackFeedforward`) stepped by `fast_kernel.step_scheme1`."""


class FastModelReference(_Compiled, ModelReference):
    """Scheme 2 with the rigid-body reference model (`ModelReference`, feedforward "rigid")
    stepped by `fast_kernel.step_scheme1`; `reference_model_state` is a view into its state."""

    _or_v = _Slot(fk.OR_LAW)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if not self.rigid_reference:
            raise ValueError("the compiled scheme 2 has the rigid-body reference model only")
        self.reference_model_state = self._S[fk.RM:fk.RM + 12]


class FastModelMatching(_Compiled, ModelMatching):
    """Scheme 3 (`ModelMatching`) stepped by `fast_kernel.step_scheme1`; `reference_model_state`
    and `reference_input` are views into its state."""

    _or_mm = _Slot(fk.OR_LAW)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.reference_model_state = self._S[fk.RM:fk.RM + 8]
        self.reference_input = self._S[fk.RIN:fk.RIN + 4]


COMPILED = {1: FastFeedbackFeedforward, 2: FastModelReference, 3: FastModelMatching}


def compiled_class(scheme: int, feedforward: str):
    """The compiled class of a scheme (None: that scheme and feed-forward have none: scheme 2 with
    the design-model reference)."""
    if scheme == 2 and feedforward != "rigid":
        return None
    return COMPILED.get(scheme)


GAIN_SYMMETRY_TOL = 1e-12  # |K_g(i) - P K_i T'| <= this x max |K| for a map to be used


def gain_tables(schedule, parameterisation: Parameterisation, integrators: tuple[str, ...],
                tol: float = GAIN_SYMMETRY_TOL) -> tuple[np.ndarray, np.ndarray]:
    """The vertex gains as orbit representatives and the maps that give the others
    (`fast_kernel._feedback`): the quadrotor's candidate symmetries (`autopilot.lpv.symmetry`)
    that map the box onto itself and under which the gains themselves are symmetric,
    K_g(i) = P K_i T' to `tol` x max |K| (the synthesis builds them so, up to the rounding of
    K = Y X⁻¹: ~3e-13 for the shipped designs). No such map: every vertex stands for itself.

    Returns (KR (n_r, n_u n_aug), SYM int64 [n_g, n_r, index of W per vertex (g n_r + r),
    state source and sign of T_g' e per g, input source of P_g per g])."""
    k = schedule.vertex_gains
    n_v, n_u, n_aug = k.shape
    poly = schedule.polytope
    verts = poly.vertices
    span = np.abs(verts).max(axis=0) + 1.0
    scale = np.abs(k).max()
    syms = []
    for cand in quadrotor_candidates(parameterisation, integrators):
        t, p = cand.t_state, cand.p_input
        if t.shape != (n_aug, n_aug) or p.shape != (n_u, n_u) or cand.r_rho.shape != (poly.n_params,) * 2:
            continue
        images = verts @ cand.r_rho.T
        dist = np.abs((images[:, None, :] - verts[None, :, :]) / span).max(axis=2)
        vmap = dist.argmin(axis=1)
        if dist[np.arange(n_v), vmap].max() > 1e-12 or len(set(vmap.tolist())) != n_v:
            continue
        if np.abs(k[vmap] - np.einsum("uv,ivx,yx->iuy", p, k, t)).max() > tol * scale:
            continue
        syms.append(Symmetry(cand.name, t, p, vmap))
    if not syms:
        return fk.identity_tables(k)
    reps, rep_of, how = orbits(n_v, syms)
    maps = [(np.eye(n_aug), np.eye(n_u))] + [(s.t_state, s.p_input) for s in syms]
    n_g, n_r = len(maps), len(reps)
    rep_index = {int(r): i for i, r in enumerate(reps)}
    idx = [(int(how[i]) + 1) * n_r + rep_index[int(rep_of[i])] for i in range(n_v)]
    tsrc, tsgn, psrc = [], [], []
    for t, p in maps:
        for xk in range(n_aug):  # (T' e)[xk] = T[y, xk] e[y] for the one y with T[y, xk] != 0
            y = int(np.flatnonzero(t[:, xk])[0])
            tsrc.append(y)
            tsgn.append(int(t[y, xk]))
        for u in range(n_u):  # (P v)[u] = v[psrc[u]]
            psrc.append(int(np.flatnonzero(p[u])[0]))
    kr = np.ascontiguousarray(k[reps].reshape(n_r, n_u * n_aug), dtype=float).copy()
    return kr, np.array([n_g, n_r, *idx, *tsrc, *tsgn, *psrc], dtype=np.int64)


def LpvController_measure(ctrl, state: VehicleState) -> None:
    """The plain-float `_measure` (any input types) into the controller's state."""
    LpvController._measure(ctrl, state)


def pack_constants(c) -> np.ndarray:
    """The constants of `fast_kernel` (its C_* layout) from a built controller of scheme 1, 2 or 3."""
    C = np.zeros(fk.C_LEN)
    dt = c.dt_s
    gen = ReferenceGenerator(c.limits, dt)
    C[fk.C_DT], C[fk.C_DT2], C[fk.C_DT3], C[fk.C_DT4] = dt, dt * dt / 2.0, dt * dt * dt / 6.0, dt ** 4 / 24.0
    for off, vals in ((fk.C_K1, gen._k1), (fk.C_K2, gen._k2), (fk.C_K3, gen._k3), (fk.C_K4, gen._k4),
                      (fk.C_VMAX, gen._vmax), (fk.C_AMAX, gen._amax), (fk.C_JMAX, gen._jmax)):
        C[off:off + 4] = vals
    C[fk.C_TMAX] = c.limits.max_tilt_rad
    inv = c.inverse
    C[fk.C_MASS], C[fk.C_G] = inv._m, inv._g
    C[fk.C_IXX], C[fk.C_IYY], C[fk.C_IZZ], C[fk.C_JTP] = inv._ixx, inv._iyy, inv._izz, inv._jtp
    C[fk.C_MINV:fk.C_MINV + 16] = [e for row in inv._minv for e in row]
    C[fk.C_OSQ_MAX] = inv._osq_max
    C[fk.C_RIGID], C[fk.C_ITERS] = float(inv.model == "rigid"), inv.iterations
    pf = c.prefilter
    C[fk.C_PF_A], C[fk.C_PF_B], C[fk.C_OMAX], C[fk.C_MOTOR] = pf.a, pf.one_minus_a, pf.omega_max_rad_s, pf.clip_input
    if not (pf.omega_max_rad_s == c.motor_lag.omega_max_rad_s == float(c.vehicle.omega_max_rad_s)):
        raise ValueError("prefilter, motor lag and vehicle disagree on OMEGA_MAX")
    C[fk.C_LEAD], C[fk.C_WMAX] = c.motor_lag.lead, c._w_abs_max
    integ = c.integral
    C[fk.C_N_INT] = len(integ.channels)
    C[fk.C_INT_POS:fk.C_INT_POS + len(integ.positions)] = integ.positions
    C[fk.C_INT_MAX:fk.C_INT_MAX + len(integ.channels)] = integ._max
    if integ.dt_s != dt:  # pragma: no cover - both are 1 / loop_hz
        raise ValueError("integrator and loop periods differ")
    poly, sched = c.polytope, c.schedule
    kind = poly.box.parameterisation
    C[fk.C_THRUST_GAIN] = float(kind is Parameterisation.THRUST_GAIN)
    n_p = len(poly._lower)
    if n_p != (9 if kind is Parameterisation.THRUST_GAIN else 8) or len(sched._lower) != n_p:
        raise ValueError("the box's parameters do not match its parameterisation")
    C[fk.C_N_P], C[fk.C_N_A] = n_p, sched._n_a
    C[fk.C_LOWER:fk.C_LOWER + n_p] = poly._lower
    C[fk.C_UPPER:fk.C_UPPER + n_p] = poly._upper
    C[fk.C_SLOWER:fk.C_SLOWER + n_p] = sched._lower
    C[fk.C_INV_SPAN:fk.C_INV_SPAN + n_p] = sched._inv_span
    C[fk.C_N_U], C[fk.C_N_AUG] = sched.n_u, sched.n_x
    assert tuple(CHANNELS) == ("z", "phi", "theta", "psi")
    C[fk.C_SCHEME] = c.scheme
    if c.scheme in (2, 3):
        C[fk.C_KP:fk.C_KP + 4], C[fk.C_KD:fk.C_KD + 4] = c._kp, c._kd
    if c.scheme == 2:
        ref = c.reference_step
        C[fk.C_BM], C[fk.C_BL], C[fk.C_DRAG], C[fk.C_DECAY], C[fk.C_HALF] = ref._b_m, ref._bl, ref._d, ref.decay, ref.half
        if ref.dt_s != dt:  # pragma: no cover - both are 1 / loop_hz
            raise ValueError("reference model and loop periods differ")
    return C
