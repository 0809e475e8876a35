"""The signing store (a 0600 file holding key and timestamp, replaced atomically, a corrupt one
refused) and what `SigningControl` persists: no processes."""
import os
import stat
import struct

import pytest

from autopilot.mavlink.signing import CHECKPOINT_S, SigningControl
from autopilot.mavlink.signing_store import CorruptSigningStore, SigningState, SigningStore, store_path_for
from px4.signing import timestamp_from_unix

KEY = bytes(range(1, 33))
NOW_UNIX_S = 1_750_000_000.0
NOW_TICKS = timestamp_from_unix(NOW_UNIX_S)


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_saved_state_is_40_bytes_key_then_little_endian_timestamp_mode_0600(tmp_path):
    store = SigningStore(tmp_path / "a" / "params.signing")
    old_umask = os.umask(0)  # even with a permissive umask
    try:
        store.save(SigningState(KEY, 123_456_789))
    finally:
        os.umask(old_umask)
    raw = store.path.read_bytes()
    assert raw == KEY + struct.pack("<Q", 123_456_789) and mode(store.path) == 0o600
    assert store.load() == SigningState(KEY, 123_456_789)
    assert sorted(p.name for p in store.path.parent.iterdir()) == ["params.signing"]  # no temp file left


def test_no_file_is_no_state_and_the_store_lives_beside_the_parameters(tmp_path):
    assert SigningStore(tmp_path / "none.signing").load() is None
    assert SigningStore(None).load() is None
    assert store_path_for(tmp_path / "autopilot-params.json") == tmp_path / "autopilot-params.signing"


@pytest.mark.parametrize("content", [b"", KEY, KEY + b"\0" * 7, KEY + b"\0" * 9,
                                     KEY + struct.pack("<Q", 1 << 48)])
def test_a_corrupt_store_is_refused_without_showing_the_key(tmp_path, content):
    path = tmp_path / "params.signing"
    path.write_bytes(content)
    with pytest.raises(CorruptSigningStore) as err:
        SigningStore(path).load()
    assert str(path) in str(err.value) and KEY.hex() not in str(err.value)
    with pytest.raises(CorruptSigningStore):
        SigningControl(SigningStore(path))  # the vehicle does not start without signing by accident


def test_a_failed_write_leaves_the_old_file_whole(tmp_path, monkeypatch):
    store = SigningStore(tmp_path / "params.signing")
    store.save(SigningState(KEY, 1))

    def no_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", no_disk)
    with pytest.raises(OSError):
        store.save(SigningState(bytes(32), 2))
    monkeypatch.undo()
    assert store.load() == SigningState(KEY, 1)
    assert [p.name for p in tmp_path.iterdir()] == ["params.signing"]


def test_a_store_readable_by_others_is_tightened_to_0600(tmp_path):
    store = SigningStore(tmp_path / "params.signing")
    store.save(SigningState(KEY, 5))
    os.chmod(store.path, 0o644)
    assert store.load() == SigningState(KEY, 5) and mode(store.path) == 0o600


def test_the_key_never_appears_in_a_state_repr():
    text = repr(SigningState(KEY, 7)) + str(SigningState(KEY, 7))
    assert KEY.hex() not in text and repr(KEY) not in text and "7" in text


def test_an_installed_key_and_its_timestamp_survive_a_restart(tmp_path):
    clock = [NOW_UNIX_S]
    store = SigningStore(tmp_path / "params.signing")
    control = SigningControl(store, lambda: clock[0])
    assert not control.active
    control.install_key(KEY)
    assert control.active and store.load() == SigningState(KEY, NOW_TICKS) and mode(store.path) == 0o600
    # the timestamp moves on (here: the clock); it is persisted every CHECKPOINT_S and on close
    clock[0] += CHECKPOINT_S - 1
    control.service()
    assert store.load().timestamp == NOW_TICKS
    clock[0] += 1
    control.service()
    assert store.load().timestamp == timestamp_from_unix(NOW_UNIX_S + CHECKPOINT_S)
    clock[0] += CHECKPOINT_S
    control.service(may_write=False)  # armed: no write in the air
    assert store.load().timestamp == timestamp_from_unix(NOW_UNIX_S + CHECKPOINT_S)
    clock[0] += 5
    control.close()
    assert store.load().timestamp == timestamp_from_unix(NOW_UNIX_S + 2 * CHECKPOINT_S + 5)
    # restarted with a clock that is behind: the stored timestamp wins
    clock[0] = NOW_UNIX_S - 3600
    again = SigningControl(store, lambda: clock[0])
    assert again.active and again.timestamp() == timestamp_from_unix(NOW_UNIX_S + 2 * CHECKPOINT_S + 5)


def test_a_key_that_cannot_be_stored_is_not_used(tmp_path):
    store = SigningStore(tmp_path / "params.signing")
    control = SigningControl(store, lambda: NOW_UNIX_S)
    store.path.mkdir()  # a directory where the file should go: the rename fails
    result = control.setup(KEY, 0)
    assert result.text == "Signing setup failed: key not stored" and not control.active
    with pytest.raises(OSError):
        control.install_key(KEY)
    assert not control.active
