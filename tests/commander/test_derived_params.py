"""Values derived from parameters once per change (`autopilot.params.derived.DerivedParams`) are the values
reading the parameters every time gives: directly, and through whole random commander sessions
with parameter changes, flown on a `ParamStore` (cached) and on a plain dict (derived afresh at
every call) — the same decisions, notices and states at every event."""
import gc

import pytest

from autopilot.commander.commander import Commander
from autopilot.params.derived import DerivedParams
from autopilot.params.store import ParamStore
from tests.commander.random_flight import Clock, events, play


def test_derived_once_per_change_on_a_store_and_every_time_on_a_dict():
    calls = []

    def derive(p):
        calls.append(1)
        return (p["COM_DL_LOSS_T"] * 1e6,)

    store = ParamStore(None)
    cached = DerivedParams(store, derive)
    assert cached() == cached() == (store["COM_DL_LOSS_T"] * 1e6,) and len(calls) == 1
    assert store.set("COM_DL_LOSS_T", 7.0).ok
    assert cached() == (7e6,) and cached() == (7e6,) and len(calls) == 2
    store.set("GF_ACTION", 3.0)  # any change: derived again
    assert cached() == (7e6,) and len(calls) == 3
    plain = {"COM_DL_LOSS_T": 2.0}
    live = DerivedParams(plain, derive)
    assert live() == (2e6,)
    plain["COM_DL_LOSS_T"] = 3.0
    assert live() == (3e6,) and len(calls) == 5


def test_the_store_does_not_keep_a_cache_alive():
    store = ParamStore(None)
    cached = DerivedParams(store, lambda p: (1,))
    del cached
    gc.collect()
    assert store.set("COM_DL_LOSS_T", 7.0).ok  # the listener finds nothing to forget


def session(seed: int, cached: bool):
    store = ParamStore(None)
    params = store if cached else store.as_dict()
    clock = Clock()
    commander = Commander(clock, params)

    def set_param(name, value):
        assert store.set(name, value).ok
        if not cached:
            params[name] = store[name]
    return play(events(seed), commander, clock, set_param)


@pytest.mark.parametrize("seed", range(8))
def test_a_random_session_is_the_same_with_cached_and_live_parameters(seed):
    a, b = session(seed, cached=True), session(seed, cached=False)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x == y


def test_the_random_sessions_exercise_the_monitors():
    texts = " | ".join(text for seed in range(8) for row in session(seed, cached=True) for _, text in row[-1])
    for what in ("Armed", "Failure detector", "estimator failed", "Landing detected", "data link lost",
                 "battery level", "geofence", "motor", "IMU failure", "plant data lost"):
        assert what in texts, what
