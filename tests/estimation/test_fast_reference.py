"""The numba kernels (`ekf_fast`) equal the readable numpy reference (`ekf_core`) on random inputs,
and a whole filter run on either gives the same estimate."""
import dataclasses
import math

import numpy as np
import pytest

from autopilot.estimation import ekf_core, ekf_fast
from autopilot.estimation.ekf import Ekf, _var_bounds
from autopilot.estimation.ekf_config import EkfConfig
from tests.estimation import synth

RNG = np.random.default_rng(20261215)
BOUNDS = _var_bounds()


def _random_state():
    x = np.zeros(16)
    q = RNG.normal(size=4)
    x[0:4] = q / np.linalg.norm(q)
    x[4:7] = RNG.normal(0.0, 5.0, 3)
    x[7:10] = RNG.normal(0.0, 50.0, 3)
    x[10:13] = RNG.normal(0.0, 0.02, 3)
    x[13:16] = RNG.normal(0.0, 0.1, 3)
    a = RNG.normal(size=(15, 15)) * RNG.uniform(1e-3, 0.3, 15)
    p = a @ a.T + 1e-6 * np.eye(15)
    return x, p


def _row():
    return np.array([1e6, RNG.uniform(0.001, 0.02), *RNG.normal(0.0, 2.0, 3), *RNG.normal(0.0, 8.0, 3)])


@pytest.mark.parametrize("trial", range(50))
def test_predict_equals_reference(trial):
    x, p = _random_state()
    row, noise = _row(), RNG.uniform(1e-4, 0.5, 4)
    xa, pa, xb, pb = x.copy(), p.copy(), x.copy(), p.copy()
    ekf_core.predict(xa, pa, row, noise, BOUNDS)
    ekf_fast.predict(xb, pb, row, noise, BOUNDS)
    assert np.allclose(xa, xb, rtol=1e-12, atol=1e-12)
    assert np.allclose(pa, pb, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("trial", range(50))
def test_fusion_and_innovation_variance_equal_reference(trial):
    x, p = _random_state()
    idx = RNG.choice(15, size=3, replace=False).astype(np.int64)
    h = RNG.normal(size=3)
    r = RNG.uniform(1e-3, 1.0)
    s_ref = ekf_core.innovation_variance(p, idx, h, r)
    s_fast = ekf_fast.innovation_variance(p, idx, h, r)
    assert s_fast == pytest.approx(s_ref, rel=1e-12)
    innov = RNG.normal(0.0, math.sqrt(s_ref))
    xa, pa, xb, pb = x.copy(), p.copy(), x.copy(), p.copy()
    ok_a = ekf_core.fuse(xa, pa, idx, h, innov, s_ref, BOUNDS)
    ok_b = ekf_fast.fuse(xb, pb, idx, h, innov, s_ref, BOUNDS)
    assert ok_a == ok_b
    assert np.allclose(xa, xb, rtol=1e-11, atol=1e-12)
    assert np.allclose(pa, pb, rtol=1e-9, atol=1e-14)


def test_fusion_refusing_a_negative_variance_changes_nothing_in_either():
    x, p = _random_state()
    idx, h = np.array([3, 0, 0], dtype=np.int64), np.array([1.0, 0.0, 0.0])
    s = 0.5 * p[3, 3]  # an innovation variance below the state's own: the update would go negative
    for k in (ekf_core, ekf_fast):
        xx, pp = x.copy(), p.copy()
        assert not k.fuse(xx, pp, idx, h, 0.1, s, BOUNDS)
        assert np.array_equal(xx, x) and np.array_equal(pp, p)


def test_propagate_equals_reference():
    x, _ = _random_state()
    buf = np.array([_row() for _ in range(40)])
    a, b = np.empty(16), np.empty(16)
    ekf_core.propagate(a, x, buf, 33, 20)  # wraps around the ring
    ekf_fast.propagate(b, x, buf, 33, 20)
    assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_whole_filter_fast_equals_reference():
    noise = synth.Noise(gyro_std=0.002, accel_std=0.05, gyro_bias=(0.01, 0.0, -0.01), mag_std=0.002, baro_std=0.1,
                        gps_pos_std=0.5, gps_vel_std=0.1)
    motion = synth.coordinated_turn(math.radians(30.0), 8.0, after_s=3.0)
    cfg = EkfConfig(req_gps_healthy_s=1.0)
    runs = [synth.fly(Ekf(cfg, fast=fast), motion, 8.0, noise=noise, seed=3) for fast in (True, False)]
    fast, ref = runs
    assert len(fast.estimate) == len(ref.estimate) == 2000
    for a, b in zip(fast.estimate[300:], ref.estimate[300:]):
        assert np.allclose(a.q_ned_frd, b.q_ned_frd, atol=1e-9)
        assert np.allclose(a.vel_ned_m_s, b.vel_ned_m_s, atol=1e-8)
        assert np.allclose(a.pos_ned_m, b.pos_ned_m, atol=1e-7)


# -- the one-call IMU step (`Ekf._step_fused`, `ekf_fast.sample_step`) against the shell ---------------------------
# The fused path must be bit-identical to the readable shell running on the same `ekf_fast` kernels
# (`_fused = False`): same rejections, state, health and covariance after every sample.

def _faulty_flight_hook(rng, duration_s):
    """Random faults: refused IMU samples, gaps (several ring rows due at once), baro shifts and spikes
    (gate refusals, resets), mag rotated (gated) or vertical (no heading model), stuck mag, GPS jumps,
    outages (constant-position fusion) and no-fix spells."""
    baro_shift = (rng.uniform(2.0, duration_s - 8.0), rng.uniform(3.0, 7.0), rng.uniform(-40.0, 40.0))
    gps_out = (rng.uniform(3.0, duration_s - 8.0), rng.uniform(1.0, 7.0))
    gap_at = set(int(k) for k in rng.integers(300, int(duration_s * 250) - 10, 4))
    gap = {"left": 0}
    stuck = {"mag": None}

    def hook(k, t, imu, gps):
        if gap["left"] > 0:
            gap["left"] -= 1
            return None, None
        if k in gap_at:
            gap["left"] = int(rng.integers(2, 40))  # up to 160 ms: beyond DT_MAX_S too
        u = rng.uniform()
        if imu is not None:
            if u < 0.003:
                imu = dataclasses.replace(imu, accel_frd_m_s2=(math.nan, 0.0, -9.8))
            elif u < 0.006:
                imu = dataclasses.replace(imu, gyro_frd_rad_s=(100.0, 0.0, 0.0))
            elif u < 0.008:
                imu = dataclasses.replace(imu, time_us=imu.time_us - 8000)
            if imu.baro_alt_amsl_m is not None:
                if baro_shift[0] <= t < baro_shift[0] + baro_shift[1]:
                    imu = dataclasses.replace(imu, baro_alt_amsl_m=imu.baro_alt_amsl_m + baro_shift[2])
                elif rng.uniform() < 0.02:
                    imu = dataclasses.replace(imu, baro_alt_amsl_m=imu.baro_alt_amsl_m + rng.uniform(-30.0, 30.0))
            if imu.mag_frd_gauss is not None:
                v = rng.uniform()
                m = imu.mag_frd_gauss
                if v < 0.03:
                    m = (-m[1], m[0], m[2])  # heading off by 90 degrees: gated
                elif v < 0.05:
                    m = (0.0, 0.0, 0.45)  # no horizontal field in the body: no heading model (level flight)
                elif v < 0.08 and stuck["mag"] is not None:
                    m = stuck["mag"]
                stuck["mag"] = m
                imu = dataclasses.replace(imu, mag_frd_gauss=m)
        if gps is not None:
            if gps_out[0] <= t < gps_out[0] + gps_out[1]:
                gps = None
            elif u > 0.97:
                gps = dataclasses.replace(gps, lat_deg=gps.lat_deg + rng.uniform(-1e-3, 1e-3))
            elif u > 0.95:
                gps = dataclasses.replace(gps, fix_type=2)
        return imu, gps
    return hook


def _reference_health(f):
    """`Ekf.health` as first written (the constants' products computed inline, the dataclass's
    own constructor)."""
    from autopilot.estimation import ekf as E
    from autopilot.estimation.interface import EstimatorHealth
    if not f._aligned:
        return EstimatorHealth(last_update_us=f._t_last_us, rejected_samples=f._rejected)
    p0, p1, p2, p3, p4, _, p6, p7, p8, *_ = f._p.diagonal().tolist()
    t = f._t_ekf_us
    gps = f._t_gps_fused is not None and t - f._t_gps_fused < E.GPS_LOST_S * 1e6
    baro = f._t_baro_fused is not None and t - f._t_baro_fused < E.GPS_LOST_S * 1e6
    tilt_sd, vel_sd, hgt_sd = math.sqrt(max(p0, p1)), math.sqrt(max(p3, p4)), math.sqrt(p8)
    recent_fail = f._t_ratio_fail is not None and t - f._t_ratio_fail < E.RATIO_MEMORY_S * 1e6
    converged = (tilt_sd < E.CONV_TILT_RAD and math.sqrt(p2) < E.CONV_YAW_RAD and hgt_sd < E.CONV_HGT_M
                 and (vel_sd < E.CONV_VEL_M_S or not gps) and not recent_fail)
    r = f._ratios
    return EstimatorHealth(
        last_update_us=f._t_last_us, attitude_ok=tilt_sd < 3 * E.CONV_TILT_RAD, velocity_horiz_ok=gps,
        velocity_vert_ok=baro or gps, position_horiz_ok=gps, position_vert_ok=baro,
        global_position_ok=gps and f._origin is not None, converged=converged, vel_ratio=r["vel"],
        pos_horiz_ratio=r["pos"], pos_vert_ratio=r["hgt"], mag_ratio=r["mag"],
        pos_horiz_accuracy_m=math.sqrt(max(p6, p7)), pos_vert_accuracy_m=hgt_sd,
        innovations=tuple(sorted(f._innov.items())), rejected_samples=f._rejected, gps_glitch=f._gps_glitch,
        const_pos_mode=f._const_pos)


class _Twin:
    """Feeds two filters the same samples and asserts after each that they agree bit for bit."""

    def __init__(self, config):
        self.fused, self.shell = Ekf(config), Ekf(config)
        self.shell._fused = False
        self.samples = 0

    def _check(self, a, b):
        assert a == b
        fa, fb = self.fused, self.shell
        sa, sb = fa.state, fb.state
        assert (sa is None) == (sb is None)
        if sa is not None:
            assert sa.time_us == sb.time_us
            for name in ("q_ned_frd", "omega_frd_rad_s", "pos_ned_m", "vel_ned_m_s"):
                va, vb = getattr(sa, name), getattr(sb, name)
                assert va.dtype == vb.dtype and va.shape == vb.shape
                assert va.tobytes() == vb.tobytes(), name
        assert repr(fa.health()) == repr(fb.health())
        assert fa.health() == fb.health()
        ref = _reference_health(fa)  # Ekf.health's fast path against its readable reference
        assert repr(fa.health()) == repr(ref) and list(vars(fa.health())) == list(vars(ref))
        assert fa._x.tobytes() == fb._x.tobytes() and fa._p.tobytes() == fb._p.tobytes()
        assert fa._xo.tobytes() == fb._xo.tobytes() and fa._prev.tobytes() == fb._prev.tobytes()
        self.samples += 1

    def on_imu(self, s):
        a, b = self.fused.on_imu(s), self.shell.on_imu(s)
        self._check(a, b)
        return a

    def on_gps(self, s):
        a, b = self.fused.on_gps(s), self.shell.on_gps(s)
        self._check(a, b)
        return a

    @property
    def state(self):
        return self.fused.state


@pytest.fixture
def step_codes(monkeypatch):
    """The codes and observation outcomes `sample_step` reported, and how often the shell declined it."""
    seen = {"codes": set(), "baro": set(), "mag": set(), "declined": 0, "calls": 0}
    entry, step = ekf_fast.sample_step_entry, Ekf._step_fused
    kernel = entry()

    def counting_kernel(*args):
        out = kernel(*args)
        res = args[3][ekf_fast.W_RES:]
        seen["calls"] += 1
        if args[21] >= 0:  # a row advanced
            seen["codes"].add(int(res[0]))
            seen["baro"].add(res[1])
            seen["mag"].add(res[4])
        return out

    def counting_step(self, *args):
        done = step(self, *args)
        seen["declined"] += not done
        return done

    monkeypatch.setattr(ekf_fast, "sample_step_entry", lambda: counting_kernel)
    monkeypatch.setattr(Ekf, "_step_fused", counting_step)
    return seen


@pytest.mark.parametrize("seed", range(6))
def test_fused_imu_step_is_bit_identical_to_the_shell_on_random_faulty_flights(seed, step_codes):
    rng = np.random.default_rng(1000 + seed)
    delays_ms = [(120.0, 0.0, 0.0), (0.0, 0.0, 0.0), tuple(rng.uniform(0.0, 200.0, 3)), (200.0, 30.0, 10.0),
                 (50.0, 50.0, 50.0), tuple(rng.uniform(0.0, 60.0, 3))][seed]
    cfg = EkfConfig.from_params({"EKF2_GPS_DELAY": delays_ms[0], "EKF2_BARO_DELAY": delays_ms[1],
                                 "EKF2_MAG_DELAY": delays_ms[2], "EKF2_REQ_GPS_H": 1.0,
                                 "EKF2_NOAID_TOUT": float(rng.uniform(0.5, 3.0))})
    noise = synth.Noise(gyro_std=0.003, accel_std=0.05, gyro_bias=tuple(rng.normal(0.0, 0.01, 3)), mag_std=0.003,
                        baro_std=0.1, gps_pos_std=0.5, gps_vel_std=0.1)
    motion = (synth.coordinated_turn(math.radians(rng.uniform(10.0, 35.0)), rng.uniform(3.0, 12.0), after_s=2.0)
              if seed % 2 == 0 else synth.constant_rate(rng.normal(0.0, 0.3, 3), after_s=3.0))
    duration_s = 25.0
    twin = _Twin(cfg)
    synth.fly(twin, motion, duration_s, noise=noise, seed=seed, gps_latency_s=delays_ms[0] * 1e-3,
              hook=_faulty_flight_hook(rng, duration_s))
    assert twin.samples > 6000
    assert twin.fused.health().rejected_samples > 20
    assert step_codes["calls"] > 4000


def test_fused_imu_step_runs_every_branch(step_codes):
    """The random flights above reach every outcome of the kernel and the shell's fall-backs."""
    for seed in range(3):
        rng = np.random.default_rng(2000 + seed)
        twin = _Twin(EkfConfig(req_gps_healthy_s=1.0, noaid_timeout_s=1.0))
        synth.fly(twin, synth.coordinated_turn(math.radians(25.0), 8.0, after_s=2.0), 25.0, noise=synth.QUIET,
                  seed=seed, hook=_faulty_flight_hook(rng, 25.0))
    assert step_codes["codes"] == {ekf_fast.STEP_DONE, ekf_fast.STEP_TAIL, ekf_fast.STEP_AT_BARO}
    assert {ekf_fast.OBS_NONE, ekf_fast.OBS_FUSED} <= step_codes["baro"]
    assert {ekf_fast.OBS_NONE, ekf_fast.OBS_FUSED, ekf_fast.OBS_GATED, ekf_fast.OBS_NO_MODEL} <= step_codes["mag"]
    assert step_codes["declined"] > 0


def test_fused_imu_step_with_the_ring_full():
    """IMU at 2 kHz with a 120 ms horizon overflows the ring (sized for 1 kHz): the horizon shortens."""
    twin = _Twin(EkfConfig(req_gps_healthy_s=1.0))
    synth.fly(twin, synth.coordinated_turn(math.radians(20.0), 5.0, after_s=1.5), 5.0, imu_hz=2000.0, seed=1)
    assert twin.fused._count == twin.fused._buf.shape[0]


def test_estimator_health_without_init_equals_the_dataclass():
    from autopilot.estimation.ekf import _HEALTH_FIELDS, _estimator_health
    from autopilot.estimation.interface import EstimatorHealth
    values = dict(zip(_HEALTH_FIELDS, (12, True, False, True, False, True, False, True, 0.1, 0.2, 0.3, 0.4, 1.5, 2.5,
                                       (("baro_vpos", 0.5),), 3, True, False)))
    a, b = _estimator_health(dict(values)), EstimatorHealth(**values)
    assert type(a) is EstimatorHealth and a == b and hash(a) == hash(b) and repr(a) == repr(b)
    assert vars(a) == vars(b) and list(vars(a)) == list(vars(b))
    assert a.flags == b.flags and a.max_ratio == b.max_ratio
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.converged = False


def test_cached_output_predictor_is_bit_identical_to_propagate():
    """`ekf_fast._propagate_cached` (the fused step's output predictor) against `propagate`: a ring
    refilled row by row, biases kept (cache hits) or changed while only part of the ring is
    propagated (the rows left out must not keep entries of the old biases), a zero bias's sign flipped."""
    cap = 40
    buf = np.array([_row() for _ in range(cap)])
    buf[:, 0] = np.arange(cap) * 4000.0
    cache = np.full((cap, 8), -1.0)
    cbias = np.zeros(6)
    x, _ = _random_state()
    x[10] = 0.0
    t_next, head = cap * 4000.0, 0
    for k in range(300):
        if k % 3 == 0:
            buf[head] = _row()  # the oldest row replaced by a new one (the horizon moved)
            buf[head, 0] = t_next
            t_next += 4000.0
            head = (head + 1) % cap
        if k % 7 == 0:
            x[11:16] += RNG.normal(0.0, 1e-4, 5)
        if k % 50 == 25:
            x[10] = -x[10]  # 0.0 <-> -0.0: equal, yet not the same bits
        count = int(RNG.integers(0, cap + 1))
        a, b = np.empty(16), np.empty(16)
        ekf_fast.propagate(a, x, buf, head, count)
        ekf_fast._propagate_cached(b, x, buf, head, count, cache, cbias)
        assert a.tobytes() == b.tobytes()
    assert (cache[:, 0] >= 0.0).any()


def test_health_of_a_flying_filter_is_the_dataclass_it_describes():
    """health() (built without __init__) holds every field, in field order, as EstimatorHealth(**) would."""
    from autopilot.estimation.ekf import _HEALTH_FIELDS
    from autopilot.estimation.interface import EstimatorHealth
    ekf = Ekf(EkfConfig(req_gps_healthy_s=1.0))
    synth.fly(ekf, synth.rest(), 4.0, seed=2)
    h = ekf.health()
    assert h.position_horiz_ok and h.innovations
    assert tuple(vars(h)) == _HEALTH_FIELDS
    rebuilt = EstimatorHealth(**vars(h))
    assert rebuilt == h and repr(rebuilt) == repr(h) and hash(rebuilt) == hash(h)
