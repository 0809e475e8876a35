"""The signing conventions clients and vehicle share: key files, passphrase keys, timestamps."""
import argparse
import hashlib

import pytest

from px4.signing import (SigningKeyError, is_zero_key, key_file_argument, key_from_passphrase, parse_key_text,
                         read_key_file)

KEY_HEX = bytes(range(1, 33)).hex()


@pytest.mark.parametrize("text", [KEY_HEX, KEY_HEX + "\n", KEY_HEX + "\r\n", KEY_HEX.upper()])
def test_a_key_file_is_64_hex_characters_and_at_most_one_newline(text):
    assert parse_key_text(text) == bytes(range(1, 33))


@pytest.mark.parametrize("text", ["", KEY_HEX[:-1], KEY_HEX + "0", KEY_HEX + "\n\n", " " + KEY_HEX,
                                  KEY_HEX[:-1] + "g", "0" * 64])
def test_anything_else_is_refused_without_echoing_the_text(text):
    with pytest.raises(SigningKeyError) as err:
        parse_key_text(text)
    assert KEY_HEX[:16] not in str(err.value)


def test_reading_key_files_and_the_argparse_type(tmp_path):
    good, bad = tmp_path / "good.key", tmp_path / "bad.key"
    good.write_text(KEY_HEX + "\n")
    bad.write_bytes(b"\xff" * 64)
    assert read_key_file(good) == key_file_argument(str(good)) == bytes(range(1, 33))
    for path in (bad, tmp_path / "missing.key"):
        with pytest.raises(argparse.ArgumentTypeError) as err:
            key_file_argument(str(path))
        assert str(path) in str(err.value)


def test_passphrase_keys_are_sha256_as_mavproxy_makes_them():
    from MAVProxy.modules.mavproxy_signing import SigningModule

    assert key_from_passphrase("lpv secret") == hashlib.sha256(b"lpv secret").digest()
    assert key_from_passphrase("lpv secret") == SigningModule.passphrase_to_key(None, "lpv secret")
    assert is_zero_key(bytes(32)) and not is_zero_key(key_from_passphrase(""))
