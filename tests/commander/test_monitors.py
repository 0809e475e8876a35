"""`FailureMonitors.update` (the commander's one call per observation) against the two monitors
called one after the other as the commander did: the failure detector, then the estimator
failsafe's trigger judged on the ground when the detector tripped (the motors are off then); on
random sequences of attitudes, estimator conditions, flying flags, times and parameter changes."""
import random

import pytest

from autopilot.commander.monitors import FailureMonitors
from autopilot.params.store import ParamStore


def run(seed: int) -> dict:
    """One random sequence into both; returns how often each fired."""
    rng = random.Random(seed)
    store = ParamStore(None)
    one, two = FailureMonitors(store), FailureMonitors(store)
    now, flying, tilt, failing = 0, False, 0.0, False
    fired = {"axis": 0, "estimator": 0}
    for _ in range(5000):
        now += rng.choice([4000, 10000, 0])
        if rng.random() < 0.01:
            flying = not flying
        if rng.random() < 0.02:
            tilt = rng.choice([0.0, 0.5, 0.9, 1.2, -1.2])
        if rng.random() < 0.02:
            failing = not failing
        if rng.random() < 0.003:
            name = rng.choice(["FD_FAIL_R", "FD_FAIL_P", "FD_FAIL_R_TTRI", "FD_FAIL_P_TTRI", "COM_EKF_FAIL_T"])
            store.set(name, rng.choice([0.1, 0.3, 1.0]) if name.endswith(("TTRI", "_T")) else rng.choice([20.0, 60.0]))
        roll, pitch = tilt + rng.gauss(0.0, 0.05), rng.choice([-1.0, 1.0]) * tilt * rng.random()
        got = one.update(roll, pitch, failing, flying, now)
        axis = two.attitude_failure(roll, pitch, flying, now)
        want = (axis, two.estimator_failed(failing, flying and axis is None, now))
        assert got == want
        fired["axis"] += axis is not None
        fired["estimator"] += want[1]
    return fired


@pytest.mark.parametrize("seed", range(10))
def test_update_is_the_detector_then_the_estimator_trigger(seed):
    run(seed)


def test_the_sequences_trip_both():
    fired = [run(seed) for seed in range(10)]
    assert sum(f["axis"] for f in fired) and sum(f["estimator"] for f in fired)
