"""The per-sample IMU monitor (`ImuMonitor`, running counts) against its readable form
(`ImuMonitorReference`, windows summed and searched): the same verdict at every sample of random
sample sequences made of the situations the rules tell apart — motion with noise, a noiseless
vehicle at rest or climbing straight, a stuck sensor, missing samples, garbage, shocks, NaN and
infinities — and every kind of fault is found in them."""
import math
import random

import pytest

from autopilot.estimation.imu_health import ImuFault, ImuMonitor, ImuMonitorReference
from px4.failure import FailureRequest, FailureType, FailureUnit


def segment(rng: random.Random, state: dict):
    """One stretch of samples (accel_present, accel, gyro_present, gyro) of a random kind."""
    kind = rng.choice(["motion", "motion", "rest", "climb", "stuck_gyro", "stuck_accel", "off_gyro", "off_accel",
                       "garbage_gyro", "garbage_accel", "shock", "nan", "inf", "both_stuck"])
    n = rng.randrange(5, 80)
    t = state["t"]
    for k in range(n):
        t += 0.004
        gyro = [0.3 * math.sin(2.0 * t), 0.2 * math.cos(3.0 * t), 0.1 * math.sin(t)]
        accel = [0.5 * math.sin(t), 0.3 * math.cos(2.0 * t), -9.81 + 0.2 * math.sin(5.0 * t)]
        if state["noise"]:
            gyro = [x + rng.gauss(0.0, 0.003) for x in gyro]
            accel = [x + rng.gauss(0.0, 0.02) for x in accel]
        g_ok = a_ok = True
        if kind == "rest":
            gyro, accel = [0.0, 0.0, 0.0], [0.0, 0.0, -9.80665]
        elif kind == "climb":
            gyro = [0.0, 0.0, 0.0] if rng.random() < 0.9 else [1e-7, 0.0, 0.0]
        elif kind == "stuck_gyro":
            gyro = state.setdefault("held_gyro", gyro)
        elif kind == "stuck_accel":
            accel = state.setdefault("held_accel", accel)
        elif kind == "both_stuck":
            gyro, accel = state.setdefault("held_gyro", gyro), state.setdefault("held_accel", accel)
        elif kind == "off_gyro":
            g_ok = rng.random() < 0.2
        elif kind == "off_accel":
            a_ok = rng.random() < 0.2
        elif kind == "garbage_gyro" and rng.random() < 0.7:
            gyro = [rng.uniform(-35.0, 35.0) for _ in range(3)]
        elif kind == "garbage_accel" and rng.random() < 0.7:
            accel = [rng.uniform(-300.0, 300.0) for _ in range(3)]
        elif kind == "shock" and k == n // 2:
            accel, gyro = [3.0, -1.0, -160.0], [2.5, 0.2, 0.0]
        elif kind == "nan" and rng.random() < 0.3:
            (gyro if rng.random() < 0.5 else accel)[rng.randrange(3)] = math.nan
        elif kind == "inf" and rng.random() < 0.5:
            (gyro if rng.random() < 0.5 else accel)[rng.randrange(3)] = math.inf
        yield a_ok, tuple(accel), g_ok, tuple(gyro)
    state["t"] = t
    if not kind.endswith("stuck") and rng.random() < 0.5:
        state.pop("held_gyro", None)
        state.pop("held_accel", None)


def sequence(seed: int, n_segments: int = 60):
    rng = random.Random(seed)
    state = {"t": 0.0, "noise": rng.random() < 0.5}
    for _ in range(n_segments):
        yield from segment(rng, state)


@pytest.mark.parametrize("seed", range(20))
def test_same_verdict_at_every_sample(seed):
    fast, ref = ImuMonitor(), ImuMonitorReference()
    for k, (a_ok, accel, g_ok, gyro) in enumerate(sequence(seed)):
        h_ref = ref.update(a_ok, accel, g_ok, gyro)
        h = fast.update(a_ok, accel, g_ok, gyro)
        assert (h.gyro, h.accel) == (h_ref.gyro, h_ref.accel), f"sample {k}"


def test_the_sequences_find_every_fault():
    seen = set()
    for seed in range(20):
        m = ImuMonitorReference()
        for a_ok, accel, g_ok, gyro in sequence(seed):
            h = m.update(a_ok, accel, g_ok, gyro)
            seen |= {("gyro", h.gyro), ("accel", h.accel)}
    assert {(s, f) for s in ("gyro", "accel") for f in ImuFault} <= seen


def test_the_verdict_object_changes_only_with_the_verdict():
    m = ImuMonitor()
    first = m.update(True, (0.0, 0.0, -9.8), True, (0.0, 0.0, 0.0))
    assert m.update(True, (0.0, 0.1, -9.8), True, (0.1, 0.0, 0.0)) is first
    for _ in range(5):
        h = m.update(True, (0.0, 0.1, -9.8), False, (0.1, 0.0, 0.0))
    assert h.gyro is ImuFault.OFF and h is not first


@pytest.mark.parametrize("changes_at", [0, 1, 2, 24])
def test_a_window_with_one_change_is_moving(changes_at):
    """The accelerometer's window holds one change at sample `changes_at` (0: before the window)
    while the gyro repeats a reading: only a change inside the window is motion, stuck gyro."""
    fast, ref = ImuMonitor(), ImuMonitorReference()
    gyro = (0.1, 0.0, 0.0)
    for k in range(60):
        accel = (0.0, 0.0, -9.8) if k < 35 + changes_at else (0.0, 0.0, -9.7)
        h_ref = ref.update(True, accel, True, gyro if k >= 35 else (0.1, 0.0, 0.001 * k))
        h = fast.update(True, accel, True, gyro if k >= 35 else (0.1, 0.0, 0.001 * k))
        assert (h.gyro, h.accel) == (h_ref.gyro, h_ref.accel), f"sample {k}"
    assert h_ref.gyro is (ImuFault.STUCK if changes_at else None)


@pytest.mark.solver  # the packaged design (cached; synthesised if missing)
@pytest.mark.parametrize("unit", [FailureUnit.SENSOR_GYRO, FailureUnit.SENSOR_ACCEL], ids=["gyro", "accel"])
@pytest.mark.parametrize("kind", [FailureType.OFF, FailureType.STUCK, FailureType.GARBAGE], ids=lambda k: k.name)
def test_same_verdict_in_a_flight(unit, kind):
    from tests.estimation.failure_flight import fly
    fast, ref = ImuMonitor(), ImuMonitorReference()
    faults = set()
    for step in fly(3.6, failure=FailureRequest(unit, kind), t_fail_s=3.0):
        args = (step.accel_ok, step.imu.accel_frd_m_s2, step.gyro_ok, step.imu.gyro_frd_rad_s)
        h_ref, h = ref.update(*args), fast.update(*args)
        assert (h.gyro, h.accel) == (h_ref.gyro, h_ref.accel), f"t {step.t_s}"
        faults |= {h.gyro, h.accel}
    assert len(faults - {None}) == 1


@pytest.mark.parametrize("flag", [math.nan, 0, 1, 0.0, "", "x", None], ids=repr)
def test_a_presence_flag_counts_by_its_truth_value(flag):
    """The compiled kernel is called through its entry point (no dispatcher type checks): a
    presence flag of any type is taken for its truth value, as the readable form's `if` does."""
    fast, ref = ImuMonitor(), ImuMonitorReference()
    for k in range(40):
        h = fast.update(flag, (0.0, 0.1 * k, -9.8), True, (0.1, 0.0, 0.0))
        h_ref = ref.update(flag, (0.0, 0.1 * k, -9.8), True, (0.1, 0.0, 0.0))
        assert (h.gyro, h.accel) == (h_ref.gyro, h_ref.accel), f"sample {k}"
    assert (h.gyro, h.accel) == ((ImuFault.STUCK, None) if flag else (None, ImuFault.OFF))
