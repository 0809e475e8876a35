"""The per-step rotor monitor (`RotorMonitor`) against its readable form (`RotorMonitorReference`):
the same verdict, bit for bit, at every sample of random input sequences — a synthetic vehicle that
loses part of a rotor's thrust at a random step, with noise, non-finite samples, resets and wild
values — and the same detection at the same sample."""
import math
import random

import pytest

from autopilot.estimation.rotor_health import RotorHealth, RotorMonitor, RotorMonitorReference
from px4.failure import FailureRequest, FailureType, FailureUnit
from quadrotor.airframe import BRESCIANI

DT_S = 1.0 / 250.0
RATE_GAIN = 200.0  # rotor speed [rad/s] per body rate [rad/s]


def same(a: RotorHealth, b: RotorHealth) -> bool:
    """Equal field by field, bit for bit (NaN equal to NaN, 0.0 to -0.0 not)."""
    def bits(x):
        return tuple(bits(v) for v in x) if isinstance(x, tuple) else (x.hex() if isinstance(x, float) else x)
    return all(bits(getattr(a, f)) == bits(getattr(b, f))
               for f in ("loss", "best_rotor", "fit_error", "residual", "failed_rotor"))


def vehicle_samples(rng: random.Random, n: int, failed: int | None, loss: float, k_fail: int):
    """(command, gyro, accel) of a hovering, manoeuvring quadrotor (the monitor's model: rotor lag,
    mixer, Euler's equations) whose rotor `failed` (0..3) keeps 1 - `loss` of its thrust from step
    `k_fail`; sensor noise on top."""
    v = BRESCIANI
    hover = v.hover_omega_rad_s
    beta = math.exp(-DT_S / v.motor_tau_s)
    b, bl, d = v.thrust_coeff_n_s2, v.thrust_coeff_n_s2 * v.arm_length_m, v.drag_coeff_n_m_s2
    inertia = (v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2)
    omega = [hover] * 4
    w = [0.0, 0.0, 0.0]
    gyro_sd, accel_sd = rng.choice([0.0, 0.002, 0.02]), rng.choice([0.0, 0.02, 0.2])
    for k in range(n):
        t = k * DT_S
        cmd = [hover * (1.0 + 0.03 * math.sin(3.0 * t + j) + 0.01 * rng.gauss(0.0, 1.0)) for j in range(4)]
        roll, pitch, yaw = (-RATE_GAIN * x for x in w)  # a rate controller through the mixer
        cmd = [cmd[0] + pitch + yaw, cmd[1] - roll - yaw, cmd[2] - pitch + yaw, cmd[3] + roll - yaw]
        omega = [beta * o + (1.0 - beta) * c for o, c in zip(omega, cmd)]
        eff = [o * o * (1.0 - loss if failed == j and k >= k_fail else 1.0) for j, o in enumerate(omega)]
        thrust = b * sum(eff)
        tau = (bl * (eff[3] - eff[1]), bl * (eff[0] - eff[2]), d * (eff[0] + eff[2] - eff[1] - eff[3]))
        iw = [i * x for i, x in zip(inertia, w)]
        cross = (w[1] * iw[2] - w[2] * iw[1], w[2] * iw[0] - w[0] * iw[2], w[0] * iw[1] - w[1] * iw[0])
        w = [x + DT_S * (ta - c) / i for x, ta, c, i in zip(w, tau, cross, inertia)]
        gyro = tuple(x + rng.gauss(0.0, gyro_sd) for x in w)
        accel = (rng.gauss(0.0, accel_sd), rng.gauss(0.0, accel_sd), -thrust / v.mass_kg + rng.gauss(0.0, accel_sd))
        yield cmd, gyro, accel


def disturbed(rng: random.Random, samples):
    """Non-finite and wild samples sprinkled in."""
    for cmd, gyro, accel in samples:
        u = rng.random()
        if u < 0.01:
            cmd = list(cmd)
            cmd[rng.randrange(4)] = rng.choice([math.nan, math.inf, -math.inf])
        elif u < 0.02:
            gyro = (rng.choice([math.nan, math.inf]), gyro[1], gyro[2])
        elif u < 0.025:
            accel = (accel[0], accel[1], math.nan)
        elif u < 0.035:
            gyro = tuple(rng.uniform(-3e38, 3e38) for _ in range(3))  # a garbage IMU (float32 range)
        elif u < 0.04:
            cmd = [rng.uniform(0.0, 1e160) for _ in range(4)]  # squares overflow
        yield cmd, gyro, accel


def run_both(samples, reset_at=(), start=None):
    fast, ref = RotorMonitor(BRESCIANI, DT_S), RotorMonitorReference(BRESCIANI, DT_S)
    fast.reset(start)
    ref.reset(start)
    detected = []
    for k, (cmd, gyro, accel) in enumerate(samples):
        if k in reset_at:
            fast.reset(start)
            ref.reset(start)
        h_ref = ref.update(cmd, gyro, accel)
        failed = fast.step(cmd, gyro, accel)
        assert failed == h_ref.failed_rotor, f"sample {k}"
        assert same(fast.health, h_ref), f"sample {k}: {fast.health} != {h_ref}"
        assert fast.failed_rotor == h_ref.failed_rotor
        if h_ref.failed_rotor is not None:
            assert fast.loss(h_ref.failed_rotor).hex() == h_ref.loss[h_ref.failed_rotor - 1].hex()
        if h_ref.failed_rotor is not None and not detected:
            detected.append((k, h_ref.failed_rotor))
    return detected


@pytest.mark.parametrize("seed", range(12))
def test_same_verdicts_on_a_vehicle_losing_a_rotor(seed):
    rng = random.Random(seed)
    failed = seed % 4
    k_fail = rng.randrange(50, 300)
    detected = run_both(list(vehicle_samples(rng, 500, failed, rng.uniform(0.5, 1.0), k_fail)),
                        start=(BRESCIANI.hover_omega_rad_s,) * 4)
    assert detected and detected[0][0] > k_fail and detected[0][1] == failed + 1  # a detection is exercised


@pytest.mark.parametrize("seed", range(12))
def test_same_verdicts_with_noise_non_finite_samples_resets_and_wild_values(seed):
    rng = random.Random(100 + seed)
    failed = rng.choice([None, 0, 1, 2, 3])
    samples = list(disturbed(rng, vehicle_samples(rng, 600, failed, rng.uniform(0.2, 1.0), rng.randrange(0, 400))))
    run_both(samples, reset_at={rng.randrange(600) for _ in range(2)},
             start=rng.choice([None, (BRESCIANI.hover_omega_rad_s,) * 4]))


def test_same_verdicts_on_random_inputs():
    rng = random.Random(7)
    h = BRESCIANI.hover_omega_rad_s
    samples = [([rng.uniform(0.0, 2.0 * h) for _ in range(4)], tuple(rng.gauss(0.0, 2.0) for _ in range(3)),
                (rng.gauss(0.0, 3.0), rng.gauss(0.0, 3.0), rng.gauss(-9.8, 5.0))) for _ in range(2000)]
    run_both(samples)


def test_the_verdict_is_built_once_per_sample_and_kept_through_non_finite_samples():
    m = RotorMonitor(BRESCIANI, DT_S)
    assert m.health == RotorHealth()
    m.update((400.0,) * 4, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))
    first = m.update((400.0,) * 4, (0.01, 0.0, 0.0), (0.0, 0.0, -9.81))
    assert m.health is first
    assert m.update((math.nan,) * 4, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81)) is first
    assert m.update((400.0,) * 4, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81)) is not first


@pytest.mark.solver  # the packaged design (cached; synthesised if missing)
@pytest.mark.parametrize("failure", [(FailureType.OFF, 2, 0.0), (FailureType.WRONG, 3, 0.5), None],
                         ids=["motor 2 off", "motor 3 half", "none"])
def test_same_verdicts_in_a_flight(failure):
    from tests.estimation.failure_flight import fly
    request = None if failure is None else FailureRequest(FailureUnit.SYSTEM_MOTOR, failure[0], failure[1], failure[2])
    steps = [(s.command_rad_s, s.imu.gyro_frd_rad_s, s.imu.accel_frd_m_s2) for s in fly(4.0, failure=request)]
    detected = run_both(steps, start=(BRESCIANI.hover_omega_rad_s,) * 4)
    assert [rotor for _, rotor in detected] == ([] if failure is None else [failure[1]])


def test_rotor_watch_feeds_and_reads_the_monitor_as_the_reference_would():
    """`RotorWatch` (the vehicle's feed: sent commands, `step`, `failure`, the degraded motor's
    gain, the thrust fraction) against the same feed into `RotorMonitorReference`."""
    from types import SimpleNamespace

    from autopilot.rotor_watch import MAX_COMPENSATED_LOSS, RotorWatch
    v = BRESCIANI
    watch, ref, gain = RotorWatch(v), None, None
    rng = random.Random(5)
    seen = set()
    for k, (cmd, gyro, accel) in enumerate(vehicle_samples(rng, 400, 1, 0.5, 100)):
        imu = SimpleNamespace(gyro_frd_rad_s=gyro, accel_frd_m_s2=accel)
        flown = watch.sent_controls
        sent = [u * v.omega_max_rad_s for u in flown]
        watch.update(True, DT_S, imu, flown)
        if ref is None:
            ref = RotorMonitorReference(v, DT_S)  # built at arming, like the watch's
        else:
            h = ref.update(sent, gyro, accel)
            expected = (h.failed_rotor, h.loss[h.failed_rotor - 1]) if h.failed_rotor else (None, 0.0)
            assert watch.failure() == expected, f"sample {k}"
            if gain is None and h.failed_rotor is not None and h.loss[h.failed_rotor - 1] < MAX_COMPENSATED_LOSS:
                gain = (h.failed_rotor - 1, 1.0 / math.sqrt(1.0 - h.loss[h.failed_rotor - 1]))
            assert watch.degraded_motor == gain
            seen.add(h.failed_rotor)
        out = watch.allocate([c / v.omega_max_rad_s for c in cmd])
        assert watch.sent_controls == out
        assert watch.thrust_of_hover() == (v.omega_max_rad_s / v.hover_omega_rad_s) ** 2 / 4.0 * sum(u * u for u in out)
    assert seen == {None, 2} and gain is not None
    watch.update(False, DT_S, None, watch.sent_controls)
    assert watch.failure() == (None, 0.0) and watch.health is None


def test_the_compiled_fit_squares_as_the_reference_does():
    """The compiled hypothesis fit against the reference's expressions: its error squares with
    `** 2` (the C library's pow), which differs from x * x in the last bit for about one x in a
    thousand; with a zero signature (k = 0) the error is sqrt(r0 ** 2), where that bit shows."""
    from autopilot.estimation.rotor_health import _fit
    rng = random.Random(11)
    for _ in range(20000):
        if rng.random() < 0.5:
            a = [0.0, 0.0, 0.0, 0.0]
        else:
            a = [rng.uniform(-2.0, 2.0) for _ in range(4)]
        r = [rng.uniform(-10.0, 10.0) for _ in range(4)]
        aa = sum(x * x for x in a)
        k = sum(x * y for x, y in zip(a, r)) / aa if aa > 1e-12 else 0.0
        err = math.sqrt(sum((y - k * x) ** 2 for x, y in zip(a, r)))
        got = _fit(*a, *r, 2.0)
        assert (got[0].hex(), got[1].hex()) == (k.hex(), err.hex()), (a, r)


def test_the_compiled_entry_takes_numbers_of_any_float_type():
    """The monitor's kernel is called through its compiled entry point (no dispatcher type
    checks): ints and numpy scalars are taken as the floats they equal."""
    import numpy as np
    a, b = RotorMonitor(BRESCIANI, DT_S), RotorMonitor(BRESCIANI, DT_S)
    rng = random.Random(2)
    for cmd, gyro, accel in vehicle_samples(rng, 200, 2, 0.7, 50):
        cmd32 = [np.float32(c) for c in cmd]
        fa = a.step_scaled(*(float(c) for c in cmd32), 1.0, *gyro, accel[2])
        fb = b.step_scaled(*cmd32, 1, *(np.float64(w) for w in gyro), np.float64(accel[2]))
        assert fa == fb and same(a.health, b.health)
