"""SETUP_SIGNING on a HandlerContext of real pure cores (commander, signing control on a store in
a temporary folder) and fakes: enable, change, refuse while armed, an all-zero key turns signing
off, the timestamp never goes back. (That an unsigned SETUP_SIGNING never reaches the handler once
a key is set is the link's rule: tests/mavlink/test_signing.py.)"""
from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.types import Observation
from autopilot.mavlink import router
from autopilot.mavlink.signing import SigningControl
from autopilot.mavlink.signing_store import SigningState, SigningStore
from px4.signing import ONE_MINUTE_TICKS, timestamp_from_unix
from px4.wire import Severity
from tests.mavlink.fakes import Env, wire

KEY = bytes(range(1, 33))
NEW_KEY = bytes(range(40, 72))
NOW_UNIX_S = 1_750_000_000.0
NOW_TICKS = timestamp_from_unix(NOW_UNIX_S)
READY = Observation(plant_alive=True, estimator_valid=True, gains_verified=True, controller_ready=True)


def env_with_store(tmp_path, key: bytes | None = None) -> Env:
    store = SigningStore(tmp_path / "params.signing")
    if key is not None:
        store.save(SigningState(key, NOW_TICKS))
    return Env(signing=SigningControl(store, lambda: NOW_UNIX_S))


def setup_signing(env: Env, key: bytes, initial_timestamp: int = NOW_TICKS, target=(1, 1)) -> None:
    router.route(env.ctx, env.links[0], wire(mavlink.MAVLink_setup_signing_message(*target, list(key),
                                                                                   initial_timestamp)))


def stored(env: Env) -> SigningState:
    return SigningStore(env.signing._store.path).load()


def test_first_setup_enables_signing_and_persists_the_key(tmp_path):
    env = env_with_store(tmp_path)
    assert not env.signing.active
    setup_signing(env, KEY, NOW_TICKS + 100)
    assert env.signing.active and stored(env) == SigningState(KEY, NOW_TICKS + 100)
    assert env.gcs.statustexts == [(Severity.NOTICE, "Signing enabled")]


def test_a_new_key_replaces_the_old_and_the_timestamp_never_goes_back(tmp_path):
    env = env_with_store(tmp_path, KEY)
    ahead = NOW_TICKS + 3 * ONE_MINUTE_TICKS
    setup_signing(env, KEY, ahead)
    setup_signing(env, NEW_KEY, NOW_TICKS - ONE_MINUTE_TICKS)  # an older initial timestamp
    assert stored(env) == SigningState(NEW_KEY, ahead) and env.signing.timestamp() >= ahead
    assert [t for _, t in env.gcs.statustexts] == ["Signing enabled", "Signing key changed"]


def test_setup_is_refused_while_armed(tmp_path):
    env = env_with_store(tmp_path, KEY)
    env.commander.observe(READY)
    assert env.commander.arm().verdict.name == "ACCEPTED"
    setup_signing(env, NEW_KEY)
    setup_signing(env, bytes(32))
    assert stored(env) == SigningState(KEY, NOW_TICKS) and env.signing.active
    assert env.gcs.statustexts == [(Severity.WARNING, "Signing setup refused: vehicle armed")] * 2


def test_an_all_zero_key_turns_signing_off_whatever_the_timestamp(tmp_path):
    env = env_with_store(tmp_path, KEY)
    setup_signing(env, bytes(32), NOW_TICKS + 5)
    assert not env.signing.active
    assert stored(env).secret_key == bytes(32) and not stored(env).active
    setup_signing(env, bytes(32), 0)
    assert [t for _, t in env.gcs.statustexts] == ["Signing disabled", "Signing already off"]
    restarted = SigningControl(SigningStore(tmp_path / "params.signing"), lambda: NOW_UNIX_S)
    assert not restarted.active


def test_setup_for_another_system_is_ignored(tmp_path):
    env = env_with_store(tmp_path)
    setup_signing(env, KEY, target=(7, 1))
    assert not env.signing.active and env.gcs.statustexts == [] and stored(env) is None
