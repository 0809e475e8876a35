"""The encoder against the ULog spec and against pyulog, the reference reader."""
import io
import struct

import pytest
from pyulog import ULog

from autopilot.ulog import format as ulog
from autopilot.ulog.format import UlogEncodeError


def _parse(data: bytes) -> ULog:
    return ULog(io.BytesIO(data))


def _minimal(*data_messages: bytes) -> bytes:
    return b"".join([ulog.file_header(1234), ulog.flag_bits(),
                     ulog.format_message("t", [("uint64_t", 0, "timestamp"), ("float", 3, "v")]),
                     ulog.add_logged(0, "t"), *data_messages])


def test_header_and_flag_bits_are_as_the_spec_lays_them_out():
    data = ulog.file_header(0x0102030405060708) + ulog.flag_bits()
    assert data[:7] == bytes((0x55, 0x4C, 0x6F, 0x67, 0x01, 0x12, 0x35)) and data[7] == 1
    assert struct.unpack("<Q", data[8:16])[0] == 0x0102030405060708
    size, kind = struct.unpack("<HB", data[16:19])
    assert (size, kind) == (40, ord("B")) and data[19:] == bytes(40)  # no flags, no appended data


def test_every_message_type_reads_back_in_pyulog():
    data = b"".join([
        ulog.file_header(1000), ulog.flag_bits(),
        ulog.info("sys_name", "PX4"), ulog.info("time_ref_utc", -3600, "int32_t"),
        ulog.info("boot_time_utc_us", 1_700_000_000_000_000, "uint64_t"),
        ulog.format_message("sample", [("uint64_t", 0, "timestamp"), ("double", 0, "d"), ("int16_t", 2, "i"),
                                       ("bool", 0, "b"), ("uint8_t", 3, "_padding0")]),
        ulog.parameter("INT_P", 7), ulog.parameter("FLT_P", 0.25), ulog.parameter("BOOL_P", True),
        ulog.add_logged(0, "sample"),
        ulog.data(0, struct.pack("<Qdhh?", 2000, 1.5, -3, 4, True)),  # trailing padding left out
        ulog.logging(4, 2500, "low battery"),
        ulog.sync(),
        ulog.parameter("FLT_P", 0.5),
        ulog.data(0, struct.pack("<Qdhh?", 3000, -2.0, 5, -6, False)),
        ulog.dropout(12),
    ])
    u = _parse(data)
    assert not u.file_corruption
    assert u.start_timestamp == 1000
    assert u.msg_info_dict["sys_name"] == "PX4" and u.msg_info_dict["time_ref_utc"] == -3600
    assert u.msg_info_dict["boot_time_utc_us"] == 1_700_000_000_000_000
    assert u.initial_parameters == {"INT_P": 7, "FLT_P": 0.25, "BOOL_P": 1}
    assert u.changed_parameters == [(2000, "FLT_P", 0.5)]
    d = u.get_dataset("sample").data
    assert list(d["timestamp"]) == [2000, 3000] and list(d["d"]) == [1.5, -2.0]
    assert list(d["i[0]"]) == [-3, 5] and list(d["i[1]"]) == [4, -6] and list(d["b"]) == [1, 0]
    assert [(m.log_level_str(), m.timestamp, m.message) for m in u.logged_messages] == [("WARNING", 2500, "low battery")]
    assert [o.duration for o in u.dropouts] == [12]


def test_logged_string_level_is_the_ascii_digit_and_long_text_is_cut_on_a_character():
    msg = ulog.logging(3, 10, "é" * 200)  # 400 bytes of UTF-8
    assert msg[3] == ord("3")
    text = msg[12:]
    assert len(text) <= ulog.MAX_STRING_BYTES and text.decode("utf-8") == "é" * (len(text) // 2)
    assert ulog.logging(99, 0, "x")[3] == ord("7") and ulog.logging(-5, 0, "x")[3] == ord("0")


def test_dropout_duration_is_clipped_to_the_uint16_range():
    durations = [struct.unpack("<H", ulog.dropout(ms)[3:])[0] for ms in (0.2, 70000, float("nan"), 5.4)]
    assert durations == [1, 0xFFFF, 1, 5]


@pytest.mark.parametrize("bad", [
    lambda: ulog.format_message("bad name", [("uint64_t", 0, "timestamp")]),
    lambda: ulog.format_message("t", [("uint128_t", 0, "x")]),
    lambda: ulog.format_message("t", [("float", 0, "x;y")]),
    lambda: ulog.parameter("P", 2 ** 40),
    lambda: ulog.parameter("SPACE NAME", 1),
    lambda: ulog.info("n", 3),  # a number needs its C type
    lambda: ulog.data(0, bytes(70000)),
])
def test_what_ulog_cannot_hold_is_refused(bad):
    with pytest.raises(UlogEncodeError):
        bad()


def test_a_file_cut_in_the_middle_of_a_message_parses_up_to_the_cut():
    samples = [ulog.data(0, struct.pack("<Q3f", 1000 * k, k, k, k)) for k in range(1, 6)]
    data = _minimal(*samples)
    u = _parse(data[:-7])  # the last message cut short
    assert list(u.get_dataset("t").data["timestamp"]) == [1000, 2000, 3000, 4000]
